//! The two-level structure against the flattened scene: instances (rotated, scaled — some
//! non-uniformly, some mirrored — and translated) of a few meshes, traced through the
//! [`Tlas`], report what brute force over the world-space triangles reports.

use std::sync::Arc;

use bevy_ecs::entity::Entity;
use glam::{Affine3A, Quat, Vec3};
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle};

use super::util::{Rng, camera, close, corners, icosphere};
use crate::{Bvh, BvhSettings, Instance, Tlas, TriangleTest};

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
    scene_with(rng, |_| false)
}

/// The scene, with the instances `custom(k)` picks placed as custom structures (an
/// object-space brute force over their mesh) instead of BVHs; instance 11 is under the
/// identity.
fn scene_with(rng: &mut Rng, custom: impl Fn(u32) -> bool) -> Scene {
    let meshes = meshes(rng);
    let blases: Vec<Arc<Bvh>> = meshes
        .iter()
        .map(|m| Arc::new(Bvh::build(m, &BvhSettings::default())))
        .collect();
    let customs: Vec<crate::Custom> = meshes
        .iter()
        .map(|m| Arc::new(BruteForce::new(m)) as crate::Custom)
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
        let world_from_object = if k == 11 {
            Affine3A::IDENTITY
        } else {
            Affine3A::from_scale_rotation_translation(scale, rotation, translation)
        };
        let entity = Entity::from_raw_u32(100 + k).unwrap();
        instances.push(if custom(k) {
            Instance::new_custom(world_from_object, &customs[m].bounds(), m as u32, entity)
        } else {
            Instance::new(world_from_object, &blases[m].bounds(), m as u32, entity)
        });
        reference.push_transformed(&meshes[m], &world_from_object);
        owner.extend((0..meshes[m].len() as u32).map(|i| (entity, i)));
    }
    let tlas = Tlas::build_with_customs(&instances, blases, customs);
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

/// Random rays at the scene's lattice from around it, some with a finite `tfar`, some with
/// non-unit directions.
fn lattice_rays(rng: &mut Rng, n: usize) -> Vec<Ray> {
    (0..n)
        .map(|i| {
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
            Ray::new(o, (target - o) * (0.5 + rng.f32()), 0.0, tfar)
        })
        .collect()
}

#[test]
fn custom_instances_answer_as_the_flattened_scene_single_and_packets() {
    let mut rng = Rng(9);
    let s = scene_with(&mut rng, |k| k % 2 == 1);
    s.tlas.validate().unwrap();
    assert_eq!(s.tlas.customs().len(), 3);
    assert_eq!(
        s.tlas
            .instances()
            .iter()
            .filter(|i| matches!(i.object, crate::ObjectRef::Custom(_)))
            .count(),
        6
    );
    let rays = lattice_rays(&mut rng, 4096);
    let mut stats = TraversalStats::default();
    let mut reference_stats = TraversalStats::default();
    let want: Vec<Option<Hit>> = rays
        .iter()
        .map(|r| s.reference.intersect(r, &mut reference_stats))
        .collect();
    let single: Vec<Option<Hit>> = rays
        .iter()
        .map(|r| s.tlas.intersect(r, &mut stats))
        .collect();
    let (mut packed, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
    s.tlas.intersect_many(&rays, &mut packed, &mut stats);
    s.tlas.occluded_many(&rays, &mut occ, &mut stats);
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        assert_eq!(single[i], packed[i], "packet vs single {ray:?}");
        assert_eq!(occ[i], want[i].is_some(), "occluded {ray:?}");
        assert_eq!(
            s.tlas.occluded(ray, &mut stats),
            occ[i],
            "single occluded {ray:?}"
        );
        match (single[i], want[i]) {
            (None, None) => {}
            (Some(g), Some(w)) => {
                hits += 1;
                assert_eq!((g.entity, g.prim), s.owner[w.prim as usize], "{ray:?}");
                assert!(close(g.t, w.t, 1e-4), "{ray:?}: t {} vs {}", g.t, w.t);
            }
            (g, w) => panic!("{ray:?}: {g:?} vs {w:?}"),
        }
    }
    assert!(hits > rays.len() / 4, "{hits} hits");
    // A custom structure's own ray counts are not rays of the top level.
    assert_eq!(stats.rays, 4 * rays.len() as u64);
    // One packet through a lone custom identity instance.
    let lone = Tlas::build_with_customs(
        &[Instance::new_custom(
            Affine3A::IDENTITY,
            &s.tlas.customs()[0].bounds(),
            0,
            Entity::PLACEHOLDER,
        )],
        Vec::new(),
        s.tlas.customs().to_vec(),
    );
    let packet = RayPacket::from_rays(&rays[..64]);
    let mut out = vec![None; 64];
    lone.intersect_packet(&packet, &mut out, &mut stats);
    for (ray, got) in rays[..64].iter().zip(&out) {
        assert_eq!(
            *got,
            s.tlas.customs()[0].intersect(ray, &mut stats),
            "{ray:?}"
        );
    }
}

