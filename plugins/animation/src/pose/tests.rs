//! The pose system in an `App`: a two-joint skin and a morph, hand-computed, and the frames
//! on which nothing may be written.

use bevy_app::prelude::*;
use bevy_transform::components::GlobalTransform;
use glam::{Quat, Vec3};
use kinetrace_engine::{EnginePlugin, FrameClock};

use super::*;
use crate::{AnimatedNode, AnimationLibrary, AnimationPlugin, ClipInfo, Interpolation};
use crate::{Property, Sampler, Track};

/// The entities of [`skinned_app`].
struct Rig {
    carrier: Entity,
    primitive: Entity,
}

/// A carrier at (10, 0, 0) holding joint 0 at its origin, joint 1 one unit up (turned about Z
/// from 0° to 90° over the first second of a two-second clip), and a mesh node scaled by 3 (which skinning
/// ignores) whose primitive has vertex 0 = (0, 2, 0) on joint 1 and vertex 1 = (0, 0, 0) on
/// joint 0, with normals +Y and +X.
fn skinned_app() -> (App, Rig) {
    let mut app = App::new();
    app.add_plugins((EnginePlugin, AnimationPlugin));
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    app.insert_resource(AnimationLibrary::new(vec![ClipInfo {
        name: "bend".into(),
        duration: 2.0,
    }]));
    let turn = Sampler::new(
        Interpolation::Linear,
        vec![0.0, 1.0],
        vec![
            Quat::IDENTITY,
            Quat::from_rotation_z(std::f32::consts::FRAC_PI_2),
        ],
    )
    .unwrap();
    let world = app.world_mut();
    let carrier = world.spawn(Transform::from_xyz(10.0, 0.0, 0.0)).id();
    let joint0 = world.spawn((Transform::IDENTITY, ChildOf(carrier))).id();
    let rest = Transform::from_xyz(0.0, 1.0, 0.0);
    let bend = AnimatedNode {
        tracks: vec![Track {
            clip: 0,
            property: Property::Rotation(turn),
        }],
        rest,
        rest_weights: Vec::new(),
    };
    let joint1 = world.spawn((rest, bend, ChildOf(joint0))).id();
    let node = world
        .spawn((Transform::from_scale(Vec3::splat(3.0)), ChildOf(carrier)))
        .id();
    let mesh = TriangleMesh {
        name: "bent".into(),
        positions: vec![Vec3::new(0.0, 2.0, 0.0), Vec3::ZERO],
        normals: Some(vec![Vec3::Y, Vec3::X]),
        indices: vec![[0, 1, 1]],
        ..Default::default()
    };
    let influences = JointInfluences::new(vec![(
        vec![[1, 0, 0, 0], [0, 0, 0, 0]],
        vec![[1.0, 0.0, 0.0, 0.0]; 2],
    )])
    .unwrap();
    let skin = Skin {
        joints: vec![joint0, joint1],
        inverse_bind: vec![Mat4::IDENTITY, Mat4::from_translation(-Vec3::Y)],
    };
    let primitive = world
        .spawn((
            TraceMesh::new(mesh),
            skin,
            SkinWeights(Arc::new(influences)),
            PosedVertices::default(),
            Transform::IDENTITY,
            ChildOf(node),
        ))
        .id();
    (app, Rig { carrier, primitive })
}

fn at_frame(app: &mut App, frame: u64) {
    app.world_mut().resource_mut::<FrameClock>().frame = frame;
    app.update();
}

/// The primitive's posed vertices in world space (GlobalTransform · posed), and its normals.
fn world_pose(app: &App, entity: Entity) -> (Vec<Vec3>, Vec<Vec3>) {
    let world = app.world();
    let global = world.get::<GlobalTransform>(entity).unwrap().affine();
    let posed = world.get::<PosedVertices>(entity).unwrap();
    let positions = posed.positions.iter().map(|&p| global.transform_point3(p));
    let normals = posed.normals.clone().unwrap();
    let normals = normals
        .iter()
        .map(|&n| global.transform_vector3(n).normalize());
    (positions.collect(), normals.collect())
}

/// Runs frame `frame` and says whether it wrote `entity`'s `PosedVertices`. (A query for
/// `Changed<_>` after `app.update()` sees nothing: the update's end clears the trackers.)
fn writes_at(app: &mut App, frame: u64, entity: Entity) -> bool {
    let tick = |app: &App| {
        let ticks = app
            .world()
            .entity(entity)
            .get_change_ticks::<PosedVertices>();
        ticks.map(|t| t.changed)
    };
    let before = tick(app);
    at_frame(app, frame);
    tick(app) != before
}

