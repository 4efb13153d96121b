//! The scene's acceleration structure (two-level BVH) against brute force over every
//! world-space triangle, on a sample of the protocol's own primary and shadow rays for the
//! bundled scenes.

mod common;

use bevy_transform::components::GlobalTransform;
use kinetrace::prelude::*;
use kinetrace::trace::{View, shadow_tnear};

fn check(scene: &str, frame: u64, every: usize) {
    let mut sa = kinetrace::scene_app(
        &common::asset(scene),
        RenderSettings {
            width: 8,
            height: 8,
            tile: 8,
            shadows: false,
            ..RenderSettings::default()
        },
        kinetrace::Stages::TraceOnly,
    )
    .unwrap();
    sa.app.world_mut().resource_mut::<FrameClock>().frame = frame;
    sa.app.update();
    let world = sa.app.world_mut();
    let accel = world.resource::<SceneAccel>().0.clone().expect("published");
    let mut reference = BruteForce::default();
    let mut q = world.query::<(&TraceMesh, &GlobalTransform)>();
    for (mesh, g) in q.iter(world) {
        reference.push_transformed(&mesh.0.triangles(), &g.affine());
    }
    let bounds = Aabb::from_points(reference.triangles().iter().flatten().copied());
    let mut cams = world.query::<(&TraceCamera, &GlobalTransform)>();
    let (cam, g) = cams.iter(world).next().expect("camera");
    let view = View::new(&g.affine(), cam.yfov, 1024, 1024);
    let mut lights = world.query_filtered::<&GlobalTransform, bevy_ecs::query::With<TraceLight>>();
    let light = lights.iter(world).next().expect("light").translation();
    let tnear = shadow_tnear(&bounds);
    let mut s = TraversalStats::default();
    let (mut hits, mut shadows) = (0, 0);
    for p in (0..1024 * 1024).step_by(every) {
        let (x, y) = ((p % 1024) as u32, (p / 1024) as u32);
        let ray = view.ray(x, y);
        let (got, want) = (
            accel.intersect(&ray, &mut s),
            reference.intersect(&ray, &mut s),
        );
        assert_eq!(
            got.is_some(),
            want.is_some(),
            "{scene} pixel ({x}, {y}): hit {got:?} vs brute force {want:?}"
        );
        let (Some(got), Some(want)) = (got, want) else {
            continue;
        };
        assert!(
            (got.t - want.t).abs() <= 1e-4 * want.t,
            "{scene} pixel ({x}, {y}): t {} vs {}",
            got.t,
            want.t
        );
        hits += 1;
        let sp = ray.at(got.t);
        let l = light - sp;
        let sr = Ray::new(sp, l / l.length(), tnear, l.length() * (1.0 - 1e-4));
        let (o1, o2) = (accel.occluded(&sr, &mut s), reference.occluded(&sr, &mut s));
        assert_eq!(
            o1, o2,
            "{scene} pixel ({x}, {y}): occluded {o1} vs brute force {o2}"
        );
        shadows += usize::from(o1);
    }
    assert!(
        hits > 0 && shadows > 0,
        "{scene}: the sample must see the object and some shadow ({hits}, {shadows})"
    );
}

#[test]
fn bunny_protocol_rays_match_brute_force() {
    check("bunny.glb", 0, 97);
}

#[test]
fn toys_protocol_rays_match_brute_force_at_frame_30() {
    check("toys.glb", 30, 1499);
}
