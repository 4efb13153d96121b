//! Helpers shared by the system-level tests.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::PathBuf;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace::prelude::*;

/// A file in the repository's `assets/`.
pub fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets").join(name)
}

/// A unit square in the z = 0 plane, centred on the origin, as two triangles.
pub fn square() -> Mesh {
    Mesh::new(TriangleMesh {
        name: "square".into(),
        positions: vec![
            Vec3::new(-0.5, -0.5, 0.0),
            Vec3::new(0.5, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(-0.5, 0.5, 0.0),
        ],
        normals: None,
        indices: vec![[0, 1, 2], [0, 2, 3]],
    })
}

/// An app with every plugin, a small image, a camera at z = 5 looking down -Z and a light
/// beside it.
pub fn small_app(size: u32) -> App {
    let mut app = App::new();
    app.add_plugins(kinetrace::DefaultPlugins);
    app.insert_resource(RenderSettings { width: size, height: size, tile: 4, shadows: true });
    app.world_mut().spawn((Camera { yfov: 0.9 }, Transform::from_xyz(0.0, 0.0, 5.0)));
    app.world_mut().spawn((PointLight::default(), Transform::from_xyz(1.0, 2.0, 5.0)));
    app
}

/// Spawns a square at `at`, facing the camera.
pub fn spawn_square(app: &mut App, at: Vec3) -> Entity {
    app.world_mut()
        .spawn((square(), Material::default(), Transform::from_translation(at).with_rotation(Quat::IDENTITY)))
        .id()
}

/// The primary hit of the centre pixel of the last frame.
pub fn centre_hit(app: &App) -> Option<Hit> {
    let r = app.world().resource::<TraceResult>();
    r.primary[(r.height / 2 * r.width + r.width / 2) as usize]
}
