//! System-level tests of deforming scenes: posing runs before the refit of the same frame, a
//! paused clip or a static scene does no animation or BVH work, and the quality monitor
//! behaves on the bundled scenes (0 after a build, rising on explode until a rebuild resets
//! it, low over the fox's walk), and marbles' restructured trees trace as full rebuilds do.

mod common;

use bevy_transform::components::GlobalTransform;
use kinetrace::bvh::{Blas, UpdateMode, UpdateSettings};
use kinetrace::prelude::*;

fn app(scene: &str) -> kinetrace::SceneApp {
    let settings = RenderSettings {
        width: 32,
        height: 32,
        tile: 8,
        shadows: true,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(
        &common::asset(scene),
        settings,
        kinetrace::Stages::TraceOnly,
    )
    .unwrap();
    // These tests are about the BVH's updates: auto's structure trial stays out.
    sa.app.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(AccelKind::Bvh);
    sa
}

fn frame(sa: &mut kinetrace::SceneApp, f: u64) -> FrameStats {
    sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
    sa.app.update();
    sa.app.world().resource::<FrameStats>().clone()
}

#[test]
fn the_refit_of_a_frame_sees_that_frames_pose() {
    let mut sa = app("fox.glb");
    for f in [0, 7, 15, 16] {
        let stats = frame(&mut sa, f);
        assert!(f == 0 || stats.posed > 0, "frame {f} posed nothing");
        let world = sa.app.world_mut();
        let mut q = world.query::<(&PosedVertices, &Blas, &GlobalTransform)>();
        let mut n = 0;
        for (posed, blas, _) in q.iter(world) {
            let want = Aabb::from_points(posed.positions.iter().copied());
            let got = blas.bounds();
            assert!(
                got.min.distance(want.min) < 1e-5 && got.max.distance(want.max) < 1e-5,
                "frame {f}: BVH bounds {got:?} are not this frame's pose {want:?}"
            );
            n += 1;
        }
        assert!(n > 0, "the fox deforms");
    }
}

#[test]
fn a_paused_clip_poses_nothing_and_refits_nothing() {
    let mut sa = app("fox.glb");
    frame(&mut sa, 0);
    frame(&mut sa, 1);
    sa.app.world_mut().resource_mut::<FrameClock>().paused = true;
    for f in 2..5 {
        let s = frame(&mut sa, f);
        assert_eq!(
            (s.posed, s.object_refits, s.object_builds, s.tlas_builds),
            (0, 0, 0, 0),
            "paused frame {f}: {s:?}"
        );
        assert!(s.objects.is_empty());
        assert!(s.hits > 0, "still traced");
    }
}

#[test]
fn a_static_scene_runs_no_animation_work() {
    let mut sa = app("bunny.glb");
    frame(&mut sa, 0);
    for f in 1..4 {
        let s = frame(&mut sa, f);
        assert_eq!(
            (s.posed, s.object_refits, s.object_builds, s.tlas_builds),
            (0, 0, 0, 0)
        );
        assert_eq!(s.animate_ms, 0.0, "no animation system ran");
    }
}

fn degradations(scene: &str, mode: UpdateSettings, frames: u64) -> Vec<Vec<ObjectUpdate>> {
    let mut sa = app(scene);
    *sa.app.world_mut().resource_mut::<UpdateSettings>() = mode;
    (0..frames).map(|f| frame(&mut sa, f).objects).collect()
}

#[test]
fn degradation_is_zero_after_a_build_and_rises_on_explode_until_a_rebuild() {
    let auto = UpdateSettings::auto();
    let frames = degradations("explode.glb", auto, 60);
    let explode: Vec<&ObjectUpdate> = frames.iter().flatten().collect();
    assert!(!explode.is_empty());
    let mut rebuilds = 0;
    for o in &explode {
        match o.action {
            UpdateAction::Build => assert_eq!(o.degradation, 0.0, "{o:?}"),
            UpdateAction::Rebuild | UpdateAction::Restructure => {
                rebuilds += 1;
                assert!(
                    o.degradation > auto.rebuild_threshold,
                    "rebuilt only past the threshold: {o:?}"
                );
            }
            UpdateAction::Refit => assert!(o.degradation <= auto.rebuild_threshold, "{o:?}"),
        }
    }
    assert!(
        rebuilds >= 1,
        "explode degrades past the threshold at least once in 60 frames"
    );
    // Refit only: the degradation keeps growing over the sequence.
    let refit = degradations(
        "explode.glb",
        UpdateSettings {
            mode: UpdateMode::Refit,
            ..auto
        },
        60,
    );
    let d: Vec<f32> = refit.iter().flatten().map(|o| o.degradation).collect();
    let last = d[d.len() - 1];
    assert!(
        last > auto.rebuild_threshold && last > d[1],
        "refit-only degradation grows: {d:?}"
    );
}

#[test]
fn degradation_stays_low_over_the_fox_walk() {
    // Refit only, so nothing resets it: a coherent walk cycle stays near the tree built at
    // frame 0 (below 0.1), where explode passes 0.2 (the test above).
    let frames = degradations("fox.glb", UpdateSettings::refit(), 60);
    let worst = frames
        .iter()
        .flatten()
        .map(|o| o.degradation)
        .fold(0.0f32, f32::max);
    assert!(worst < 0.1, "walk cycle degradation {worst}");
    let explode = degradations("explode.glb", UpdateSettings::refit(), 60);
    let explode_worst = explode
        .iter()
        .flatten()
        .map(|o| o.degradation)
        .fold(0.0f32, f32::max);
    assert!(
        explode_worst > 2.0 * worst,
        "explode {explode_worst} vs fox {worst}"
    );
}

#[test]
fn marbles_restructure_and_trace_as_full_rebuilds_do() {
    // 32 marbles bouncing in one mesh: auto's rebuilds keep the marbles' subtrees, and every
    // frame traces as rebuilding from scratch does.
    let run = |mode: UpdateSettings| {
        let mut sa = app("marbles.glb");
        *sa.app.world_mut().resource_mut::<UpdateSettings>() = mode;
        (0..24).map(|f| frame(&mut sa, f)).collect::<Vec<_>>()
    };
    let (auto, rebuild) = (run(UpdateSettings::auto()), run(UpdateSettings::rebuild()));
    let restructures = auto
        .iter()
        .flat_map(|s| &s.objects)
        .filter(|o| o.action == UpdateAction::Restructure)
        .count();
    assert!(
        restructures >= 12,
        "{restructures} restructures in 24 frames"
    );
    for (a, r) in auto.iter().zip(&rebuild) {
        assert_eq!(
            (a.hits, a.occluded),
            (r.hits, r.occluded),
            "frame {}",
            a.frame
        );
        assert!(
            (a.sum_t - r.sum_t).abs() <= 1e-9 * r.sum_t.abs(),
            "frame {}: sum_t {} against {}",
            a.frame,
            a.sum_t,
            r.sum_t
        );
    }
}