/// A flat instance wholly behind the rays' origins, reached back to by `tnear < 0`: the top
/// level's boxes and the instance's are flat, so their entry and exit distances are equal and
/// negative (the case `traverse::BACK_PAD` covers), single rays and packets.
#[test]
fn a_flat_instance_behind_the_origin_is_found_with_negative_tnear() {
    let mut rng = Rng(3);
    let grid = meshes(&mut rng).swap_remove(2);
    let blas = Arc::new(Bvh::build(&grid, &BvhSettings::default()));
    let mut reference = BruteForce::default();
    let mut instances = Vec::new();
    for k in 0..2u32 {
        let at = Affine3A::from_translation(Vec3::new(2.5 * k as f32, 0.0, -5.0));
        let e = Entity::from_raw_u32(10 + k).unwrap();
        instances.push(Instance::new(at, &blas.bounds(), 0, e));
        reference.push_transformed(&grid, &at);
    }
    let tlas = Tlas::build(&instances, vec![blas]);
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let o = Vec3::new(
                -0.93 + 0.061 * (i % 8) as f32 + 2.5 * (i / 32) as f32,
                -0.91 + 0.23 * (i / 8 % 4) as f32,
                0.0,
            );
            Ray::new(o, Vec3::Z, -10.0, f32::INFINITY)
        })
        .collect();
    let mut stats = TraversalStats::default();
    let (mut packed, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
    tlas.intersect_many(&rays, &mut packed, &mut stats);
    tlas.occluded_many(&rays, &mut occ, &mut stats);
    for (i, ray) in rays.iter().enumerate() {
        let want = reference.intersect(ray, &mut stats);
        assert!(
            want.is_some(),
            "the reference finds the flat instances {ray:?}"
        );
        let (w, got) = (want.unwrap(), tlas.intersect(ray, &mut stats));
        // Object space rounds differently from the translated reference: t within 1e-4.
        let g = got.unwrap_or_else(|| panic!("single {ray:?}: lost, want {w:?}"));
        assert!(
            close(g.t, w.t, 1e-4),
            "single {ray:?}: t {} vs {}",
            g.t,
            w.t
        );
        assert_eq!(packed[i], got, "packet {ray:?}");
        assert!(tlas.occluded(ray, &mut stats), "single occluded {ray:?}");
        assert!(occ[i], "packet occluded {ray:?}");
    }
}

/// A terrain-like height field and a sphere under the identity that overlap each other and
/// ten instances off it: the top level opened into subtrees of the identity instances
/// (several budgets, none opened with budget 0; subtrees down to a few triangles, so that
/// these small meshes open) answers as brute force over the world-space triangles, single
/// rays and packets, closest and any hit. With the product's floor of triangles per subtree
/// they stay whole.
#[test]
fn opened_identity_instances_answer_as_the_flattened_scene() {
    let mut rng = Rng(21);
    let mut meshes = meshes(&mut rng);
    let n = 40;
    let height = |i: usize, j: usize| ((i * 7 + j * 13) % 11) as f32 * 0.05 - 0.5;
    let at = |i: usize, j: usize| {
        Vec3::new(
            i as f32 * 20.0 / n as f32 - 2.0,
            j as f32 * 15.0 / n as f32 - 2.0,
            height(i, j),
        )
    };
    let terrain: Vec<Triangle> = (0..n)
        .flat_map(|i| {
            (0..n).flat_map(move |j| {
                [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ]
            })
        })
        .collect();
    let (v, f) = icosphere(3, Vec3::new(7.5, 5.0, 0.5), 3.0);
    meshes.push(terrain);
    meshes.push(corners(&v, &f));
    // The identity meshes with either triangle test (the walk below the top level takes
    // each BVH's own).
    for test in [TriangleTest::Watertight, TriangleTest::MollerTrumbore] {
        let settings = BvhSettings {
            triangle_test: test,
            ..BvhSettings::default()
        };
        opened_identity_case(&meshes, &settings, &mut rng);
    }
}

