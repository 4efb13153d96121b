//! Milliseconds of animation per frame: the whole of `Stage::Animate` (clip sampling and
//! posing, `FrameStats::animate_ms`, comparable with the Embree harness's `anim_ms`) and the
//! posing step alone, as medians over the protocol's frames after one untimed warm-up pass.
//!
//! ```text
//! cargo run --release -p kinetrace_gltf --example pose_timing -- [SCENE.glb ...] [--frames N]
//! ```
//! Without scenes it times `assets/` fox, robot, marbles and explode. This is a measurement to
//! read, not a benchmark to trust on a busy machine: quote it beside the harness's numbers
//! from the same run.

use std::path::PathBuf;
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use kinetrace_animation::{AnimationPlugin, AnimationSystems};
use kinetrace_engine::{EnginePlugin, FrameClock, FrameStats, Stage};

/// When posing started this frame, and how long it took.
#[derive(Resource, Default)]
struct PoseClock {
    start: Option<Instant>,
    ms: f64,
}

fn start_pose(mut clock: ResMut<PoseClock>) {
    clock.start = Some(Instant::now());
}

fn end_pose(mut clock: ResMut<PoseClock>) {
    clock.ms = clock.start.map_or(0.0, |s| s.elapsed().as_secs_f64() * 1e3);
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(0.0)
}

/// Per-frame (animate ms, pose ms, entities posed) of the timed pass over `frames` frames.
fn time_scene(path: &std::path::Path, frames: u64) -> Vec<(f64, f64, u64)> {
    let scene = kinetrace_gltf::load(path).unwrap_or_else(|e| panic!("{e}"));
    let mut app = App::new();
    app.add_plugins((EnginePlugin, AnimationPlugin))
        .init_resource::<PoseClock>()
        .add_systems(
            PostUpdate,
            (
                start_pose
                    .in_set(Stage::Animate)
                    .after(AnimationSystems::Sample)
                    .before(AnimationSystems::Pose),
                end_pose
                    .in_set(Stage::Animate)
                    .after(AnimationSystems::Pose),
            ),
        );
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    scene.spawn(app.world_mut());
    let mut rows = Vec::new();
    for pass in 0..2 {
        for frame in 0..frames {
            app.world_mut().resource_mut::<FrameClock>().frame = frame;
            app.update();
            let stats = app.world().resource::<FrameStats>();
            let pose = app.world().resource::<PoseClock>().ms;
            if pass == 1 {
                rows.push((stats.animate_ms, pose, stats.posed));
            }
        }
    }
    rows
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut scenes = Vec::new();
    let mut frames = 60;
    while let Some(arg) = args.next() {
        match arg.as_str() {
            "--frames" => frames = args.next().and_then(|n| n.parse().ok()).unwrap_or(60),
            _ => scenes.push(PathBuf::from(arg)),
        }
    }
    if scenes.is_empty() {
        let assets = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
        scenes = ["fox", "robot", "marbles", "explode"]
            .map(|s| assets.join(format!("{s}.glb")))
            .into();
    }
    println!("| scene | animate ms (median) | pose ms (median) | pose ms (max) | posed / frame |");
    println!("| --- | --- | --- | --- | --- |");
    for path in &scenes {
        let rows = time_scene(path, frames);
        let name = path.file_stem().unwrap_or_default().to_string_lossy();
        let pose: Vec<f64> = rows.iter().map(|r| r.1).collect();
        let max = pose.iter().copied().fold(0.0, f64::max);
        println!(
            "| {name} | {:.4} | {:.4} | {max:.4} | {:.1} |",
            median(rows.iter().map(|r| r.0).collect()),
            median(pose),
            rows.iter().map(|r| r.2 as f64).sum::<f64>() / rows.len().max(1) as f64,
        );
    }
}
