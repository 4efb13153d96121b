//! The headless Bevy app the bridge's tests run in.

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
