//! Edge cases, over every preset and both leaf tests: empty, one triangle, identical
//! triangles, axis-parallel rays in box planes, origins inside boxes, deep trees.

use glam::Vec3;
use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle};

use super::util::{
    Rng, all_settings, brute_moller_trumbore, check_closest, corners, icosphere, t_on,
};
use crate::{Bvh, BvhSettings, Tlas, TriangleTest};

fn reference(tris: &[Triangle], test: TriangleTest, ray: &Ray) -> Option<kinetrace_engine::Hit> {
    match test {
        TriangleTest::Watertight => {
            BruteForce::new(tris).intersect(ray, &mut TraversalStats::default())
        }
        TriangleTest::MollerTrumbore => brute_moller_trumbore(tris, ray),
    }
}

/// Builds `tris` with every setting, validates, and checks `rays` against brute force.
fn check_all(tris: &[Triangle], rays: &[Ray]) {
    for settings in all_settings() {
        let bvh = Bvh::build(tris, &settings);
        bvh.validate_against(tris)
            .unwrap_or_else(|e| panic!("{settings:?}: {e}"));
        let mut s = TraversalStats::default();
        for ray in rays {
            let want = reference(tris, settings.triangle_test, ray);
            let got = bvh.intersect(ray, &mut s);
            let t_on = t_on(settings.triangle_test);
            check_closest(tris, ray, got, want, t_on)
                .unwrap_or_else(|e| panic!("{settings:?}: {e}"));
            let binary = bvh.intersect_binary(ray, &mut s);
            check_closest(tris, ray, binary, want, t_on)
                .unwrap_or_else(|e| panic!("{settings:?}: {e}"));
            assert_eq!(
                bvh.occluded(ray, &mut s),
                want.is_some(),
                "{settings:?} {ray:?}"
            );
            assert_eq!(
                bvh.occluded_binary(ray, &mut s),
                want.is_some(),
                "{settings:?} {ray:?}"
            );
        }
    }
}

fn quad_grid(n: usize) -> Vec<Triangle> {
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, y) = (i as f32, j as f32);
            let p = |dx: f32, dy: f32| Vec3::new(x + dx, y + dy, 0.0);
            out.push([p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)]);
            out.push([p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]);
        }
    }
    out
}

#[test]
fn empty_mesh_builds_and_never_hits() {
    for settings in all_settings() {
        let bvh = Bvh::build(&[], &settings);
        bvh.validate().unwrap();
        assert!(bvh.nodes().is_empty() && bvh.is_empty() && bvh.bounds().is_empty());
        let ray = Ray::infinite(Vec3::ZERO, Vec3::X);
        let mut s = TraversalStats::default();
        assert!(bvh.intersect(&ray, &mut s).is_none());
        assert!(!bvh.occluded(&ray, &mut s));
        assert_eq!(s.rays, 2);
    }
    let tlas = Tlas::empty();
    tlas.validate().unwrap();
    assert!(
        tlas.intersect(
            &Ray::infinite(Vec3::ZERO, Vec3::X),
            &mut TraversalStats::default()
        )
        .is_none()
    );
}