/// [`opened_identity_instances_answer_as_the_flattened_scene`] with the BVHs of `meshes`
/// (the last two placed under the identity, among rotated instances of the others) built
/// with `settings`.
fn opened_identity_case(meshes: &[Vec<Triangle>], settings: &BvhSettings, rng: &mut Rng) {
    let blases: Vec<Arc<Bvh>> = meshes
        .iter()
        .map(|m| Arc::new(Bvh::build(m, settings)))
        .collect();
    let mut instances = Vec::new();
    let mut reference = BruteForce::default();
    let mut owner = Vec::new();
    for k in 0..12u32 {
        let m = if k < 2 {
            3 + k as usize
        } else {
            (k % 3) as usize
        };
        let world_from_object = if k < 2 {
            Affine3A::IDENTITY
        } else {
            let rotation = Quat::from_axis_angle(rng.unit(), rng.f32() * 6.0);
            let translation = Vec3::new((k % 4) as f32 * 5.0, (k / 4) as f32 * 5.0, 1.0);
            Affine3A::from_scale_rotation_translation(Vec3::splat(0.8), rotation, translation)
        };
        let entity = Entity::from_raw_u32(200 + k).unwrap();
        instances.push(Instance::new(
            world_from_object,
            &blases[m].bounds(),
            m as u32,
            entity,
        ));
        reference.push_transformed(&meshes[m], &world_from_object);
        owner.extend((0..meshes[m].len() as u32).map(|i| (entity, i)));
    }
    // Random rays, and a camera's (coherent: whole chunks of a packet reach the same
    // leaves, as in a frame).
    let mut rays = lattice_rays(rng, 4096);
    rays.extend(camera(
        Vec3::new(7.5, 4.0, 14.0),
        Vec3::new(8.0, 5.5, 0.0),
        1.2,
        64,
        64,
    ));
    let mut stats = TraversalStats::default();
    let want: Vec<Option<Hit>> = rays
        .iter()
        .map(|r| reference.intersect(r, &mut stats))
        .collect();
    for budget in [0, 40, 256] {
        let tlas = Tlas::build_opening(&instances, blases.clone(), Vec::new(), budget, 8.0);
        tlas.validate().unwrap();
        let refs = tlas.refs().len();
        if budget == 0 {
            assert_eq!(refs, instances.len());
        } else {
            assert!(refs > instances.len() && refs <= budget, "{refs} leaves");
            // Only the identity instances are opened.
            for r in tlas.refs() {
                assert!(r.root == 0 || tlas.instances()[r.inst as usize].identity);
            }
        }
        let (mut packed, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
        tlas.intersect_many(&rays, &mut packed, &mut stats);
        tlas.occluded_many(&rays, &mut occ, &mut stats);
        let mut hits = 0;
        for (i, ray) in rays.iter().enumerate() {
            let single = tlas.intersect(ray, &mut stats);
            assert_eq!(
                single, packed[i],
                "budget {budget}: packet vs single {ray:?}"
            );
            assert_eq!(
                occ[i],
                want[i].is_some(),
                "budget {budget}: occluded {ray:?}"
            );
            assert_eq!(
                tlas.occluded(ray, &mut stats),
                occ[i],
                "single occluded {ray:?}"
            );
            match (single, want[i]) {
                (None, None) => {}
                (Some(g), Some(w)) => {
                    hits += 1;
                    assert_eq!((g.entity, g.prim), owner[w.prim as usize], "{ray:?}");
                    assert!(close(g.t, w.t, 1e-4), "{ray:?}: t {} vs {}", g.t, w.t);
                }
                (g, w) => panic!(
                    "budget {budget}, {:?}: {ray:?}: {g:?} vs {w:?}",
                    settings.triangle_test
                ),
            }
        }
        assert!(hits > rays.len() / 2, "{hits} hits");
    }
    let product = Tlas::build(&instances, blases);
    product.validate().unwrap();
    assert_eq!(product.refs().len(), instances.len());
}
