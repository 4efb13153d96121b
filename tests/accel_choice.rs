//! The structure choice through the whole schedule: objects handed to a structure plugin other
//! than the BVH's (here a brute force standing in for the grid, so that any difference is the
//! plumbing's) are placed by the top level exactly as BVHs are, per frame, for static,
//! instanced, rigid, skinned and morphing objects; auto's trial runs over every kind, applies
//! its rule to what it measured and traces every frame right whatever it decides; and going
//! back to the BVH restores its own structures. Nothing here asserts which kind is faster.

mod common;

use std::sync::Arc;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use kinetrace::bvh::Blas;
use kinetrace::prelude::*;

/// Builds a brute force over an object's triangles, registered as the grid's kind.
#[derive(Resource, Clone, Default)]
struct BruteAsGrid;

impl ObjectBuilder for BruteAsGrid {
    const KIND: AccelKind = AccelKind::Grid;
    fn build(&self, triangles: Vec<Triangle>) -> Arc<dyn Intersector> {
        Arc::new(BruteForce::new(&triangles))
    }
}

fn app(scene: &str, mode: AccelMode) -> App {
    let loaded = kinetrace::gltf::load(&common::asset(scene)).unwrap();
    let mut app = App::new();
    // The real grid's plugin out, the stand-in in its place.
    app.add_plugins(
        kinetrace::KinetracePlugins
            .build()
            .disable::<kinetrace::shade::ShadePlugin>()
            .disable::<kinetrace::grid::GridPlugin>(),
    );
    app.add_plugins(ObjectStructurePlugin::<BruteAsGrid>::default());
    app.insert_resource(RenderSettings {
        width: 40,
        height: 32,
        tile: 8,
        ..RenderSettings::default()
    });
    loaded.spawn(app.world_mut());
    app.world_mut().resource_mut::<AccelSettings>().mode = mode;
    app
}

/// The per-pixel agreement of `common::agree`, with something hit.
fn agree(what: &str, want: &TraceResult, got: &TraceResult) {
    let hits = common::agree(what, want, got, 2);
    assert!(hits > 0, "{what}: nothing hit");
}

#[test]
fn objects_of_another_kind_are_traced_as_bvhs_are() {
    for scene in ["toys.glb", "fox.glb", "explode.glb", "robot.glb"] {
        let mut bvh = app(scene, AccelMode::Fixed(AccelKind::Bvh));
        let mut grid = app(scene, AccelMode::Fixed(AccelKind::Grid));
        for f in [0, 7, 8, 23] {
            let (want, _) = common::frame(&mut bvh, f);
            let (got, stats) = common::frame(&mut grid, f);
            agree(&format!("{scene} frame {f}"), &want, &got);
            let world = grid.world_mut();
            let mut q = world.query_filtered::<(), (With<TraceMesh>, With<Blas>)>();
            assert_eq!(q.iter(world).count(), 0, "{scene}: a BVH was kept");
            if f == 0 {
                assert!(stats.object_builds > 0, "{scene}: nothing built");
            }
            if scene != "toys.glb" && f > 0 {
                assert!(
                    stats.objects.iter().all(
                        |o| o.structure == AccelKind::Grid && o.action == UpdateAction::Rebuild
                    ),
                    "{scene} frame {f}: {:?}",
                    stats.objects
                );
            }
        }
    }
}

#[test]
fn auto_tries_each_kind_on_an_often_rebuilt_object_keeps_the_fastest_and_gives_it_back() {
    let mut sa = app("explode.glb", AccelMode::Auto);
    let mut bvh = app("explode.glb", AccelMode::Fixed(AccelKind::Bvh));
    sa.world_mut()
        .resource_mut::<kinetrace::bvh::UpdateSettings>()
        .mode = kinetrace::bvh::UpdateMode::Rebuild;
    let mut kinds = Vec::new();
    for f in 0..28 {
        let (got, stats) = common::frame(&mut sa, f);
        let (want, _) = common::frame(&mut bvh, f);
        agree(&format!("auto frame {f}"), &want, &got);
        kinds.push(
            stats
                .objects
                .iter()
                .map(|o| o.structure)
                .collect::<Vec<_>>(),
        );
    }
    // Eight BVH updates make the history, then the trial: BVH, then the grid's kind.
    assert!(
        kinds[..8].iter().all(|k| k == &[AccelKind::Bvh]),
        "{kinds:?}"
    );
    assert!(kinds.iter().any(|k| k == &[AccelKind::Grid]), "{kinds:?}");
    let trial = sa.world().resource::<kinetrace::trace::AutoTrial>().clone();
    let kinetrace::trace::TrialState::Decided(chosen) = trial.state else {
        panic!("trial not over: {trial:?}");
    };
    let tried: Vec<AccelKind> = trial.medians.iter().map(|m| m.0).collect();
    assert_eq!(tried, AccelKind::ALL);
    // Which kind wins depends on the timings; that the rule was applied to them does not
    // (the rule itself is tested on given timings in `kinetrace_trace`).
    let margin = sa.world().resource::<AccelSettings>().switch_margin;
    assert_eq!(chosen, kinetrace::trace::decide(&trial.medians, margin));
    assert_eq!(kinds.last().unwrap(), &[chosen]);
    // Back to the BVH on request: its structure comes back, the other kind's goes.
    sa.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(AccelKind::Bvh);
    for f in 28..30 {
        let (got, stats) = common::frame(&mut sa, f);
        let (want, _) = common::frame(&mut bvh, f);
        agree(&format!("back frame {f}"), &want, &got);
        assert!(stats.objects.iter().all(|o| o.structure == AccelKind::Bvh));
    }
    let world = sa.world_mut();
    let mut q = world.query_filtered::<(), With<ObjectAccel>>();
    assert_eq!(q.iter(world).count(), 0);
}