#[test]
fn skinned_vertices_follow_their_joints_not_their_node() {
    let (mut app, rig) = skinned_app();
    at_frame(&mut app, 30); // 1 s: joint 1 turned by 90°
    let (positions, normals) = world_pose(&app, rig.primitive);
    // (10, 0, 0) + (0, 1, 0) + Rz(90°) (0, 1, 0); vertex 1 stays at joint 0.
    assert!(
        positions[0].abs_diff_eq(Vec3::new(9.0, 1.0, 0.0), 1e-5),
        "{positions:?}"
    );
    assert!(positions[1].abs_diff_eq(Vec3::new(10.0, 0.0, 0.0), 1e-5));
    assert!(normals[0].abs_diff_eq(-Vec3::X, 1e-5), "{normals:?}");
    assert!(normals[1].abs_diff_eq(Vec3::X, 1e-5));
    let posed = app.world().get::<PosedVertices>(rig.primitive).unwrap();
    let object = Vec3::new(-1.0, 1.0, 0.0) / 3.0;
    assert!(
        posed.positions[0].abs_diff_eq(object, 1e-6),
        "object space: {posed:?}"
    );
    assert_eq!(app.world().resource::<FrameStats>().posed, 1);
}

#[test]
fn paused_and_static_frames_write_nothing() {
    let (mut app, rig) = skinned_app();
    let e = rig.primitive;
    assert!(writes_at(&mut app, 15, e));
    let half = app.world().get::<PosedVertices>(e).unwrap().clone();
    assert!(!writes_at(&mut app, 15, e), "same frame again");
    assert_eq!(app.world().resource::<FrameStats>().posed, 0);
    assert!(writes_at(&mut app, 20, e), "moved on");
    app.world_mut().resource_mut::<FrameClock>().paused = true;
    assert!(!writes_at(&mut app, 25, e), "paused");
    assert_eq!(app.world().resource::<FrameStats>().animate_ms, 0.0);
    assert_ne!(app.world().get::<PosedVertices>(rig.primitive), Some(&half));
}

#[test]
fn moving_the_carrier_moves_the_instance_not_the_pose() {
    let (mut app, rig) = skinned_app();
    at_frame(&mut app, 30);
    app.world_mut()
        .get_mut::<Transform>(rig.carrier)
        .unwrap()
        .translation = Vec3::new(-4.0, 8.0, 0.0);
    assert!(
        !writes_at(&mut app, 30, rig.primitive),
        "object-space pose unchanged"
    );
    let (positions, _) = world_pose(&app, rig.primitive);
    assert!(
        positions[0].abs_diff_eq(Vec3::new(-5.0, 9.0, 0.0), 1e-5),
        "{positions:?}"
    );
}

#[test]
fn morph_weights_come_from_the_parent_node() {
    let (mut app, rig) = skinned_app();
    let world = app.world_mut();
    let mut primitive = world.entity_mut(rig.primitive);
    primitive.remove::<(Skin, SkinWeights)>();
    let targets: Arc<[MorphTarget]> = Arc::new([
        MorphTarget {
            positions: Some(vec![Vec3::X, Vec3::X]),
            normals: None,
            ..Default::default()
        },
        MorphTarget {
            positions: Some(vec![Vec3::Z, Vec3::ZERO]),
            normals: Some(vec![Vec3::new(0.0, -1.0, 1.0), Vec3::ZERO]),
            ..Default::default()
        },
    ]);
    primitive.insert(MorphTargets(targets));
    let node = primitive.get::<ChildOf>().unwrap().parent();
    world.entity_mut(node).insert(MorphWeights(vec![0.5, 1.0]));
    at_frame(&mut app, 0);
    let posed = app.world().get::<PosedVertices>(rig.primitive).unwrap();
    assert_eq!(
        posed.positions,
        vec![Vec3::new(0.5, 2.0, 1.0), Vec3::new(0.5, 0.0, 0.0)]
    );
    let normals = posed.normals.as_ref().unwrap();
    assert!(normals[0].abs_diff_eq(Vec3::Z, 1e-6) && normals[1] == Vec3::X);
    assert!(
        !writes_at(&mut app, 10, rig.primitive),
        "only an unrelated joint moved"
    );
    app.world_mut().get_mut::<MorphWeights>(node).unwrap().0[0] = 0.0;
    at_frame(&mut app, 10);
    let posed = app.world().get::<PosedVertices>(rig.primitive).unwrap();
    assert_eq!(posed.positions[1], Vec3::ZERO);
}

#[test]
fn data_that_does_not_fit_is_reported_once_and_not_posed() {
    let (mut app, rig) = skinned_app();
    app.world_mut()
        .get_mut::<Skin>(rig.primitive)
        .unwrap()
        .joints
        .truncate(1);
    at_frame(&mut app, 10);
    at_frame(&mut app, 20);
    let world = app.world();
    assert_eq!(
        world.get::<PosedVertices>(rig.primitive),
        Some(&PosedVertices::default())
    );
    let warnings = &world.resource::<Diagnostics>().warnings;
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("joint index 1 is out of range"),
        "{warnings:?}"
    );
    let failed = world.get::<PoseCache>(rig.primitive).unwrap().failed();
    assert_eq!(
        failed,
        Some(&AnimationError::JointOutOfRange {
            joint: 1,
            joints: 1
        })
    );
}

