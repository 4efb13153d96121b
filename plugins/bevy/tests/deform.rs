//! Morph targets and skins a game puts on its own Bevy meshes: weights shared through a
//! `MorphWeights` entity (`MeshMorphWeights::Reference`) or held by the mesh
//! (`MeshMorphWeights::Value`), changed, left alone, taken away; the asset replaced by one
//! without targets; a skinned and morphed mesh losing its skin; a skinned mesh's asset
//! replaced by one of another vertex count. Frames are checked against brute force over the
//! triangles as Bevy draws them (positions plus weighted deltas), poses against the joint's
//! motion.

mod common;

use bevy_app::{App, Startup};
use bevy_asset::{Assets, Handle};
use bevy_camera::Camera3d;
use bevy_ecs::prelude::*;
use bevy_light::PointLight;
use bevy_mesh::morph::{MeshMorphWeights, MorphAttributes, MorphWeights};
use bevy_mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy_shape::Cuboid;
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace::prelude::*;
use kinetrace_bevy::FromMorphTargets;

const SIZE: u32 = 32;

/// The entities of the scene.
#[derive(Resource)]
struct Cast {
    /// Holds the `MorphWeights` that `shared` references.
    weights: Entity,
    shared: Entity,
    /// Holds its own weights.
    own: Entity,
    handle: Handle<Mesh>,
}

/// A cube with two targets: 0 moves every vertex by +1.5 in x, 1 lifts the top face by 0.8.
fn morphing_cube() -> Mesh {
    let mut mesh = Mesh::from(Cuboid::new(1.0, 1.0, 1.0));
    let Some(VertexAttributeValues::Float32x3(p)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION) else {
        panic!("a cuboid has positions");
    };
    let p = p.clone();
    let shift = p
        .iter()
        .map(|_| MorphAttributes::new(Vec3::X * 1.5, Vec3::ZERO, Vec3::ZERO));
    let lift = p.iter().map(|q| {
        let up = if q[1] > 0.0 {
            Vec3::Y * 0.8
        } else {
            Vec3::ZERO
        };
        MorphAttributes::new(up, Vec3::ZERO, Vec3::ZERO)
    });
    mesh.set_morph_targets(shift.chain(lift).collect());
    mesh
}

fn spawn_scene(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.4, 1.5, 7.0).looking_at(Vec3::new(0.5, 0.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        PointLight {
            intensity: 4.0e5,
            ..PointLight::default()
        },
        Transform::from_xyz(2.0, 5.0, 3.0),
    ));
    let floor = meshes.add(Cuboid::new(9.0, 0.1, 9.0));
    commands.spawn((Mesh3d(floor), Transform::from_xyz(0.01, -0.6, 0.02)));
    let handle = meshes.add(morphing_cube());
    let weights = commands
        .spawn((
            MorphWeights::new(vec![0.0, 0.0], Some(handle.clone())).unwrap(),
            Transform::default(),
        ))
        .id();
    let shared = commands
        .spawn((
            Mesh3d(handle.clone()),
            MeshMorphWeights::Reference(weights),
            Transform::from_xyz(-1.5, 0.0, 0.0),
            ChildOf(weights),
        ))
        .id();
    let own = commands
        .spawn((
            Mesh3d(handle.clone()),
            MeshMorphWeights::Value {
                weights: vec![0.0, 1.0],
            },
            Transform::from_xyz(0.8, 0.0, -2.0),
        ))
        .id();
    commands.insert_resource(Cast {
        weights,
        shared,
        own,
        handle,
    });
}

fn game() -> App {
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        tile: 8,
        ..RenderSettings::default()
    };
    common::headless(settings, |app| {
        app.add_systems(Startup, spawn_scene);
    })
}

/// This frame against brute force: the same entity and distance on every pixel, shadows on
/// all but one. Returns the pixels each entity covers.
fn check(app: &mut App, what: &str) -> std::collections::HashMap<Entity, usize> {
    common::check_frame(app, SIZE, what)
}

fn set_shared(app: &mut App, w: [f32; 2]) {
    let e = app.world().resource::<Cast>().weights;
    let mut weights = app.world_mut().get_mut::<MorphWeights>(e).unwrap();
    weights.weights_mut().copy_from_slice(&w);
}

#[test]
fn weights_a_game_sets_morph_its_meshes_in_that_frame() {
    let mut app = game();
    app.update();
    let cast = {
        let c = app.world().resource::<Cast>();
        (c.shared, c.own)
    };
    let (shared, own) = cast;
    let rest = check(&mut app, "at rest");
    assert!(rest[&shared] > 10 && rest[&own] > 10, "{rest:?}");
    assert!(app.world().get::<FromMorphTargets>(shared).is_some());

    set_shared(&mut app, [1.0, 0.5]);
    app.update();
    let moved = check(&mut app, "shared weights set");
    assert_ne!(moved[&shared], rest[&shared], "the shared cube moved");
    assert_eq!(app.world().resource::<FrameStats>().posed, 1, "only it");

    app.update();
    check(&mut app, "nothing changed");
    assert_eq!(
        app.world().resource::<FrameStats>().posed,
        0,
        "unchanged weights pose nothing"
    );

    *app.world_mut().get_mut::<MeshMorphWeights>(own).unwrap() = MeshMorphWeights::Value {
        weights: vec![0.0, 0.0],
    };
    app.update();
    let lowered = check(&mut app, "own weights set");
    assert!(lowered[&own] < rest[&own], "{lowered:?} vs {rest:?}");

    app.world_mut()
        .entity_mut(shared)
        .remove::<MeshMorphWeights>();
    app.update();
    check(&mut app, "shared weights taken away: drawn as it is");

    app.world_mut()
        .entity_mut(shared)
        .insert(MeshMorphWeights::Reference(Entity::PLACEHOLDER));
    app.update();
    check(&mut app, "a reference to nothing: drawn as it is");
}

