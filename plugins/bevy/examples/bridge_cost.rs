//! What the bridge costs per frame: a scene through kinetrace's own components against the
//! same file spawned as Bevy components and assets (`spawn_as_bevy`) and traced through the
//! bridge, same resolution, same frames, shaded (a game shows the frame, so the copy into
//! the `Image` asset is counted). The two take turns frame by frame after an untimed pass;
//! medians of whole `app.update()` wall times.
//!
//! `cargo run --release -p kinetrace_bevy --example bridge_cost -- [SCENE.glb ...] [--frames N] [--size N] [--rounds R]`
//! (default: assets/fox.glb assets/toys.glb, 30 frames, 1024, 3 rounds).

use std::path::{Path, PathBuf};
use std::time::Instant;

use bevy_app::{App, PluginsState, TaskPoolPlugin};
use bevy_asset::{AssetApp, AssetPlugin};
use bevy_image::Image;
use bevy_mesh::Mesh;
use bevy_mesh::skinning::SkinnedMeshInverseBindposes;
use bevy_transform::TransformPlugin;
use kinetrace::prelude::*;
use kinetrace_bevy::{BevyBridgePlugin, spawn_as_bevy};

fn settings(size: u32) -> RenderSettings {
    RenderSettings {
        width: size,
        height: size,
        ..RenderSettings::default()
    }
}

fn native(path: &Path, size: u32) -> App {
    let scene = kinetrace::gltf::load(path).unwrap_or_else(|e| panic!("{e}"));
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.insert_resource(settings(size));
    scene.spawn(app.world_mut());
    app
}

fn bridged(path: &Path, size: u32) -> App {
    let scene = kinetrace::gltf::load(path).unwrap_or_else(|e| panic!("{e}"));
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        AssetPlugin::default(),
        TransformPlugin,
    ));
    app.init_asset::<Mesh>()
        .init_asset::<Image>()
        .init_asset::<SkinnedMeshInverseBindposes>();
    app.add_plugins((kinetrace::KinetracePlugins, BevyBridgePlugin));
    app.insert_resource(settings(size));
    while app.plugins_state() == PluginsState::Adding {}
    app.finish();
    app.cleanup();
    spawn_as_bevy(&scene, app.world_mut());
    app
}

/// Runs frame `f` on the protocol's clock; its wall time in ms.
fn frame(app: &mut App, f: u64) -> f64 {
    let mut clock = app.world_mut().resource_mut::<FrameClock>();
    clock.source = ClockSource::Fixed;
    clock.frame = f;
    let start = Instant::now();
    app.update();
    start.elapsed().as_secs_f64() * 1e3
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    let mut scenes: Vec<PathBuf> = Vec::new();
    let (mut frames, mut size, mut rounds) = (30u64, 1024u32, 3u32);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || {
            args.next()
                .and_then(|v| v.parse().ok())
                .expect("a number after the flag")
        };
        match a.as_str() {
            "--frames" => frames = value(),
            "--size" => size = value() as u32,
            "--rounds" => rounds = value() as u32,
            _ => scenes.push(a.into()),
        }
    }
    if scenes.is_empty() {
        scenes = vec!["assets/fox.glb".into(), "assets/toys.glb".into()];
    }
    println!(
        "scene, round, native ms, bridged ms, bridged / native (medians of {frames} frames at {size}x{size})"
    );
    for path in &scenes {
        let (mut a, mut b) = (native(path, size), bridged(path, size));
        for f in 0..frames {
            frame(&mut a, f);
            frame(&mut b, f);
        }
        for r in 0..rounds {
            let (mut ta, mut tb) = (Vec::new(), Vec::new());
            for f in 0..frames {
                // Taking turns, the first of each pair alternating.
                if (f + u64::from(r)) % 2 == 0 {
                    ta.push(frame(&mut a, f));
                    tb.push(frame(&mut b, f));
                } else {
                    tb.push(frame(&mut b, f));
                    ta.push(frame(&mut a, f));
                }
            }
            let (ma, mb) = (median(ta), median(tb));
            println!("{}, {r}, {ma:.3}, {mb:.3}, {:.3}", path.display(), mb / ma);
        }
    }
}
