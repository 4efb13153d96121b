//! Deforming entities in an `App`: posed vertices written before a frame are traced in that
//! frame, an untouched pose costs nothing, the update modes do what they say, each object
//! is reported in `FrameStats::objects`, refits happen in place, and instances of one mesh
//! deform independently.

use std::sync::Arc;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace_engine::{
    EnginePlugin, FrameStats, Hit, PosedVertices, Ray, SceneAccel, TraceMesh, TraversalStats,
    TriangleMesh, UpdateAction,
};

use super::refit::plane;
use crate::{Blas, BvhPlugin, DeformingBlas, UpdateSettings};

/// A grid of `n` x `n` quads over `[-1, 1]^2` in the z = 0 plane.
fn sheet(n: u32) -> TraceMesh {
    let (v, f) = plane(n);
    TraceMesh::new(TriangleMesh {
        name: "sheet".into(),
        positions: v
            .iter()
            .map(|p| 2.0 * *p - Vec3::new(1.0, 1.0, 0.0))
            .collect(),
        normals: None,
        indices: f,
        ..Default::default()
    })
}

fn posed(mesh: &TraceMesh, mut f: impl FnMut(Vec3) -> Vec3) -> PosedVertices {
    PosedVertices {
        positions: mesh.0.positions.iter().map(|&p| f(p)).collect(),
        normals: None,
        tex_coords: Vec::new(),
    }
}

fn app(update: UpdateSettings) -> App {
    let mut app = App::new();
    app.add_plugins((EnginePlugin, BvhPlugin));
    app.insert_resource(update);
    app
}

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

/// `(object_builds, object_refits, tlas_builds)` and the actions recorded this frame.
fn frame(app: &App) -> ((u64, u64, u64), Vec<UpdateAction>) {
    let s = app.world().resource::<FrameStats>();
    let actions = s.objects.iter().map(|o| o.action).collect();
    ((s.object_builds, s.object_refits, s.tlas_builds), actions)
}

fn set_pose(app: &mut App, e: Entity, pose: PosedVertices) {
    *app.world_mut().get_mut::<PosedVertices>(e).unwrap() = pose;
}

#[test]
fn posed_vertices_are_traced_in_the_frame_they_are_written() {
    let mut app = app(UpdateSettings::refit());
    let mesh = sheet(4);
    let lifted = posed(&mesh, |p| p + Vec3::Z);
    let e = app
        .world_mut()
        .spawn((mesh.clone(), lifted, Transform::from_xyz(0.0, 0.0, -5.0)))
        .id();
    app.update();
    let hit = shoot(&app, Vec3::ZERO).expect("the posed sheet");
    assert!((hit.t - 4.0).abs() < 1e-5 && hit.entity == e, "{hit:?}");
    assert_eq!(frame(&app), ((1, 0, 1), vec![UpdateAction::Build]));

    // Bend the sheet: the ray through the centre meets it where it was bent to.
    set_pose(
        &mut app,
        e,
        posed(&mesh, |p| p - Vec3::Z * (1.0 - p.length_squared())),
    );
    app.update();
    let hit = shoot(&app, Vec3::ZERO).expect("the bent sheet");
    assert!((hit.t - 6.0).abs() < 1e-5, "{hit:?}");
    assert_eq!(frame(&app), ((0, 1, 1), vec![UpdateAction::Refit]));
    let o = app.world().resource::<FrameStats>().objects[0].clone();
    assert_eq!((o.entity, o.name.as_str()), (e, "sheet"));
    assert!(o.degradation > 0.0 && o.ms >= 0.0, "{o:?}");
    assert!(app.world().resource::<FrameStats>().accel_ms > 0.0);

    // The pose moved out of the ray's way.
    set_pose(&mut app, e, posed(&mesh, |p| p + Vec3::X * 5.0));
    app.update();
    assert!(shoot(&app, Vec3::ZERO).is_none());
    assert!(shoot(&app, Vec3::new(5.0, 0.0, 0.0)).is_some());
}

