//! The plugin in an `App`: hits follow the ECS in the same frame, meshes share BVHs, and a
//! frame in which nothing changed does no BVH work.

use std::sync::Arc;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings};
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace_engine::{
    EnginePlugin, FrameStats, Hit, Ray, SceneAccel, TraceMesh, TraversalStats, TriangleMesh,
};

use crate::{Blas, BvhPlugin, Tlas};

fn quad() -> TraceMesh {
    TraceMesh::new(TriangleMesh {
        name: "quad".into(),
        positions: vec![
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ],
        normals: None,
        indices: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    })
}

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((EnginePlugin, BvhPlugin));
    app
}

/// The hit of a ray from `origin` down -Z through the published accel.
fn shoot(app: &App, origin: Vec3) -> Option<Hit> {
    let accel = app
        .world()
        .resource::<SceneAccel>()
        .0
        .clone()
        .expect("published");
    accel.intersect(
        &Ray::infinite(origin, -Vec3::Z),
        &mut TraversalStats::default(),
    )
}

fn counts(app: &App) -> (u64, u64, u64) {
    let s = app.world().resource::<FrameStats>();
    (s.object_builds, s.tlas_builds, s.instances)
}

#[test]
fn hits_follow_spawn_move_and_despawn_in_the_same_frame() {
    let mut app = app();
    let e = app
        .world_mut()
        .spawn((quad(), Transform::from_xyz(0.0, 0.0, -5.0)))
        .id();
    app.update();
    let hit = shoot(&app, Vec3::ZERO).expect("hit after the first frame");
    assert_eq!(hit.entity, e);
    assert!((hit.t - 5.0).abs() < 1e-5, "{hit:?}");
    assert_eq!(counts(&app), (1, 1, 1));

    app.update();
    assert_eq!(counts(&app), (0, 0, 1), "a static frame does no BVH work");
    assert!(shoot(&app, Vec3::ZERO).is_some());

    app.world_mut().get_mut::<Transform>(e).unwrap().translation = Vec3::new(3.0, 0.0, -8.0);
    app.update();
    assert_eq!(
        counts(&app),
        (0, 1, 1),
        "moving only rebuilds the top level"
    );
    assert!(shoot(&app, Vec3::ZERO).is_none(), "the quad moved away");
    let hit = shoot(&app, Vec3::new(3.0, 0.0, 0.0)).expect("hit at the new place");
    assert!((hit.t - 8.0).abs() < 1e-5 && hit.entity == e, "{hit:?}");

    app.world_mut().despawn(e);
    app.update();
    assert_eq!(counts(&app), (0, 1, 0));
    assert!(shoot(&app, Vec3::new(3.0, 0.0, 0.0)).is_none(), "despawned");
    app.update();
    assert_eq!(counts(&app), (0, 0, 0));
}

#[test]
fn instances_share_one_bvh_and_a_new_mesh_rebuilds_it() {
    let mut app = app();
    let mesh = quad();
    let a = app
        .world_mut()
        .spawn((mesh.clone(), Transform::from_xyz(0.0, 0.0, -5.0)))
        .id();
    let b = app
        .world_mut()
        .spawn((mesh.clone(), Transform::from_xyz(4.0, 0.0, -6.0)))
        .id();
    app.update();
    assert_eq!(counts(&app), (1, 1, 2));
    let blas = |app: &App, e| app.world().get::<Blas>(e).unwrap().0.clone();
    assert!(Arc::ptr_eq(&blas(&app, a), &blas(&app, b)));
    assert_eq!(
        shoot(&app, Vec3::new(4.0, 0.0, 0.0)).map(|h| h.entity),
        Some(b)
    );

    // A third instance later reuses the cached BVH.
    let c = app
        .world_mut()
        .spawn((mesh.clone(), Transform::from_xyz(-4.0, 0.0, -7.0)))
        .id();
    app.update();
    assert_eq!(counts(&app), (0, 1, 3));
    assert!(Arc::ptr_eq(&blas(&app, a), &blas(&app, c)));

    // Touching the `TraceMesh` without changing its Arc builds nothing new.
    app.world_mut()
        .get_mut::<TraceMesh>(a)
        .unwrap()
        .set_changed();
    app.update();
    assert_eq!(counts(&app).0, 0);

    // A new mesh for `b`: one build, and `b` no longer shares.
    let mut big = (*mesh.0).clone();
    big.positions.iter_mut().for_each(|p| *p *= 3.0);
    app.world_mut().entity_mut(b).insert(TraceMesh::new(big));
    app.update();
    assert_eq!(counts(&app), (1, 1, 3));
    assert!(!Arc::ptr_eq(&blas(&app, a), &blas(&app, b)));
    assert_eq!(
        shoot(&app, Vec3::new(6.5, 0.0, 0.0)).map(|h| h.entity),
        Some(b)
    );

    // Removing the `TraceMesh` component takes the instance out of the top level.
    app.world_mut().entity_mut(b).remove::<TraceMesh>();
    app.update();
    assert_eq!(counts(&app), (0, 1, 2));
    assert!(shoot(&app, Vec3::new(6.5, 0.0, 0.0)).is_none());
    assert!(app.world().get::<Blas>(b).is_none());
}

#[test]
fn an_empty_scene_publishes_an_empty_top_level() {
    let mut app = app();
    app.update();
    assert!(shoot(&app, Vec3::ZERO).is_none());
    let accel = app.world().resource::<SceneAccel>().0.clone().unwrap();
    assert_eq!(accel.stats().primitives, 0);
    assert_eq!(counts(&app), (0, 1, 0));
    app.update();
    assert_eq!(counts(&app), (0, 0, 0));
    let top = app.world().resource::<crate::TopLevel>();
    assert!(top.0.instances().is_empty());
    let _: &Tlas = &top.0;
}

#[test]
fn post_update_has_no_ambiguities() {
    let mut app = app();
    app.edit_schedule(PostUpdate, |s| {
        s.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..Default::default()
        });
    });
    app.world_mut()
        .schedule_scope(PostUpdate, |w, s| s.initialize(w))
        .expect("no ambiguities");
}
