//! The headless Bevy app the bridge's tests run in, and what they compare frames with.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use bevy_app::{App, PluginsState, TaskPoolPlugin};
use bevy_asset::{AssetApp, AssetPlugin};
use bevy_image::Image;
use bevy_mesh::Mesh;
use bevy_mesh::skinning::SkinnedMeshInverseBindposes;
use bevy_transform::TransformPlugin;
use kinetrace::prelude::*;
use kinetrace_bevy::BevyBridgePlugin;

/// A Bevy app without a window: Bevy's task pools, assets (meshes, images, skins' bind poses)
/// and transforms, `more` (Bevy's time and animation, a game's systems), kinetrace's plugins
/// and the bridge, rendering at `settings`; finished as Bevy's runner finishes an app.
pub fn headless(settings: RenderSettings, more: impl FnOnce(&mut App)) -> App {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        AssetPlugin::default(),
        TransformPlugin,
    ));
    app.init_asset::<Mesh>()
        .init_asset::<Image>()
        .init_asset::<SkinnedMeshInverseBindposes>();
    more(&mut app);
    app.add_plugins((kinetrace::KinetracePlugins, BevyBridgePlugin));
    app.insert_resource(settings);
    while app.plugins_state() == PluginsState::Adding {}
    app.finish();
    app.cleanup();
    app
}

/// A bundled scene of the repository's `assets/`.
pub fn asset(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name)
}

/// The small image the scene tests trace.
pub fn settings() -> RenderSettings {
    RenderSettings {
        width: 48,
        height: 40,
        tile: 8,
        ..RenderSettings::default()
    }
}

/// Per mesh entity of `spawned`, its primitive's index in the scene (entities differ between
/// two apps that spawn the same file; primitives do not).
pub fn primitive_index(
    spawned: &kinetrace::gltf::SpawnedScene,
) -> std::collections::HashMap<bevy_ecs::entity::Entity, usize> {
    spawned
        .primitives
        .iter()
        .enumerate()
        .map(|(i, &e)| (e, i))
        .collect()
}

/// Checks that `got` hits what `want` hits, pixel by pixel: the same `key` (which object and
/// triangle, as each app names them) and distances within `rel_t`. Returns the pixels hit.
pub fn same_hits<K: PartialEq + std::fmt::Debug>(
    what: &str,
    want: &TraceResult,
    got: &TraceResult,
    rel_t: f32,
    key_want: impl Fn(&Hit) -> K,
    key_got: impl Fn(&Hit) -> K,
) -> usize {
    let mut hits = 0;
    for (i, (x, y)) in want.primary.iter().zip(&got.primary).enumerate() {
        match (x, y) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                hits += 1;
                assert_eq!(key_want(x), key_got(y), "{what} pixel {i}");
                assert!(
                    (x.t - y.t).abs() <= rel_t * x.t,
                    "{what} pixel {i}: t {} vs {}",
                    x.t,
                    y.t
                );
            }
            _ => panic!("{what} pixel {i}: {x:?} vs {y:?}"),
        }
    }
    hits
}