#[test]
fn one_triangle_is_a_root_leaf() {
    let tri = [
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let bvh = Bvh::build(&[tri], &BvhSettings::default());
    assert_eq!(bvh.nodes().len(), 2);
    assert!(bvh.nodes()[0].is_leaf());
    let rays = [
        Ray::infinite(Vec3::new(0.0, 0.0, -2.0), Vec3::Z),
        Ray::infinite(Vec3::new(0.0, 0.0, 2.0), -Vec3::Z),
        Ray::infinite(Vec3::new(5.0, 0.0, -2.0), Vec3::Z),
        Ray::new(Vec3::new(0.0, 0.0, -2.0), Vec3::Z, 0.0, 1.0),
    ];
    check_all(&[tri], &rays);
}

#[test]
fn identical_triangles_split_in_the_middle() {
    let tri = [
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
    ];
    let tris = vec![tri; 1000];
    let bvh = Bvh::build(&tris, &BvhSettings::default());
    assert!(
        bvh.depth() <= 12,
        "median splits keep the tree balanced: {}",
        bvh.depth()
    );
    let rays = [
        Ray::infinite(Vec3::new(0.2, 0.2, 0.0), Vec3::Z),
        Ray::infinite(Vec3::new(0.2, 0.2, 5.0), -Vec3::Z),
        Ray::infinite(Vec3::new(0.9, 0.9, 0.0), Vec3::Z),
    ];
    check_all(&tris, &rays);
}

#[test]
fn zero_area_and_non_finite_triangles_never_poison_the_tree() {
    let mut tris = vec![[Vec3::ZERO; 3], [Vec3::ONE, Vec3::ONE, Vec3::ONE * 2.0]];
    tris.push([Vec3::splat(f32::NAN), Vec3::X, Vec3::Y]);
    tris.push([Vec3::new(f32::INFINITY, 0.0, 0.0), Vec3::X, Vec3::Y]);
    tris.push([
        Vec3::new(0.0, 0.0, 3.0),
        Vec3::new(1.0, 0.0, 3.0),
        Vec3::new(0.0, 1.0, 3.0),
    ]);
    for settings in all_settings() {
        let bvh = Bvh::build(&tris, &settings);
        bvh.validate_against(&tris).unwrap();
        assert!(
            bvh.nodes()
                .iter()
                .all(|n| !n.min.is_nan() && !n.max.is_nan())
        );
    }
    check_all(&tris, &[Ray::infinite(Vec3::new(0.1, 0.1, 0.0), Vec3::Z)]);
}

#[test]
fn axis_parallel_rays_in_box_planes_and_edges_are_not_lost() {
    // Integer grid: rays along x and y lie exactly in box faces (0 * inf = NaN in the slab
    // test), rays along z pass exactly through shared edges and vertices.
    let mut tris = quad_grid(8);
    // A wall standing on the grid, so that in-plane rays have something to hit.
    tris.push([
        Vec3::new(4.0, -1.0, -1.0),
        Vec3::new(4.0, 9.0, -1.0),
        Vec3::new(4.0, 4.0, 3.0),
    ]);
    let mut rays = Vec::new();
    for k in 0..=8 {
        let k = k as f32;
        rays.push(Ray::infinite(Vec3::new(-1.0, k, 0.0), Vec3::X));
        rays.push(Ray::infinite(Vec3::new(9.0, k, 0.0), -Vec3::X));
        rays.push(Ray::infinite(Vec3::new(k, -1.0, 0.0), Vec3::Y));
        for m in 0..=8 {
            rays.push(Ray::infinite(Vec3::new(k, m as f32, -1.0), Vec3::Z));
            rays.push(Ray::infinite(Vec3::new(k + 0.5, m as f32, 1.0), -Vec3::Z));
            rays.push(Ray::infinite(
                Vec3::new(k, m as f32 + 0.25, -3.0),
                Vec3::new(0.0, 0.0, 2.0),
            ));
        }
    }
    check_all(&tris, &rays);
    let bvh = Bvh::build(&tris, &BvhSettings::default());
    let mut s = TraversalStats::default();
    let hits = rays
        .iter()
        .filter(|r| bvh.intersect(r, &mut s).is_some())
        .count();
    assert!(hits > rays.len() / 2, "{hits} of {}", rays.len());
}

#[test]
fn origins_inside_boxes_and_finite_ranges() {
    let mut rng = Rng(11);
    let (v, f) = icosphere(3, Vec3::ZERO, 2.0);
    let mut tris = corners(&v, &f);
    tris.extend(
        quad_grid(6)
            .iter()
            .map(|t| t.map(|p| p * 0.5 - Vec3::splat(1.5))),
    );
    let rays: Vec<Ray> = (0..400)
        .map(|i| {
            let o = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 2.0;
            let far = if i % 3 == 0 {
                0.5 + rng.f32()
            } else {
                f32::INFINITY
            };
            Ray::new(o, rng.unit(), rng.f32() * 0.2, far)
        })
        .collect();
    check_all(&tris, &rays);
}

#[test]
fn pathological_distributions_stay_within_the_stack() {
    // Exponentially spaced triangles make SAH trees deep; median splits cap the depth.
    let tris: Vec<Triangle> = (0..2000)
        .map(|i| {
            let x = 1.01f32.powi(i);
            [
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x * 1.001, 1.0, 0.0),
                Vec3::new(x, 0.0, 1.0),
            ]
        })
        .collect();
    for settings in all_settings() {
        let bvh = Bvh::build(&tris, &settings);
        bvh.validate_against(&tris).unwrap();
        assert!(bvh.depth() <= crate::MAX_DEPTH);
    }
    let rays: Vec<Ray> = (0..50)
        .map(|i| Ray::infinite(Vec3::new(1.01f32.powi(i * 40) + 1e-4, 0.2, -1.0), Vec3::Z))
        .collect();
    check_all(&tris, &rays);
}

#[test]
fn node_layout_is_depth_first_with_children_after_parents() {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    let bvh = Bvh::build(&corners(&v, &f), &BvhSettings::default());
    let nodes = bvh.nodes();
    assert_eq!(nodes.len(), bvh.sah_ratios().len());
    for (i, n) in nodes.iter().enumerate() {
        if i != 1 && !n.is_leaf() {
            assert!(n.left_first as usize > i && n.left_first % 2 == 0);
            assert!(bvh.sah_ratios()[i] > 0.0);
        }
    }
    assert_eq!(core::mem::size_of::<crate::BvhNode>(), 32);
    assert_eq!(
        nodes.as_ptr() as usize % 64,
        0,
        "sibling pairs share a cache line"
    );
}

