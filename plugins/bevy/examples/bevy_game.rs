//! A Bevy app as a game writes it (Bevy's asset, transform and time plugins; a camera, a
//! light and meshes spawned by a startup system; a system that turns a cube each frame),
//! traced by kinetrace through the bridge, the frame taken from the `TracedImage` asset and
//! saved as `out/bevy_game.png`.
//!
//! Run with `cargo run --release -p kinetrace_bevy --example bevy_game`.

use bevy_app::{App, PluginsState, Startup, TaskPoolPlugin, Update};
use bevy_asset::{AssetApp, AssetPlugin, Assets};
use bevy_camera::Camera3d;
use bevy_ecs::prelude::*;
use bevy_image::Image;
use bevy_light::PointLight;
use bevy_mesh::{Mesh, Mesh3d, Meshable};
use bevy_shape::{Cuboid, Sphere};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace::prelude::*;
use kinetrace_bevy::{BevyBridgePlugin, TracedImage};

#[derive(Component)]
struct Spin;

fn setup(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(-2.5, 3.0, 6.0).looking_at(Vec3::new(0.0, 0.3, 0.0), Vec3::Y),
    ));
    commands.spawn((
        PointLight {
            intensity: 2.0e6,
            ..PointLight::default()
        },
        Transform::from_xyz(3.0, 6.0, 4.0),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Cuboid::new(10.0, 0.2, 10.0))),
        Transform::from_xyz(0.0, -0.6, 0.0),
    ));
    let cube = meshes.add(Cuboid::new(1.0, 1.0, 1.0));
    for (i, x) in [-1.6f32, 0.0, 1.6].into_iter().enumerate() {
        commands.spawn((
            Mesh3d(cube.clone()),
            Transform::from_xyz(x, 0.0, 0.0).with_rotation(Quat::from_rotation_y(0.3 * i as f32)),
            Spin,
        ));
    }
    commands.spawn((
        Mesh3d(meshes.add(Sphere::new(0.6).mesh().ico(3).expect("an icosphere"))),
        Transform::from_xyz(0.0, 1.3, -1.2),
    ));
}

fn spin(mut q: Query<&mut Transform, With<Spin>>) {
    for mut t in &mut q {
        t.rotate_y(0.05);
    }
}

fn main() {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        AssetPlugin::default(),
        TransformPlugin,
    ));
    app.init_asset::<Mesh>().init_asset::<Image>();
    app.add_plugins((kinetrace::KinetracePlugins, BevyBridgePlugin));
    app.insert_resource(RenderSettings {
        width: 640,
        height: 480,
        ..RenderSettings::default()
    });
    app.add_systems(Startup, setup).add_systems(Update, spin);
    while app.plugins_state() == PluginsState::Adding {}
    app.finish();
    app.cleanup();
    for _ in 0..10 {
        app.update();
    }
    let world = app.world();
    let stats = world.resource::<FrameStats>();
    println!(
        "frame {}: {} hits, {} occluded, primary {:.2} ms, shadow {:.2} ms",
        stats.frame, stats.hits, stats.occluded, stats.primary_ms, stats.shadow_ms
    );
    let handle = &world.resource::<TracedImage>().0;
    let image = world
        .resource::<Assets<Image>>()
        .get(handle)
        .expect("the traced image");
    std::fs::create_dir_all("out").expect("create out/");
    let data = image.data.as_deref().expect("pixels in the main world");
    image::save_buffer(
        "out/bevy_game.png",
        data,
        image.width(),
        image.height(),
        image::ColorType::Rgba8,
    )
    .expect("write out/bevy_game.png");
    println!("wrote out/bevy_game.png");
}
