//! Every change of state a frame can see, under every kind of structure and with the kind
//! switching on the same frames: objects appearing, moving, starting and stopping to deform,
//! changing mesh, losing and regaining their mesh, sharing a mesh with a new instance (which
//! unbakes a baked part), disappearing, the scene emptied and refilled. Each frame is traced
//! again by brute force over the world's triangles as that frame left them, pixel by pixel.

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace::prelude::*;

/// An `n` x `n` sheet of triangles over the unit square in z = 0, centred on the origin.
fn sheet(name: &str, n: u32) -> TraceMesh {
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            positions.push(Vec3::new(
                i as f32 / n as f32 - 0.5,
                j as f32 / n as f32 - 0.5,
                0.0,
            ));
        }
    }
    let mut indices = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i;
            indices.push([a, a + 1, a + n + 2]);
            indices.push([a, a + n + 2, a + n + 1]);
        }
    }
    TraceMesh::new(TriangleMesh {
        name: name.into(),
        positions,
        normals: None,
        indices,
        ..Default::default()
    })
}

/// `mesh`'s vertices bent toward the camera by `amount` (a pose no transform gives).
fn bent(mesh: &TraceMesh, amount: f32) -> PosedVertices {
    PosedVertices {
        positions: mesh
            .0
            .positions
            .iter()
            .map(|p| *p + Vec3::Z * amount * (1.0 - 4.0 * p.x * p.x))
            .collect(),
        normals: None,
        tex_coords: Vec::new(),
    }
}

/// The entities the story edits.
struct Cast {
    shared: TraceMesh,
    part: TraceMesh,
    a: Entity,
    b: Entity,
    c: Entity,
    d: Option<Entity>,
    f: Entity,
}

/// A floor to catch shadows, two instances of one mesh (`a`, `b`), a small part of its own
/// placed off the identity (`c`, baked by the BVH plugin) and one under the identity (`f`).
fn spawn_cast(app: &mut App) -> Cast {
    let world = app.world_mut();
    let floor = sheet("floor", 2);
    world.spawn((
        floor,
        TraceMaterial::default(),
        Transform::from_xyz(0.0137, -0.0211, -1.0)
            .with_rotation(Quat::from_rotation_z(0.071))
            .with_scale(Vec3::splat(5.93)),
    ));
    let shared = sheet("shared", 4);
    let part = sheet("part", 3);
    let spin = Quat::from_rotation_z(0.3) * Quat::from_rotation_x(0.2);
    let a = world
        .spawn((
            shared.clone(),
            TraceMaterial::default(),
            Transform::from_xyz(-1.013, 0.617, 0.0),
        ))
        .id();
    let b = world
        .spawn((
            shared.clone(),
            TraceMaterial::default(),
            Transform::from_xyz(1.0, 0.6, 0.2).with_rotation(spin),
        ))
        .id();
    let c = world
        .spawn((
            part.clone(),
            TraceMaterial::default(),
            Transform::from_xyz(0.0, -1.0, 0.5).with_rotation(spin),
        ))
        .id();
    // Off-centre in its own space, so that no pixel's ray runs along one of its edges.
    let mut f_mesh = sheet("f", 2).0.as_ref().clone();
    for p in &mut f_mesh.positions {
        *p += Vec3::new(0.123, -0.087, 0.05);
    }
    let f = world
        .spawn((
            TraceMesh::new(f_mesh),
            TraceMaterial::default(),
            Transform::IDENTITY,
        ))
        .id();
    Cast {
        shared,
        part,
        a,
        b,
        c,
        d: None,
        f,
    }
}

/// The story: one edit per frame (after the frame that spawns the cast), named.
fn edit(step: usize, world: &mut World, cast: &mut Cast) -> &'static str {
    match step {
        0 => {
            world.get_mut::<Transform>(cast.a).unwrap().translation = Vec3::new(-0.793, 0.219, 0.3);
            "a moves"
        }
        1 => {
            let pose = bent(&cast.shared, 0.4);
            world.entity_mut(cast.a).insert(pose);
            "a starts deforming"
        }
        2 => {
            let pose = bent(&cast.shared, -0.5);
            *world.get_mut::<PosedVertices>(cast.a).unwrap() = pose;
            // f was under the identity on its mesh's shared BVH; off it, f is baked, in the
            // frame in which a's refit lets the top level go of every BVH.
            world.get_mut::<Transform>(cast.f).unwrap().translation = Vec3::new(0.31, -0.27, 0.6);
            "a's pose changes while f moves off the identity"
        }
        3 => {
            let mesh = world.get::<TraceMesh>(cast.f).unwrap().clone();
            world.spawn((
                mesh,
                TraceMaterial::default(),
                Transform::from_xyz(-1.6, -1.5, -0.2),
            ));
            "g appears, sharing f's mesh"
        }
        4 => {
            world.entity_mut(cast.a).remove::<PosedVertices>();
            "a stops deforming"
        }
        5 => {
            world.entity_mut(cast.b).insert(sheet("other", 5));
            "b changes mesh"
        }
        6 => {
            let d = world
                .spawn((
                    cast.part.clone(),
                    TraceMaterial::default(),
                    Transform::from_xyz(1.207, -1.093, 0.1),
                ))
                .id();
            cast.d = Some(d);
            "d appears, sharing c's mesh"
        }
        7 => {
            world.entity_mut(cast.b).remove::<TraceMesh>();
            "b loses its mesh"
        }
        8 => {
            world.despawn(cast.a);
            "a disappears"
        }
        9 => {
            world.entity_mut(cast.b).insert(cast.shared.clone());
            "b gets its mesh back"
        }
        10 => {
            let pose = bent(&cast.part, 0.6);
            world.entity_mut(cast.c).insert(pose);
            "c starts deforming"
        }
        11 => {
            let pose = bent(&cast.part, -0.3);
            *world.get_mut::<PosedVertices>(cast.c).unwrap() = pose;
            world.get_mut::<Transform>(cast.c).unwrap().translation = Vec3::new(-0.3, -0.9, 0.4);
            "c's pose changes and c moves"
        }
        12 => {
            world.despawn(cast.d.take().unwrap());
            "d disappears"
        }
        13 => {
            // c's mesh is its own again: c stays baked, its BVH back to the rest pose.
            world.entity_mut(cast.c).remove::<PosedVertices>();
            "c stops deforming"
        }
        14 => {
            let mesh = sheet("e", 6);
            let pose = bent(&mesh, 0.7);
            world.spawn((
                mesh,
                pose,
                TraceMaterial::default(),
                Transform::from_xyz(0.2, 1.4, -0.4).with_scale(Vec3::splat(1.5)),
            ));
            "e appears with a new mesh, deforming from its first frame"
        }
        15 => {
            let meshes: Vec<Entity> = world
                .query_filtered::<Entity, With<TraceMesh>>()
                .iter(world)
                .collect();
            for e in meshes {
                world.despawn(e);
            }
            "every mesh disappears"
        }
        16 => {
            world.spawn((
                cast.shared.clone(),
                TraceMaterial::default(),
                Transform::from_xyz(0.109, 0.097, 0.0),
            ));
            "a mesh appears in the empty scene"
        }
        _ => unreachable!(),
    }
}