#[test]
fn an_untouched_pose_does_no_work_and_refits_happen_in_place() {
    // Baking off: this test is about the object-space BVH (`bake.rs` tests baked ones).
    let mut app = app(UpdateSettings::auto().with_bake_max_triangles(0));
    let mesh = sheet(8);
    let e = app
        .world_mut()
        .spawn((mesh.clone(), posed(&mesh, |p| p), Transform::IDENTITY))
        .id();
    app.update();
    let first = app.world().get::<Blas>(e).unwrap().0.clone();
    let first_ptr = Arc::as_ptr(&first);
    drop(first);
    app.update();
    assert_eq!(frame(&app), ((0, 0, 0), vec![]), "nothing changed");

    for k in 1..4 {
        set_pose(
            &mut app,
            e,
            posed(&mesh, |p| p + Vec3::Z * 0.01 * k as f32 * p.x),
        );
        app.update();
        assert_eq!(frame(&app), ((0, 1, 1), vec![UpdateAction::Refit]));
        let blas = &app.world().get::<Blas>(e).unwrap().0;
        assert_eq!(Arc::as_ptr(blas), first_ptr, "refitted in place, frame {k}");
        assert_eq!(blas.refits(), k);
    }
    let state = app.world().get::<DeformingBlas>(e).unwrap();
    assert_eq!((state.builds, state.refits), (1, 3));

    // A host still holding last frame's accel makes the refit work on a copy instead.
    let held = app.world().resource::<SceneAccel>().0.clone();
    set_pose(&mut app, e, posed(&mesh, |p| p - Vec3::Z));
    app.update();
    assert_ne!(
        Arc::as_ptr(&app.world().get::<Blas>(e).unwrap().0),
        first_ptr
    );
    let hit = shoot(&app, Vec3::new(0.0, 0.0, 5.0)).expect("the refitted copy is traced");
    assert!((hit.t - 6.0).abs() < 1e-5, "{hit:?}");
    let old = held.unwrap().intersect(
        &Ray::infinite(Vec3::new(0.0, 0.0, 5.0), -Vec3::Z),
        &mut TraversalStats::default(),
    );
    assert!(
        old.is_some_and(|h| (h.t - 6.0).abs() > 1e-3),
        "the held accel is untouched"
    );

    // Moving the entity without posing it only rebuilds the top level.
    app.world_mut()
        .get_mut::<Transform>(e)
        .unwrap()
        .translation
        .x = 2.0;
    app.update();
    assert_eq!(frame(&app), ((0, 0, 1), vec![]));
}

/// Poses that throw the sheet's triangles far apart, frame after frame.
fn scatter(mesh: &TraceMesh, k: u32) -> PosedVertices {
    let mut i = 0u32;
    posed(mesh, |p| {
        i += 1;
        let h = (i.wrapping_mul(2_654_435_761) >> 8) as f32 / (1 << 24) as f32;
        p + Vec3::new(h - 0.5, 0.5 - h * h, h) * (k as f32)
    })
}

#[test]
fn rebuild_mode_rebuilds_every_changed_frame_and_refit_mode_never_does() {
    for (update, want) in [
        (UpdateSettings::rebuild(), UpdateAction::Rebuild),
        (UpdateSettings::refit(), UpdateAction::Refit),
    ] {
        let mut app = app(update);
        let mesh = sheet(6);
        let e = app
            .world_mut()
            .spawn((mesh.clone(), posed(&mesh, |p| p), Transform::IDENTITY))
            .id();
        app.update();
        for k in 1..6 {
            set_pose(&mut app, e, scatter(&mesh, k));
            app.update();
            let ((builds, refits, tlas), actions) = frame(&app);
            assert_eq!(actions, vec![want], "{update:?} frame {k}");
            assert_eq!(tlas, 1);
            match want {
                UpdateAction::Rebuild => assert_eq!((builds, refits), (1, 0)),
                _ => assert_eq!((builds, refits), (0, 1)),
            }
        }
        app.update();
        assert_eq!(frame(&app), ((0, 0, 0), vec![]), "{update:?}: untouched");
    }
}

#[test]
fn auto_rebuilds_past_the_threshold() {
    let mut app = app(UpdateSettings::auto());
    let mesh = sheet(6);
    let e = app
        .world_mut()
        .spawn((mesh.clone(), posed(&mesh, |p| p), Transform::IDENTITY))
        .id();
    app.update();
    let mut seen = Vec::new();
    for k in 1..8 {
        set_pose(&mut app, e, scatter(&mesh, k));
        app.update();
        let o = app.world().resource::<FrameStats>().objects[0].clone();
        if matches!(o.action, UpdateAction::Rebuild | UpdateAction::Restructure) {
            assert!(
                o.degradation > UpdateSettings::auto().rebuild_threshold,
                "{o:?}"
            );
        }
        seen.push(o.action);
    }
    assert!(
        seen.iter()
            .any(|a| matches!(a, UpdateAction::Rebuild | UpdateAction::Restructure)),
        "{seen:?}"
    );
}

