//! BVH traversal against brute force on random soups and rays.

use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;

use super::util::{
    all_settings, arb_rays_for, arb_triangles, brute_moller_trumbore, close, off_triangle, runner,
};
use crate::{Bvh, BvhSettings, TriangleTest};

/// The `t` at which `ray` meets triangle `tri` under `test`, if it does within its range.
fn t_on(test: TriangleTest, ray: &Ray, tri: &Triangle) -> Option<f32> {
    match test {
        TriangleTest::Watertight => intersect_watertight(
            &WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar),
            tri,
        )
        .map(|h| h.0),
        TriangleTest::MollerTrumbore => kinetrace_engine::geometry::intersect_moller_trumbore(
            ray.origin, ray.dir, ray.tnear, ray.tfar, tri,
        )
        .map(|h| h.0),
    }
}

/// Checks one closest hit against the reference: same hit or miss, `t` within 1e-5
/// relative, and the same triangle unless the reference's triangle ties in `t`.
pub fn check_closest(
    tris: &[Triangle],
    test: TriangleTest,
    ray: &Ray,
    got: Option<Hit>,
    want: Option<Hit>,
) -> Result<(), String> {
    match (got, want) {
        (None, None) => Ok(()),
        (Some(g), Some(w)) => {
            if !close(g.t, w.t, 1e-5) {
                return Err(format!(
                    "{ray:?}: t {} vs reference {} (prims {} / {})",
                    g.t, w.t, g.prim, w.prim
                ));
            }
            if g.prim != w.prim {
                let tg = t_on(test, ray, &tris[g.prim as usize]);
                if tg.is_none_or(|t| !close(t, w.t, 1e-5)) {
                    return Err(format!(
                        "{ray:?}: prim {} vs reference {} (no tie: {tg:?})",
                        g.prim, w.prim
                    ));
                }
            }
            Ok(())
        }
        (g, w) => Err(format!("{ray:?}: got {g:?}, reference {w:?}")),
    }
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
        check_closest(tris, settings.triangle_test, ray, got, want).map_err(TestCaseError::fail)?;
        check_closest(tris, settings.triangle_test, ray, binary, want)
            .map_err(TestCaseError::fail)?;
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
    let tris = super::util::corners(
        &super::util::icosphere(2, glam::Vec3::ZERO, 1.0).0,
        &super::util::icosphere(2, glam::Vec3::ZERO, 1.0).1,
    );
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
