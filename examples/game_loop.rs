//! A host with its own loop: build an `App` with kinetrace's plugins, spawn a scene by hand
//! (a floor and eight cubes sharing one mesh), move the cubes from the game loop each frame,
//! call `app.update()`, ask the structures whether the first cube can see the camera (a ray
//! query, `kinetrace::trace::RayCast`), and write the last frame to `out/game_loop.png`.
//!
//! Run with `cargo run --release --example game_loop`.

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_ecs::system::RunSystemOnce;
use bevy_transform::components::{GlobalTransform, Transform};
use glam::{Quat, Vec3, Vec4};
use kinetrace::prelude::*;
use kinetrace::shade::PngOutput;
use kinetrace::trace::{RayCast, RayFilter};

fn cube() -> TriangleMesh {
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let n = Vec3::from_array(std::array::from_fn(|i| if i == axis { sign } else { 0.0 }));
            let u = Vec3::from_array(std::array::from_fn(|i| {
                if i == (axis + 1) % 3 { 1.0 } else { 0.0 }
            }));
            let v = n.cross(u);
            let base = positions.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                positions.push(0.5 * (n + a * u + b * v));
            }
            indices.push([base, base + 1, base + 2]);
            indices.push([base, base + 2, base + 3]);
        }
    }
    TriangleMesh {
        name: "cube".into(),
        positions,
        normals: None,
        indices,
        ..Default::default()
    }
}

fn main() {
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.insert_resource(RenderSettings {
        width: 640,
        height: 480,
        ..RenderSettings::default()
    });
    std::fs::create_dir_all("out").expect("create out/");
    app.insert_resource(PngOutput::new("out/game_loop.png"));

    let world = app.world_mut();
    let camera = world
        .spawn((
            TraceCamera {
                yfov: 0.9,
                ..TraceCamera::default()
            },
            Transform::from_xyz(0.0, 4.0, 9.0).looking_at(Vec3::ZERO, Vec3::Y),
        ))
        .id();
    // 89 cd from √89 away: irradiance 1 at the origin.
    world.spawn((TraceLight::point(89.0), Transform::from_xyz(3.0, 8.0, 4.0)));
    let floor = TraceMesh::new(TriangleMesh {
        name: "floor".into(),
        positions: vec![
            Vec3::new(-8.0, 0.0, -8.0),
            Vec3::new(8.0, 0.0, -8.0),
            Vec3::new(8.0, 0.0, 8.0),
            Vec3::new(-8.0, 0.0, 8.0),
        ],
        normals: None,
        indices: vec![[0, 2, 1], [0, 3, 2]],
        ..Default::default()
    });
    world.spawn((
        floor,
        TraceMaterial::color(Vec4::new(0.8, 0.8, 0.75, 1.0)),
        Transform::IDENTITY,
    ));
    let cube = TraceMesh::new(cube());
    let cubes: Vec<_> = (0..8)
        .map(|i| {
            let hue = i as f32 / 8.0;
            let color = Vec4::new(
                0.5 + 0.5 * (std::f32::consts::TAU * hue).cos(),
                0.5 + 0.5 * (std::f32::consts::TAU * hue + 2.1).cos(),
                0.5 + 0.5 * (std::f32::consts::TAU * hue + 4.2).cos(),
                1.0,
            );
            world
                .spawn((
                    cube.clone(),
                    TraceMaterial::color(color),
                    Transform::IDENTITY,
                ))
                .id()
        })
        .collect();

    for frame in 0..60u32 {
        let t = frame as f32 / 30.0;
        for (i, &e) in cubes.iter().enumerate() {
            let angle = t + i as f32 * std::f32::consts::TAU / 8.0;
            let mut tr = app.world_mut().get_mut::<Transform>(e).expect("cube");
            tr.translation = Vec3::new(
                3.0 * angle.cos(),
                0.5 + 0.5 * (3.0 * t + i as f32).sin().abs(),
                3.0 * angle.sin(),
            );
            tr.rotation = Quat::from_rotation_y(2.0 * angle);
        }
        app.update();
        // Line of sight, asked of the structures this frame was traced through: can the first
        // cube see the camera, or does another cube stand in the way?
        let (from, to) = (cubes[0], camera);
        let visible = app
            .world_mut()
            .run_system_once(move |cast: RayCast, placed: Query<&GlobalTransform>| {
                let (a, b) = (
                    placed.get(from).ok()?.translation(),
                    placed.get(to).ok()?.translation(),
                );
                let ray = Ray::new(a, b - a, 0.0, 1.0);
                Some(!cast.any(&ray, &RayFilter::Except(vec![from])))
            })
            .ok()
            .flatten()
            .unwrap_or(false);
        let s = app.world().resource::<FrameStats>();
        println!(
            "frame {frame:2}: update {:.2} ms, primary {:.2} ms, shadow {:.2} ms, {} hits, {} top-level builds, camera {} from cube 0",
            s.update_ms,
            s.primary_ms,
            s.shadow_ms,
            s.hits,
            s.tlas_builds,
            if visible { "seen" } else { "hidden" }
        );
    }
    if let Some(e) = &app.world().resource::<PngOutput>().error {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    println!("wrote out/game_loop.png");
}