#[test]
fn an_object_whose_bvh_keeps_up_by_refits_stays_on_it_without_a_trial() {
    let mut sa = app("explode.glb", AccelMode::Auto);
    sa.world_mut()
        .resource_mut::<kinetrace::bvh::UpdateSettings>()
        .mode = kinetrace::bvh::UpdateMode::Refit;
    for f in 0..20 {
        let (_, stats) = common::frame(&mut sa, f);
        assert!(
            stats.objects.iter().all(|o| o.structure == AccelKind::Bvh),
            "frame {f}"
        );
    }
    let trial = sa.world().resource::<kinetrace::trace::AutoTrial>();
    assert_eq!(trial.state, kinetrace::trace::TrialState::Waiting);
}

#[test]
fn a_static_scene_builds_once_and_then_does_nothing() {
    let mut sa = app("toys.glb", AccelMode::Fixed(AccelKind::Grid));
    sa.world_mut().resource_mut::<FrameClock>().paused = true;
    let (_, first) = common::frame(&mut sa, 0);
    // One build per distinct mesh, however many instances draw it.
    let world = sa.world_mut();
    let mut meshes = world.query::<&TraceMesh>();
    let mut distinct: Vec<usize> = meshes.iter(world).map(TraceMesh::key).collect();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(meshes.iter(world).count() > distinct.len());
    assert_eq!(first.object_builds, distinct.len() as u64);
    for f in 1..3 {
        let (_, stats) = common::frame(&mut sa, f);
        assert_eq!(
            (stats.object_builds, stats.tlas_builds),
            (0, 0),
            "frame {f}"
        );
    }
}

#[test]
fn the_real_grid_and_kd_tree_trace_the_same_frames_as_the_bvh() {
    for scene in ["toys.glb", "explode.glb", "robot.glb"] {
        let mut bvh = common::scene_app(scene, AccelMode::Fixed(AccelKind::Bvh));
        let mut grid = common::scene_app(scene, AccelMode::Fixed(AccelKind::Grid));
        let mut kd = common::scene_app(scene, AccelMode::Fixed(AccelKind::KdTree));
        for f in [0, 9, 30] {
            let (want, _) = common::frame(&mut bvh, f);
            for (kind, app) in [(AccelKind::Grid, &mut grid), (AccelKind::KdTree, &mut kd)] {
                let (got, stats) = common::frame(app, f);
                agree(&format!("{scene} {} frame {f}", kind.name()), &want, &got);
                assert!(stats.objects.iter().all(|o| o.structure == kind));
            }
        }
    }
}

#[test]
fn a_mesh_spawned_or_despawned_under_another_kind_is_in_or_gone_from_that_frame() {
    for kind in [AccelKind::Grid, AccelKind::KdTree] {
        let mut app = common::small_app(16);
        app.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(kind);
        app.update();
        assert!(
            common::centre_hit(&app).is_none(),
            "{kind:?}: empty scene hit"
        );
        let square = common::spawn_square(&mut app, glam::Vec3::ZERO);
        app.update();
        let hit = common::centre_hit(&app).expect("the new square, this very frame");
        assert_eq!(hit.entity, square, "{kind:?}");
        let world = app.world_mut();
        let mut q = world.query::<&ObjectAccel>();
        assert_eq!(q.single(world).unwrap().kind, kind.name());
        app.world_mut().despawn(square);
        app.update();
        assert!(
            common::centre_hit(&app).is_none(),
            "{kind:?}: despawned square still hit"
        );
    }
}