#[test]
fn rays_in_a_box_face_plane_hit_edges_lying_in_it() {
    // Fences standing on z = 0 with their bottom edge in that plane: every node box has
    // min.z = 0, so rays with dir.z = 0 at z = 0 compute 0 * inf = NaN for that slab, and
    // they reach the fences only through those bottom edges.
    let tris: Vec<Triangle> = (0..64)
        .map(|i| {
            let x = i as f32 * 0.5;
            [
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 4.0, 0.0),
                Vec3::new(x, 2.0, 1.0 + x * 0.01),
            ]
        })
        .collect();
    let rays: Vec<Ray> = (0..40)
        .flat_map(|k| {
            let y = 0.05 + k as f32 * 0.097;
            [
                Ray::infinite(Vec3::new(-1.0, y, 0.0), Vec3::X),
                Ray::infinite(Vec3::new(40.0, y, 0.0), -Vec3::X),
                Ray::infinite(Vec3::new(-1.0, y, 0.0), Vec3::new(1.0, 0.0, -0.0)),
            ]
        })
        .collect();
    let reference = BruteForce::new(&tris);
    assert!(
        rays.iter().all(|r| reference
            .intersect(r, &mut TraversalStats::default())
            .is_some()),
        "the reference hits every bottom edge"
    );
    check_all(&tris, &rays);
}

#[test]
fn rays_with_negative_tnear_find_what_lies_behind_their_origin() {
    // Axis-aligned squares (flat boxes: entry and exit distances equal) behind and in front
    // of the origin, and a ray range reaching back past them.
    let square = |z: f32| -> [Triangle; 2] {
        let p = |x: f32, y: f32| Vec3::new(x, y, z);
        [
            [p(-1.0, -1.0), p(1.0, -1.0), p(1.0, 1.0)],
            [p(-1.0, -1.0), p(1.0, 1.0), p(-1.0, 1.0)],
        ]
    };
    let tris: Vec<Triangle> = [-7.0, -5.0, -2.5, 3.0]
        .into_iter()
        .flat_map(square)
        .collect();
    let mut rays = Vec::new();
    for (i, tnear) in [-10.0f32, -6.0, -3.0, -1.0].into_iter().enumerate() {
        let o = Vec3::new(0.1 * i as f32 - 0.15, 0.2, 0.0);
        rays.push(Ray::new(o, Vec3::Z, tnear, f32::INFINITY));
        rays.push(Ray::new(o, -Vec3::Z, tnear, 4.0));
        rays.push(Ray::new(o, Vec3::new(0.01, 0.02, 1.0), tnear, 2.0));
    }
    check_all(&tris, &rays);
    // Packets too (every ray of the packet with a negative tnear).
    check_packets(&tris, &rays);
}

/// `rays` as packets through the default BVH give brute force's `t`; returns how many hit.
fn check_packets(tris: &[Triangle], rays: &[Ray]) -> usize {
    let bvh = Bvh::build(tris, &crate::BvhSettings::default());
    let mut s = TraversalStats::default();
    let mut packed = vec![None; rays.len()];
    bvh.intersect_many(rays, &mut packed, &mut s);
    let reference = BruteForce::new(tris);
    let mut hits = 0;
    for (ray, got) in rays.iter().zip(&packed) {
        let want = reference.intersect(ray, &mut s);
        hits += usize::from(want.is_some());
        assert_eq!(got.map(|h| h.t), want.map(|h| h.t), "packet {ray:?}");
    }
    hits
}

/// The slab test pads exit distances by multiplying them by `1 + 2 gamma(3)`, which shortens
/// a negative exit: a flat box wholly behind the origin was dropped when `tnear < 0` let the
/// ray reach back to it (entry and exit equal). Such rays now carry an absolute exit slack
/// (`traverse::BACK_PAD`), and packets holding one go ray by ray.
#[test]
fn a_flat_mesh_behind_the_origin_is_found_with_negative_tnear() {
    // Every leaf box is flat in z: entry and exit distances are equal.
    let tris: Vec<Triangle> = quad_grid(8)
        .into_iter()
        .map(|t| t.map(|p| Vec3::new(p.x, p.y, -5.0)))
        .collect();
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let o = Vec3::new(
                0.05 + 0.11 * (i % 8) as f32,
                0.07 + 0.1 * (i / 8) as f32,
                0.0,
            );
            Ray::new(o, Vec3::Z, -10.0, f32::INFINITY)
        })
        .collect();
    check_all(&tris, &rays);
    assert_eq!(
        check_packets(&tris, &rays),
        rays.len(),
        "every ray finds the flat mesh"
    );
}