#[test]
fn instances_of_one_mesh_deform_independently_beside_a_static_one() {
    let mut app = app(UpdateSettings::auto());
    let mesh = sheet(4);
    let spawn = |app: &mut App, x: f32, lift: Option<f32>| {
        let mut e = app
            .world_mut()
            .spawn((mesh.clone(), Transform::from_xyz(x, 0.0, -5.0)));
        if let Some(z) = lift {
            e.insert(posed(&mesh, |p| p + Vec3::Z * z));
        }
        e.id()
    };
    let (a, b, c) = (
        spawn(&mut app, 0.0, Some(1.0)),
        spawn(&mut app, 4.0, Some(2.0)),
        spawn(&mut app, 8.0, None),
    );
    app.update();
    let ((builds, _, _), actions) = frame(&app);
    assert_eq!(
        (builds, actions.len()),
        (3, 2),
        "two own BVHs and one shared"
    );
    let t = |app: &App, x: f32| shoot(app, Vec3::new(x, 0.0, 0.0)).map(|h| h.t);
    assert_eq!(
        (t(&app, 0.0), t(&app, 4.0), t(&app, 8.0)),
        (Some(4.0), Some(3.0), Some(5.0))
    );
    let blas = |e| app.world().get::<Blas>(e).unwrap().0.clone();
    assert!(!Arc::ptr_eq(&blas(a), &blas(b)));

    // Only `b` moves; `a` and the static `c` are untouched.
    set_pose(&mut app, b, posed(&mesh, |p| p - Vec3::Z));
    app.update();
    assert_eq!(frame(&app), ((0, 1, 1), vec![UpdateAction::Refit]));
    assert_eq!(app.world().resource::<FrameStats>().objects[0].entity, b);
    assert_eq!(
        (t(&app, 0.0), t(&app, 4.0), t(&app, 8.0)),
        (Some(4.0), Some(6.0), Some(5.0))
    );

    // `a` stops deforming: it goes back to the mesh's shared BVH (the one `c` holds).
    app.world_mut().entity_mut(a).remove::<PosedVertices>();
    app.update();
    assert!(app.world().get::<DeformingBlas>(a).is_none());
    let shared = app.world().get::<Blas>(c).unwrap().0.clone();
    assert!(Arc::ptr_eq(&app.world().get::<Blas>(a).unwrap().0, &shared));
    assert_eq!(t(&app, 0.0), Some(5.0));
}

#[test]
fn a_new_mesh_on_a_posed_frame_is_built_not_refitted() {
    let mut app = app(UpdateSettings::refit());
    let mesh = sheet(4);
    let e = app
        .world_mut()
        .spawn((mesh.clone(), posed(&mesh, |p| p), Transform::IDENTITY))
        .id();
    app.update();
    let bigger = sheet(9);
    let pose = posed(&bigger, |p| p - Vec3::Z);
    app.world_mut().entity_mut(e).insert((bigger, pose));
    app.update();
    assert_eq!(frame(&app), ((1, 0, 1), vec![UpdateAction::Build]));
    let blas = app.world().get::<Blas>(e).unwrap().0.clone();
    assert_eq!(blas.len(), 9 * 9 * 2);
    blas.validate().unwrap();
    let hit = shoot(&app, Vec3::new(0.1, 0.1, 5.0)).unwrap();
    assert!((hit.t - 6.0).abs() < 1e-5, "{hit:?}");

    // Touching the mesh without replacing it is no new topology: a refit.
    app.world_mut()
        .get_mut::<TraceMesh>(e)
        .unwrap()
        .set_changed();
    app.update();
    assert_eq!(frame(&app), ((0, 1, 1), vec![UpdateAction::Refit]));
}

#[test]
fn several_deforming_objects_update_in_one_frame() {
    let mut app = app(UpdateSettings::auto());
    let mesh = sheet(5);
    let ids: Vec<Entity> = (0..6)
        .map(|k| {
            let pose = posed(&mesh, |p| p + Vec3::Z * k as f32);
            app.world_mut()
                .spawn((
                    mesh.clone(),
                    pose,
                    Transform::from_xyz(3.0 * k as f32, 0.0, -10.0),
                ))
                .id()
        })
        .collect();
    app.update();
    for (k, &e) in ids.iter().enumerate() {
        set_pose(
            &mut app,
            e,
            posed(&mesh, |p| p + Vec3::Z * (1.0 + k as f32)),
        );
    }
    app.update();
    let ((builds, refits, tlas), actions) = frame(&app);
    assert_eq!((builds, refits, tlas, actions.len()), (0, 6, 1, 6));
    for k in 0..6 {
        let hit = shoot(&app, Vec3::new(3.0 * k as f32, 0.0, 0.0)).unwrap();
        assert!((hit.t - (9.0 - k as f32)).abs() < 1e-5, "{k}: {hit:?}");
    }
}
