//! The two-level structure against the flattened scene: instances (rotated, scaled — some
//! non-uniformly, some mirrored — and translated) of a few meshes, traced through the
//! [`Tlas`], report what brute force over the world-space triangles reports.

use std::sync::Arc;

use bevy_ecs::entity::Entity;
use glam::{Affine3A, Quat, Vec3};
use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle};

use super::util::{Rng, close, corners, icosphere};
use crate::{Bvh, BvhSettings, Instance, Tlas};

fn meshes(rng: &mut Rng) -> Vec<Vec<Triangle>> {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    let sphere = corners(&v, &f);
    let soup: Vec<Triangle> = (0..300)
        .map(|_| {
            let c = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 2.0;
            [c, c + 0.3 * rng.unit(), c + 0.3 * rng.unit()]
        })
        .collect();
    let grid: Vec<Triangle> = (0..10)
        .flat_map(|i| {
            (0..10).flat_map(move |j| {
                let p = |dx: f32, dy: f32| {
                    Vec3::new(
                        (i as f32 + dx) * 0.2 - 1.0,
                        (j as f32 + dy) * 0.2 - 1.0,
                        0.0,
                    )
                };
                [
                    [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)],
                    [p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)],
                ]
            })
        })
        .collect();
    vec![sphere, soup, grid]
}

struct Scene {
    tlas: Tlas,
    reference: BruteForce,
    /// For each reference triangle: (entity, triangle index in its mesh).
    owner: Vec<(Entity, u32)>,
}

fn scene(rng: &mut Rng) -> Scene {
    let meshes = meshes(rng);
    let blases: Vec<Arc<Bvh>> = meshes
        .iter()
        .map(|m| Arc::new(Bvh::build(m, &BvhSettings::default())))
        .collect();
    let mut instances = Vec::new();
    let mut reference = BruteForce::default();
    let mut owner = Vec::new();
    for k in 0..12u32 {
        let m = (k % 3) as usize;
        let scale = match k % 4 {
            0 => Vec3::splat(1.5),
            1 => Vec3::new(0.5, 2.0, 1.0),
            2 => Vec3::new(-1.0, 1.0, 1.3),
            _ => Vec3::new(1.0, 0.7, 0.3),
        };
        let rotation = Quat::from_axis_angle(rng.unit(), rng.f32() * 6.0);
        // On a 4 x 3 lattice, 5 apart: instances do not overlap, so no two tie in t.
        let translation = Vec3::new((k % 4) as f32 * 5.0, (k / 4) as f32 * 5.0, rng.f32());
        let world_from_object =
            Affine3A::from_scale_rotation_translation(scale, rotation, translation);
        let entity = Entity::from_raw_u32(100 + k).unwrap();
        instances.push(Instance::new(
            world_from_object,
            &blases[m].bounds(),
            m as u32,
            entity,
        ));
        reference.push_transformed(&meshes[m], &world_from_object);
        owner.extend((0..meshes[m].len() as u32).map(|i| (entity, i)));
    }
    let tlas = Tlas::build(&instances, blases);
    Scene {
        tlas,
        reference,
        owner,
    }
}

#[test]
fn two_level_equals_flattened() {
    let mut rng = Rng(5);
    let s = scene(&mut rng);
    s.tlas.validate().unwrap();
    assert_eq!(s.tlas.instances().len(), 12);
    let (mut hits, mut stats, mut reference_stats) =
        (0, TraversalStats::default(), TraversalStats::default());
    let rays = 4000;
    for i in 0..rays {
        let o = Vec3::new(7.5, 5.0, 0.0) + 20.0 * rng.unit();
        let target = Vec3::new(
            rng.f32() * 17.0 - 1.0,
            rng.f32() * 12.0 - 1.0,
            rng.f32() * 2.0 - 1.0,
        );
        let tfar = if i % 5 == 0 {
            rng.f32() * 25.0
        } else {
            f32::INFINITY
        };
        // Some rays with non-unit directions: t must still agree.
        let ray = Ray::new(o, (target - o) * (0.5 + rng.f32()), 0.0, tfar);
        let got = s.tlas.intersect(&ray, &mut stats);
        let want = s.reference.intersect(&ray, &mut reference_stats);
        assert_eq!(
            s.tlas.occluded(&ray, &mut stats),
            want.is_some(),
            "occluded {ray:?}"
        );
        match (got, want) {
            (None, None) => {}
            (Some(g), Some(w)) => {
                hits += 1;
                let (entity, prim) = s.owner[w.prim as usize];
                assert_eq!(
                    (g.entity, g.prim),
                    (entity, prim),
                    "{ray:?}: {g:?} vs {w:?}"
                );
                assert!(close(g.t, w.t, 1e-4), "{ray:?}: t {} vs {}", g.t, w.t);
            }
            (g, w) => panic!("{ray:?}: {g:?} vs {w:?}"),
        }
    }
    assert!(hits > rays / 4, "{hits} hits");
    assert!(stats.instances_entered > 0 && stats.rays == 2 * rays as u64);
}

#[test]
fn instances_of_empty_meshes_are_dropped() {
    let blases = vec![Arc::new(Bvh::build(&[], &BvhSettings::default()))];
    let i = Instance::new(
        Affine3A::IDENTITY,
        &blases[0].bounds(),
        0,
        Entity::PLACEHOLDER,
    );
    let tlas = Tlas::build(&[i], blases);
    tlas.validate().unwrap();
    assert!(tlas.instances().is_empty());
    assert!(!tlas.occluded(
        &Ray::infinite(Vec3::ZERO, Vec3::X),
        &mut TraversalStats::default()
    ));
}
