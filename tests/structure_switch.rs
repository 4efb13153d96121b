//! An object whose structure kind changes serves the very frame of the change: every ordered
//! pair of kinds (BVH → grid → kd-tree → BVH → kd-tree → grid → BVH) on consecutive frames,
//! each frame's hits, occluded pixels and sum of t compared with a run that keeps the BVH.
//! The switches are driven directly (the fixed mode changed, or auto's trial set to a
//! decision), never through the timed trial, so nothing here depends on the machine's load.

mod common;

use bevy_ecs::prelude::*;
use kinetrace::prelude::*;
use kinetrace::trace::{AutoTrial, Candidate, TrialState};

/// The protocol's agreement on a frame's totals (hits and occluded within 0.01 % of the
/// pixels, at least one; sum of t within 1e-4 relative), on top of the per-pixel check.
fn same_totals(what: &str, want: &FrameStats, got: &FrameStats, pixels: u64) {
    let slack = (pixels / 10_000).max(1);
    assert!(
        want.hits.abs_diff(got.hits) <= slack,
        "{what}: hits {} vs {}",
        got.hits,
        want.hits
    );
    assert!(
        want.occluded.abs_diff(got.occluded) <= slack,
        "{what}: occluded {} vs {}",
        got.occluded,
        want.occluded
    );
    assert!(
        (want.sum_t - got.sum_t).abs() <= 1e-4 * want.sum_t.abs(),
        "{what}: sum of t {} vs {}",
        got.sum_t,
        want.sum_t
    );
}

/// The kinds the frame's per-object rows name.
fn kinds(stats: &FrameStats) -> Vec<AccelKind> {
    stats.objects.iter().map(|o| o.structure).collect()
}

/// Runs `scene` through [`common::SWITCHES`] from animation frame `first`, every object switched by
/// the fixed mode, beside a run that keeps the BVH.
fn switch_every_object(scene: &str, first: u64) {
    let mut keep = common::scene_app(scene, AccelMode::Fixed(AccelKind::Bvh));
    let mut switching = common::scene_app(scene, AccelMode::Fixed(AccelKind::Bvh));
    for (i, kind) in common::SWITCHES.into_iter().enumerate() {
        let f = first + i as u64;
        switching.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(kind);
        let (want, want_stats) = common::frame(&mut keep, f);
        let (got, got_stats) = common::frame(&mut switching, f);
        let what = format!("{scene} frame {f} on {}", kind.name());
        let hits = common::agree(&what, &want, &got, 2);
        assert!(hits > 0, "{what}: nothing hit");
        same_totals(
            &what,
            &want_stats,
            &got_stats,
            u64::from(want.width * want.height),
        );
        // Every object traced through the kind asked for, none without a structure.
        let world = switching.world_mut();
        let mut q = world
            .query_filtered::<(Option<&ObjectAccel>, Has<kinetrace::bvh::Blas>), With<TraceMesh>>();
        for (custom, blas) in q.iter(world) {
            match kind {
                AccelKind::Bvh => assert!(blas && custom.is_none(), "{what}: not on its BVH"),
                _ => assert_eq!(custom.map(|c| c.kind), Some(kind.name()), "{what}"),
            }
        }
        assert!(
            kinds(&got_stats).iter().all(|&k| k == kind),
            "{what}: {:?}",
            kinds(&got_stats)
        );
    }
}

#[test]
fn a_morphing_object_switching_kinds_is_traced_right_on_every_frame() {
    switch_every_object("explode.glb", 10);
}

#[test]
fn skinned_objects_switching_kinds_are_traced_right_on_every_frame() {
    switch_every_object("fox.glb", 3);
    switch_every_object("robot.glb", 20);
}

#[test]
fn rigid_and_static_objects_switching_kinds_are_traced_right_on_every_frame() {
    switch_every_object("toys.glb", 30);
}

/// Auto's path: the deforming objects marked as candidates, and the trial's outcome set to
/// each kind in turn, as a trial that moves from one kind to the next does.
#[test]
fn auto_candidates_switching_kinds_are_traced_right_on_every_frame() {
    for (scene, first) in [("explode.glb", 10), ("marbles.glb", 5), ("robot.glb", 20)] {
        let mut keep = common::scene_app(scene, AccelMode::Fixed(AccelKind::Bvh));
        let mut auto = common::scene_app(scene, AccelMode::Auto);
        // No candidate of its own: the test decides.
        auto.world_mut()
            .resource_mut::<AccelSettings>()
            .trial_after_rebuilds = 0;
        common::frame(&mut keep, first - 1);
        common::frame(&mut auto, first - 1);
        let world = auto.world_mut();
        let deforming: Vec<Entity> = world
            .query_filtered::<Entity, (With<TraceMesh>, With<PosedVertices>)>()
            .iter(world)
            .collect();
        assert!(!deforming.is_empty(), "{scene}: nothing deforms");
        for &e in &deforming {
            world.entity_mut(e).insert(Candidate);
        }
        for (i, kind) in common::SWITCHES.into_iter().enumerate() {
            let f = first + i as u64;
            auto.world_mut().resource_mut::<AutoTrial>().state = TrialState::Decided(kind);
            let (want, want_stats) = common::frame(&mut keep, f);
            let (got, got_stats) = common::frame(&mut auto, f);
            let what = format!("auto {scene} frame {f} on {}", kind.name());
            common::agree(&what, &want, &got, 2);
            same_totals(
                &what,
                &want_stats,
                &got_stats,
                u64::from(want.width * want.height),
            );
            let world = auto.world_mut();
            for &e in &deforming {
                let s = world.get::<Structure>(e).map(|s| s.0);
                assert_eq!(s, Some(kind), "{what}");
                let custom = world.get::<ObjectAccel>(e).map(|c| c.kind);
                let want_custom = (kind != AccelKind::Bvh).then(|| kind.name());
                assert_eq!(custom, want_custom, "{what}: the object's structure");
            }
        }
    }
}
