//! BVH traversal against brute force on random soups and rays.

use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;

use super::util::{
    all_settings, arb_rays_for, arb_triangles, brute_moller_trumbore, check_closest, corners,
    icosphere, off_triangle, runner, t_on,
};
use crate::{Bvh, BvhSettings, TriangleTest};

/// Two coplanar triangles a ray crosses a few ulp apart, each in its own leaf, whose flat
/// boxes the ray enters at a distance rounded beyond both hits: without the culling
/// allowance ([`crate::traverse::CULL_SLACK`]) the walk visited the farther triangle's leaf
/// first and then culled the nearer one's. Found by the shared exact check.
#[test]
fn coplanar_hits_report_the_closest() {
    let v = glam::Vec3::new;
    let tris = [
        [
            v(5.5411434, 3.6770794, 0.0),
            v(3.0182045, 2.444688, 0.0),
            v(5.1333814, -1.9455674, 0.0),
        ],
        [
            v(8.264429, 0.9847857, 0.0),
            v(2.1979527, 9.375961, 0.0),
            v(-0.5486741, -2.2983563, 0.0),
        ],
    ];
    let ray = Ray::infinite(
        v(-2.9655814, 6.466851, 3.6352959),
        v(7.5479875, -4.6312594, -3.9196453),
    );
    let settings = BvhSettings {
        max_leaf_size: 1,
        ..BvhSettings::default()
    };
    let bvh = Bvh::build(&tris, &settings);
    bvh.validate_against(&tris).unwrap();
    let mut s = TraversalStats::default();
    let want = BruteForce::new(&tris).intersect(&ray, &mut s);
    let t_on = t_on(TriangleTest::Watertight);
    check_closest(&tris, &ray, bvh.intersect(&ray, &mut s), want, t_on).unwrap();
    check_closest(&tris, &ray, bvh.intersect_binary(&ray, &mut s), want, t_on).unwrap();
}

fn check_scene(
    tris: &[Triangle],
    rays: &[Ray],
    settings: &BvhSettings,
) -> Result<(), TestCaseError> {
    let bvh = Bvh::build(tris, settings);
    bvh.validate_against(tris)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let reference = BruteForce::new(tris);
    let mut s = TraversalStats::default();
    for ray in rays {
        let want = match settings.triangle_test {
            TriangleTest::Watertight => reference.intersect(ray, &mut s),
            TriangleTest::MollerTrumbore => brute_moller_trumbore(tris, ray),
        };
        let got = bvh.intersect(ray, &mut s);
        let binary = bvh.intersect_binary(ray, &mut s);
        if settings.triangle_test == TriangleTest::MollerTrumbore
            && [want, got, binary]
                .iter()
                .any(|&h| off_triangle(tris, ray, h))
        {
            continue;
        }
        let t_on = t_on(settings.triangle_test);
        let fail =
            |path: &str, e: String| TestCaseError::fail(format!("{settings:?}, {path}: {e}"));
        check_closest(tris, ray, got, want, t_on).map_err(|e| fail("wide", e))?;
        check_closest(tris, ray, binary, want, t_on).map_err(|e| fail("binary", e))?;
        let any = bvh.occluded(ray, &mut s);
        prop_assert_eq!(any, want.is_some(), "occluded for {:?}", ray);
        prop_assert_eq!(
            bvh.occluded_binary(ray, &mut s),
            want.is_some(),
            "binary occluded for {:?}",
            ray
        );
    }
    Ok(())
}

#[test]
fn bvh_matches_brute_force_for_every_preset_and_test() {
    let scene = arb_triangles(1..500).prop_flat_map(|t| {
        let rays = arb_rays_for(&t, 64);
        (Just(t), rays)
    });
    runner(48)
        .run(&scene, |(tris, rays)| {
            for settings in all_settings() {
                check_scene(&tris, &rays, &settings)?;
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn wide_and_binary_traversals_agree_exactly() {
    let scene = arb_triangles(1..300).prop_flat_map(|t| {
        let rays = arb_rays_for(&t, 64);
        (Just(t), rays)
    });
    runner(32)
        .run(&scene, |(tris, rays)| {
            for settings in all_settings() {
                let bvh = Bvh::build(&tris, &settings);
                let mut s = TraversalStats::default();
                for ray in &rays {
                    let (w, b) = (
                        bvh.intersect(ray, &mut s),
                        bvh.intersect_binary(ray, &mut s),
                    );
                    if w.map(|h| h.t.to_bits()) != b.map(|h| h.t.to_bits()) {
                        let bf = BruteForce::new(&tris).intersect(ray, &mut s);
                        let mt = brute_moller_trumbore(&tris, ray);
                        if settings.triangle_test == TriangleTest::MollerTrumbore
                            && (off_triangle(&tris, ray, w) || off_triangle(&tris, ray, b))
                        {
                            continue;
                        }
                        panic!(
                            "{settings:?} {ray:?}: wide {w:?} binary {b:?} brute {bf:?} mt {mt:?}"
                        );
                    }
                    if settings.triangle_test == TriangleTest::Watertight {
                        prop_assert_eq!(
                            bvh.occluded(ray, &mut s),
                            bvh.occluded_binary(ray, &mut s)
                        );
                    }
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn counters_are_added_once_per_ray() {
    let (v, f) = icosphere(2, glam::Vec3::ZERO, 1.0);
    let tris = corners(&v, &f);
    let bvh = Bvh::build(&tris, &BvhSettings::default());
    let mut s = TraversalStats::default();
    let ray = Ray::infinite(glam::Vec3::new(0.1, 0.2, -5.0), glam::Vec3::Z);
    assert!(bvh.intersect(&ray, &mut s).is_some());
    assert!(bvh.occluded(&ray, &mut s));
    assert_eq!(s.rays, 2);
    assert!(
        s.nodes_visited >= 2 && s.ray_box_tests >= 2 && s.ray_tri_tests >= 2,
        "{s:?}"
    );
    assert!(
        s.ray_tri_tests < tris.len() as u64 / 4,
        "the BVH culls: {s:?}"
    );
}
