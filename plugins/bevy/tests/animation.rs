//! A file's clips played by Bevy's own `AnimationPlayer` (made from the file by
//! `play_clips_with_bevy`, Bevy's `Time` stepping 1/30 s a frame), the meshes posed by
//! kinetrace's skinning and morphing from the joints and morph weights Bevy animated, traced
//! through the bridge: each frame the same as kinetrace's own components at the player's
//! time. The fox walks (a skin), explode and marbles morph (weights), the robot does both.

use std::time::Duration;

use bevy_animation::{AnimationPlayer, AnimationPlugin};
mod common;

use bevy_app::App;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use kinetrace::prelude::*;
use kinetrace_bevy::{play_clips_with_bevy, spawn_as_bevy};

#[test]
fn the_fox_walks_under_bevys_animation_player_as_under_kinetraces_clock() {
    played_by_bevy("fox.glb", 40, 20);
}

#[test]
fn morph_weights_animated_by_bevys_player_morph_as_kinetraces_clips_do() {
    played_by_bevy("explode.glb", 40, 20);
    played_by_bevy("marbles.glb", 30, 15);
}

#[test]
fn the_robot_skinned_and_morphed_by_bevys_player_traces_the_same() {
    played_by_bevy("robot.glb", 30, 15);
}

/// Plays `scene`'s clips with Bevy's player for `frames` frames, each traced as kinetrace's
/// own components trace it at the player's time; at least `moving` frames differ from the last.
fn played_by_bevy(scene: &str, frames: u64, moving: usize) {
    let loaded = kinetrace::gltf::load(&common::asset(scene)).unwrap();
    let mut game = common::headless(common::settings(), |app| {
        app.add_plugins((TimePlugin, AnimationPlugin));
        app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_nanos(
            1_000_000_000 / 30,
        )));
    });
    spawn_as_bevy(&loaded, game.world_mut());
    let player = play_clips_with_bevy(game.world_mut()).expect("the scene has clips");
    {
        let world = game.world_mut();
        let left = world
            .query::<&kinetrace::animation::AnimatedNode>()
            .iter(world)
            .count();
        assert_eq!(left, 0, "{scene}: every track moved to Bevy's clip");
        let weights = world
            .query::<&kinetrace::animation::MorphWeights>()
            .iter(world)
            .count();
        assert_eq!(weights, 0, "{scene}: every node's weights are Bevy's");
    }

    let mut native = App::new();
    native.add_plugins(kinetrace::KinetracePlugins);
    native.insert_resource(common::settings());
    loaded.spawn(native.world_mut());

    // Bevy threads a new animation graph in the frame after it was added: its player moves
    // the joints from the second update on.
    game.update();
    let mut moved = 0;
    let mut last: Option<Vec<Option<Hit>>> = None;
    for frame in 1..frames {
        game.update();
        let t = {
            let world = game.world();
            let p = world.get::<AnimationPlayer>(player).unwrap();
            let (_, active) = p.playing_animations().next().expect("the clip plays");
            f64::from(active.seek_time())
        };
        let mut clock = FrameClock::fixed(if t > 0.0 { 1.0 / t } else { 30.0 });
        clock.frame = u64::from(t > 0.0);
        *native.world_mut().resource_mut::<FrameClock>() = clock;
        native.update();
        let (want, got) = (
            native.world().resource::<TraceResult>(),
            game.world().resource::<TraceResult>(),
        );
        let hits = common::same_hits(
            &format!("{scene} frame {frame} (t {t})"),
            want,
            got,
            1e-4,
            |h| h.prim,
            |h| h.prim,
        );
        assert!(hits > 0);
        let flips = want
            .occluded
            .iter()
            .zip(&got.occluded)
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            flips <= 1,
            "{scene} frame {frame}: {flips} shadow answers differ"
        );
        if last.as_ref().is_some_and(|l| l != &got.primary) {
            moved += 1;
        }
        last = Some(got.primary.clone());
    }
    assert!(
        moved >= moving,
        "{scene}: {moved} of {frames} frames changed"
    );
}
