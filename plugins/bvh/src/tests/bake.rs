//! Baked entities in an `App` (`bake.rs`): which entities are baked, and that a baked
//! entity is traced where it is, frame after frame, as brute force over its world-space
//! triangles says, with its BVH refitted (not the top level alone) when it moves.

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace_engine::{
    BruteForce, EnginePlugin, FrameStats, Ray, SceneAccel, TraceMesh, TraversalStats, TriangleMesh,
    UpdateAction,
};

use super::util::{Rng, icosphere};
use crate::{Baked, BvhPlugin, DeformingBlas, UpdateSettings};

fn ball(name: &str, levels: u32) -> TraceMesh {
    let (positions, indices) = icosphere(levels, Vec3::ZERO, 1.0);
    TraceMesh::new(TriangleMesh {
        name: name.into(),
        positions,
        normals: None,
        indices,
        ..Default::default()
    })
}

fn app(update: UpdateSettings) -> App {
    let mut app = App::new();
    app.add_plugins((EnginePlugin, BvhPlugin));
    app.insert_resource(update);
    app
}

/// Every mesh entity's world-space triangles.
fn reference(app: &mut App) -> BruteForce {
    let world = app.world_mut();
    let mut q = world.query::<(&TraceMesh, &bevy_transform::components::GlobalTransform)>();
    let mut all = BruteForce::new(&[]);
    for (mesh, placed) in q.iter(world) {
        let tris: Vec<_> = (0..mesh.0.indices.len())
            .map(|i| mesh.0.triangle(i))
            .collect();
        all.push_transformed(&tris, &placed.affine());
    }
    all
}

/// Rays from around the scene toward random points of it; each closest hit's `t` against
/// brute force (the entity and triangle are checked by `t` being the reference's, within a
/// rounding tolerance, since baked and object-space triangles round differently); at least
/// `min_hits` rays hit.
fn check(app: &mut App, rng: &mut Rng, what: &str, min_hits: u32) {
    let want = reference(app);
    let accel = app
        .world()
        .resource::<SceneAccel>()
        .0
        .clone()
        .expect("published");
    let mut hits = 0;
    for _ in 0..400 {
        let origin = rng.unit() * 12.0;
        let target = (rng.unit() * 3.0) * Vec3::new(1.0, 1.0, 0.3);
        let ray = Ray::infinite(origin, (target - origin).normalize());
        let got = accel.intersect(&ray, &mut TraversalStats::default());
        let expect = want.intersect_f64(&ray);
        match (got, expect) {
            (None, None) => {}
            (Some(h), Some((t, _))) => {
                hits += 1;
                assert!(
                    (f64::from(h.t) - t).abs() <= 1e-4 * t,
                    "{what}: t {} vs {t}",
                    h.t
                );
            }
            // A ray grazing a silhouette may go either way by a rounding.
            (g, e) => {
                let t = g.map(|h| f64::from(h.t)).or(e.map(|e| e.0)).unwrap();
                let p = origin.as_dvec3() + ray.dir.as_dvec3() * t;
                assert!(
                    want.triangles().iter().any(|tri| {
                        let [a, b, c] = tri.map(|v| v.as_dvec3());
                        let n = (b - a).cross(c - a);
                        n.length() > 0.0 && (p - a).dot(n.normalize()).abs() < 1e-3
                    }),
                    "{what}: {g:?} vs {e:?}"
                );
            }
        }
    }
    assert!(hits >= min_hits, "{what}: only {hits} hits");
}

/// Hits [`check`] wants: enough that a misplaced object could not go unnoticed.
const MIN_HITS: u32 = 30;

fn turn(app: &mut App, e: Entity, k: u32) {
    let mut t = app.world_mut().get_mut::<Transform>(e).unwrap();
    t.rotation = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.3 * k as f32);
    t.translation = Vec3::new(0.1 * k as f32, -1.0, 0.5);
}