#[test]
fn scenes_without_skins_or_morphs_do_not_pose() {
    let (mut app, rig) = skinned_app();
    app.world_mut()
        .entity_mut(rig.primitive)
        .remove::<(Skin, SkinWeights)>();
    at_frame(&mut app, 10);
    let world = app.world_mut();
    assert!(!world.run_system_cached(has_deforming).unwrap());
    assert_eq!(world.resource::<FrameStats>().posed, 0);
}

/// A new mesh, new influences or a `PosedVertices` written from outside (a bridge inserting
/// the base positions again) pose the entity on that frame, even though its joints and weights
/// are those of its last pose.
#[test]
fn a_new_mesh_or_a_replaced_pose_is_posed_again_with_unchanged_joints() {
    let (mut app, rig) = skinned_app();
    let e = rig.primitive;
    at_frame(&mut app, 30);
    let posed = |app: &App| {
        app.world()
            .get::<PosedVertices>(e)
            .unwrap()
            .positions
            .clone()
    };
    let bent = posed(&app);
    // Moved up by one: joint 1's vertex moves with it, joint 0's too.
    let mut higher = app.world().get::<TraceMesh>(e).unwrap().0.as_ref().clone();
    for p in &mut higher.positions {
        p.y += 1.0;
    }
    app.world_mut().entity_mut(e).insert(TraceMesh::new(higher));
    at_frame(&mut app, 30);
    let moved = posed(&app);
    assert_ne!(moved, bent, "the new mesh is posed");
    // Joint 1 turned 90° about Z at (10, 1, 0): its vertex, (0, 3, 0) in the bind pose, lands at
    // (8, 1, 0); joint 0's, now (0, 1, 0), at (10, 1, 0).
    let (world, _) = world_pose(&app, e);
    assert!(
        world[0].abs_diff_eq(Vec3::new(8.0, 1.0, 0.0), 1e-5),
        "{world:?}"
    );
    assert!(
        world[1].abs_diff_eq(Vec3::new(10.0, 1.0, 0.0), 1e-5),
        "{world:?}"
    );
    app.world_mut()
        .entity_mut(e)
        .insert(PosedVertices::default());
    at_frame(&mut app, 30);
    assert_eq!(posed(&app), moved, "an outside write is posed over");
    assert!(!writes_at(&mut app, 30, e), "then nothing changed");
}

/// Weights of the primitive's own win over its node's; taken away, the node's apply again on
/// that frame.
#[test]
fn removing_the_own_weights_poses_with_the_parents_that_frame() {
    let (mut app, rig) = skinned_app();
    let world = app.world_mut();
    let mut primitive = world.entity_mut(rig.primitive);
    primitive.remove::<(Skin, SkinWeights)>();
    primitive.insert(MorphTargets(Arc::new([MorphTarget {
        positions: Some(vec![Vec3::X, Vec3::X]),
        normals: None,
        ..Default::default()
    }])));
    primitive.insert(MorphWeights(vec![1.0]));
    let node = primitive.get::<ChildOf>().unwrap().parent();
    world.entity_mut(node).insert(MorphWeights(vec![0.25]));
    at_frame(&mut app, 0);
    let x = |app: &App| {
        app.world()
            .get::<PosedVertices>(rig.primitive)
            .unwrap()
            .positions[1]
            .x
    };
    assert_eq!(x(&app), 1.0, "its own weights");
    app.world_mut()
        .entity_mut(rig.primitive)
        .remove::<MorphWeights>();
    at_frame(&mut app, 0);
    assert_eq!(x(&app), 0.25, "its node's");
}

/// A skinned and morphed primitive that loses its skin is morphed alone on that frame.
#[test]
fn removing_the_skin_poses_the_morph_alone_that_frame() {
    let (mut app, rig) = skinned_app();
    let e = rig.primitive;
    app.world_mut().entity_mut(e).insert((
        MorphTargets(Arc::new([MorphTarget {
            positions: Some(vec![Vec3::Z, Vec3::Z]),
            normals: None,
            ..Default::default()
        }])),
        MorphWeights(vec![1.0]),
    ));
    at_frame(&mut app, 30);
    let skinned = app
        .world()
        .get::<PosedVertices>(e)
        .unwrap()
        .positions
        .clone();
    app.world_mut().entity_mut(e).remove::<Skin>();
    at_frame(&mut app, 30);
    let posed = &app.world().get::<PosedVertices>(e).unwrap().positions;
    assert_ne!(posed, &skinned);
    assert_eq!(
        posed,
        &[Vec3::new(0.0, 2.0, 1.0), Vec3::Z],
        "the bind pose, morphed"
    );
}