const STEPS: usize = 17;

/// Runs the story with the kind `kind_at(frame)` on each frame, checking every frame against
/// brute force.
fn run_story(label: &str, kind_at: impl Fn(usize) -> AccelKind) {
    let mut app = common::small_app(32);
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    let mut cast = spawn_cast(&mut app);
    let mut baked_seen = false;
    for frame in 0..=STEPS {
        let kind = kind_at(frame);
        app.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(kind);
        let what = if frame == 0 {
            "the cast appears"
        } else {
            edit(frame - 1, app.world_mut(), &mut cast)
        };
        app.update();
        let want = common::brute_force_frame(&mut app);
        let got = app.world().resource::<TraceResult>().clone();
        let what = format!("{label}, frame {frame} on {} ({what})", kind.name());
        let hits = common::agree(&what, &want, &got, 1);
        let world = app.world_mut();
        baked_seen |= world.get::<kinetrace::bvh::Baked>(cast.c).is_some();
        let with_structure = world
            .query_filtered::<Entity, (
                With<TraceMesh>,
                Or<(With<kinetrace::bvh::Blas>, With<ObjectAccel>)>,
            )>()
            .iter(world)
            .count();
        let meshes = world
            .query_filtered::<(), With<TraceMesh>>()
            .iter(world)
            .count();
        assert_eq!(with_structure, meshes, "{what}: a mesh without a structure");
        assert_eq!(
            hits > 0,
            meshes > 0,
            "{what}: {hits} pixels hit, {meshes} meshes"
        );
    }
    if (0..=STEPS).any(|f| kind_at(f) == AccelKind::Bvh) {
        assert!(baked_seen, "{label}: the part was never baked");
    }
}

#[test]
fn every_transition_is_traced_right_on_its_frame_under_each_kind() {
    for kind in AccelKind::ALL {
        run_story(kind.name(), |_| kind);
    }
}

#[test]
fn every_transition_is_traced_right_when_the_kind_switches_on_the_same_frame() {
    // Every ordered pair, around and around.
    let cycle = &common::SWITCHES[..6];
    // Three phases, so that each edit meets a different switch in each run.
    for phase in 0..3 {
        run_story(&format!("switching (phase {phase})"), |f| {
            cycle[(f + 2 * phase) % cycle.len()]
        });
    }
}

/// The shadow rays' offset follows the scene's bounds: a far-away object that loses its mesh
/// (the entity stays) no longer widens them in that frame, so an occluder close above the
/// floor, ignored while the offset was wide, shadows it again.
#[test]
fn a_mesh_removed_no_longer_widens_the_shadow_offset_on_that_frame() {
    let mut app = common::small_app(64);
    let world = app.world_mut();
    world.spawn((
        sheet("floor", 3),
        TraceMaterial::default(),
        Transform::from_xyz(0.031, -0.017, 0.0).with_scale(Vec3::splat(4.0)),
    ));
    world.spawn((
        sheet("occluder", 2),
        TraceMaterial::default(),
        Transform::from_xyz(-0.213, 0.127, 1.0),
    ));
    let far = world
        .spawn((
            sheet("far", 1),
            TraceMaterial::default(),
            Transform::from_xyz(5.0e4, 0.0, 0.0),
        ))
        .id();
    let occluded = |app: &App| {
        let r = app.world().resource::<TraceResult>();
        r.occluded.iter().filter(|&&o| o).count()
    };
    app.update();
    let want = common::brute_force_frame(&mut app);
    common::agree("with the far mesh", &want, app.world().resource(), 1);
    assert_eq!(occluded(&app), 0, "the wide offset skips the occluder");
    app.world_mut().entity_mut(far).remove::<TraceMesh>();
    app.update();
    let want = common::brute_force_frame(&mut app);
    assert!(want.occluded.iter().filter(|&&o| o).count() > 20);
    common::agree("without it", &want, app.world().resource(), 1);
}