#[test]
fn an_asset_that_loses_its_targets_is_traced_unmorphed_in_that_frame() {
    let mut app = game();
    app.update();
    set_shared(&mut app, [1.0, 1.0]);
    app.update();
    check(&mut app, "morphed");
    let (handle, shared) = {
        let c = app.world().resource::<Cast>();
        (c.handle.clone(), c.shared)
    };
    *app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&handle)
        .unwrap() = Mesh::from(Cuboid::new(1.2, 1.0, 1.0));
    app.update();
    check(&mut app, "targets gone");
    assert!(app.world().get::<FromMorphTargets>(shared).is_none());
    assert!(
        app.world()
            .get::<kinetrace::engine::PosedVertices>(shared)
            .is_none(),
        "nothing to pose any more"
    );
    *app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&handle)
        .unwrap() = morphing_cube();
    app.update();
    check(&mut app, "targets back");
    assert!(app.world().get::<FromMorphTargets>(shared).is_some());
    let shared_entity = shared;
    app.world_mut().despawn(shared_entity);
    app.update();
    let gone = check(&mut app, "despawned");
    assert!(!gone.contains_key(&shared_entity));
}

/// `mesh` with every vertex on joint 0 alone.
fn on_one_joint(mut mesh: Mesh) -> Mesh {
    let n = mesh.count_vertices();
    mesh.insert_attribute(
        Mesh::ATTRIBUTE_JOINT_INDEX,
        VertexAttributeValues::Uint16x4(vec![[0; 4]; n]),
    );
    mesh.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, vec![[1.0, 0.0, 0.0, 0.0]; n]);
    mesh
}

/// A mesh both skinned (one joint, lifted by 0.7) and morphed, as a game spawns it: it loses
/// its `SkinnedMesh` and is morphed alone from that frame, as Bevy then draws it.
#[test]
fn a_skinned_and_morphed_mesh_losing_its_skin_stays_morphed() {
    use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};

    let mut app = game();
    app.update();
    let own = app.world().resource::<Cast>().own;
    app.world_mut().despawn(own);
    let world = app.world_mut();
    let handle = world
        .resource_mut::<Assets<Mesh>>()
        .add(on_one_joint(morphing_cube()));
    let binds = world
        .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
        .add(SkinnedMeshInverseBindposes::from(vec![
            glam::Mat4::IDENTITY,
        ]));
    let joint = world.spawn(Transform::from_xyz(0.8, 0.7, -2.0)).id();
    let both = world
        .spawn((
            Mesh3d(handle),
            SkinnedMesh {
                inverse_bindposes: binds,
                joints: vec![joint],
            },
            MeshMorphWeights::Value {
                weights: vec![0.0, 1.0],
            },
            Transform::from_xyz(0.8, 0.0, -2.0),
        ))
        .id();
    app.update();
    let skinned = app
        .world()
        .get::<kinetrace::engine::PosedVertices>(both)
        .unwrap()
        .clone();
    app.world_mut().entity_mut(both).remove::<SkinnedMesh>();
    app.update();
    let covered = check(&mut app, "skin taken away");
    assert!(covered[&both] > 10, "{covered:?}");
    let posed = app
        .world()
        .get::<kinetrace::engine::PosedVertices>(both)
        .unwrap();
    assert!(
        posed
            .positions
            .iter()
            .zip(&skinned.positions)
            .all(|(a, b)| (b.y - a.y - 0.7).abs() < 1e-5),
        "the skin lifted it by 0.7, now it does not"
    );
}

/// A skinned mesh whose asset is replaced by one with other vertices (and so other joint
/// attributes) is skinned with the new ones on that frame.
#[test]
fn a_skinned_mesh_whose_asset_changes_is_skinned_anew() {
    use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
    use kinetrace::engine::PosedVertices;

    let mut app = game();
    let world = app.world_mut();
    let handle = world
        .resource_mut::<Assets<Mesh>>()
        .add(on_one_joint(Mesh::from(Cuboid::new(1.0, 1.0, 1.0))));
    let binds = world
        .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
        .add(SkinnedMeshInverseBindposes::from(vec![
            glam::Mat4::IDENTITY,
        ]));
    let joint = world.spawn(Transform::from_xyz(0.0, 0.7, 0.0)).id();
    let skinned = world
        .spawn((
            Mesh3d(handle.clone()),
            SkinnedMesh {
                inverse_bindposes: binds,
                joints: vec![joint],
            },
            Transform::default(),
        ))
        .id();
    app.update();
    let lifted = |app: &App| {
        let world = app.world();
        let base = &world.get::<TraceMesh>(skinned).unwrap().0.positions;
        let posed = &world.get::<PosedVertices>(skinned).unwrap().positions;
        assert_eq!(base.len(), posed.len());
        base.iter()
            .zip(posed)
            .all(|(b, p)| p.abs_diff_eq(*b + Vec3::Y * 0.7, 1e-5))
    };
    assert!(lifted(&app));
    let mut bigger = Mesh::from(Cuboid::new(2.0, 1.0, 1.0));
    bigger.duplicate_vertices();
    *app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&handle)
        .unwrap() = on_one_joint(bigger);
    app.update();
    let vertices = app
        .world()
        .get::<TraceMesh>(skinned)
        .unwrap()
        .0
        .positions
        .len();
    assert_eq!(vertices, 36, "the new asset");
    assert!(lifted(&app), "posed from the new asset's joints");
}