#[test]
fn small_parts_of_their_own_are_baked_and_traced_where_they_are() {
    let mut app = app(UpdateSettings::auto().with_bake_max_triangles(400));
    let mut rng = Rng(0x5eed_ba6e);
    let shared = ball("shared", 1);
    let part = app
        .world_mut()
        .spawn((ball("part", 2), Transform::from_xyz(0.0, -1.0, 0.5)))
        .id();
    let big = app
        .world_mut()
        .spawn((ball("big", 3), Transform::from_xyz(2.5, 1.0, 0.0)))
        .id();
    let pair = [
        app.world_mut()
            .spawn((shared.clone(), Transform::from_xyz(-2.5, 1.0, 0.0)))
            .id(),
        app.world_mut()
            .spawn((shared.clone(), Transform::from_xyz(-2.5, -1.5, 0.0)))
            .id(),
    ];
    let still = app
        .world_mut()
        .spawn((
            ball("still", 1),
            Transform::IDENTITY.with_scale(Vec3::splat(0.3)),
        ))
        .id();
    let home = app
        .world_mut()
        .spawn((ball("home", 1), Transform::IDENTITY))
        .id();
    app.update();
    let baked = |app: &App, e| app.world().get::<Baked>(e).is_some();
    // 320 triangles, its own, off the identity: baked; 1280 triangles: too many; a shared
    // mesh: instances; at the identity: nothing to gain.
    assert!(baked(&app, part) && baked(&app, still));
    assert!(!baked(&app, big) && !baked(&app, pair[0]) && !baked(&app, pair[1]));
    assert!(!baked(&app, home));
    assert!(app.world().get::<DeformingBlas>(part).unwrap().world_space);
    check(&mut app, &mut rng, "frame 0", MIN_HITS);

    for k in 1..6 {
        turn(&mut app, part, k);
        turn(&mut app, pair[0], k);
        app.update();
        let stats = app.world().resource::<FrameStats>();
        // The part's BVH follows it; the shared mesh's instance only moves.
        assert_eq!(stats.objects.len(), 1, "frame {k}: {:?}", stats.objects);
        assert_eq!(stats.objects[0].entity, part);
        assert_ne!(stats.objects[0].action, UpdateAction::Build);
        check(&mut app, &mut rng, &format!("frame {k}"), MIN_HITS);
    }
    // A frame in which nothing moved does no BVH work.
    app.update();
    assert!(app.world().resource::<FrameStats>().objects.is_empty());

    // Once a second entity shares the part's mesh, both are instances of one BVH.
    let mesh = app.world().get::<TraceMesh>(part).unwrap().clone();
    let twin = app
        .world_mut()
        .spawn((mesh, Transform::from_xyz(0.0, 2.0, -1.0)))
        .id();
    app.update();
    assert!(!baked(&app, part) && !baked(&app, twin));
    assert!(app.world().get::<DeformingBlas>(part).is_none());
    check(&mut app, &mut rng, "shared part", MIN_HITS);
    turn(&mut app, part, 7);
    app.update();
    assert!(app.world().resource::<FrameStats>().objects.is_empty());
    check(&mut app, &mut rng, "shared part moved", MIN_HITS);
}

#[test]
fn without_baking_a_moved_part_only_moves_its_instance() {
    let mut app = app(UpdateSettings::auto().with_bake_max_triangles(0));
    let mut rng = Rng(0x0b_a6ed);
    let part = app
        .world_mut()
        .spawn((ball("part", 2), Transform::from_xyz(0.0, -1.0, 0.5)))
        .id();
    app.update();
    assert!(app.world().get::<Baked>(part).is_none());
    for k in 1..4 {
        turn(&mut app, part, k);
        app.update();
        let stats = app.world().resource::<FrameStats>();
        assert!(stats.objects.is_empty() && stats.tlas_builds == 1);
        check(&mut app, &mut rng, &format!("frame {k}"), MIN_HITS);
    }
    // Turning baking on bakes it, traced where it is.
    app.world_mut()
        .resource_mut::<UpdateSettings>()
        .bake_max_triangles = 400;
    app.update();
    assert!(app.world().get::<Baked>(part).is_some());
    turn(&mut app, part, 9);
    app.update();
    check(&mut app, &mut rng, "baked", MIN_HITS);
}
