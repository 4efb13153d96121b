//! Helpers shared by the loader's integration tests.

#![allow(dead_code, reason = "each test binary uses a different subset")]

pub mod handmade;
pub mod skinned;

use std::path::PathBuf;

use bevy_app::App;
use glam::Vec3;
use kinetrace_animation::AnimationPlugin;
use kinetrace_engine::{EnginePlugin, FrameClock};
use kinetrace_gltf::{GltfScene, SpawnedScene};

/// A file in the repository's `assets/`.
pub fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name)
}

/// An app with the engine and animation plugins, `scene` spawned, the clock held by hand.
pub fn app_with(scene: &GltfScene) -> (App, SpawnedScene) {
    let mut app = App::new();
    app.add_plugins((EnginePlugin, AnimationPlugin));
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    let spawned = scene.spawn(app.world_mut());
    (app, spawned)
}

/// World-space triangles of frame `frame` ([`GltfScene::world_triangles`]).
pub fn world_triangles(scene: &GltfScene, frame: u64) -> Vec<[Vec3; 3]> {
    scene.world_triangles(frame)
}

/// The drawn world-space triangles of `spawned` as `app` holds them now.
pub fn triangles_of(app: &App, spawned: &SpawnedScene) -> Vec<[Vec3; 3]> {
    kinetrace_gltf::triangles_of(app, spawned)
}

/// Reads a `--dump-tris` file: u32 count, then count x 9 little-endian f32.
pub fn read_dump(path: &std::path::Path) -> Vec<[Vec3; 3]> {
    let bytes = std::fs::read(path).expect("read the dump");
    let count = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
    let floats: Vec<f32> = bytes[4..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    assert_eq!(floats.len(), count * 9, "dump length");
    floats
        .chunks_exact(9)
        .map(|t| {
            [
                Vec3::new(t[0], t[1], t[2]),
                Vec3::new(t[3], t[4], t[5]),
                Vec3::new(t[6], t[7], t[8]),
            ]
        })
        .collect()
}
