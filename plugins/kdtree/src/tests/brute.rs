//! Single-ray traversal against brute force on random soups and rays, for every build.

use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;

use super::util::{
    all_settings, arb_rays_for, arb_triangles, check_closest, runner, uv_sphere, watertight_t,
};
use crate::{KdSettings, KdTree};

/// Builds `tris` with `settings`, validates the tree, and checks every ray's closest and
/// any hit against brute force.
pub fn check_scene(tris: &[Triangle], rays: &[Ray], settings: &KdSettings) -> Result<(), String> {
    let kd = KdTree::build(tris, settings);
    let reference = BruteForce::new(tris);
    let mut s = TraversalStats::default();
    for ray in rays {
        let want = reference.intersect(ray, &mut s);
        let got = kd.intersect(ray, &mut s);
        check_closest(tris, ray, got, want, watertight_t)
            .map_err(|e| format!("{settings:?}: {e}"))?;
        if kd.occluded(ray, &mut s) != want.is_some() {
            return Err(format!(
                "{settings:?}: occluded for {ray:?}: reference {want:?}"
            ));
        }
    }
    kd.validate().map_err(|e| format!("{settings:?}: {e}"))
}

#[test]
fn single_rays_match_brute_force_for_every_build() {
    let scene = arb_triangles(1..400).prop_flat_map(|t| {
        let rays = arb_rays_for(&t, 64);
        (Just(t), rays)
    });
    runner(48)
        .run(&scene, |(tris, rays)| {
            for settings in all_settings() {
                check_scene(&tris, &rays, &settings).map_err(TestCaseError::fail)?;
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn counters_are_added_once_per_ray_and_the_tree_culls() {
    let tris = uv_sphere(16, glam::Vec3::ZERO, 1.0);
    let kd = KdTree::build(&tris, &KdSettings::default());
    let mut s = TraversalStats::default();
    let ray = Ray::infinite(glam::Vec3::new(0.1, 0.2, -5.0), glam::Vec3::Z);
    assert!(kd.intersect(&ray, &mut s).is_some());
    assert!(kd.occluded(&ray, &mut s));
    assert_eq!((s.rays, s.ray_box_tests), (2, 2));
    assert!(s.nodes_visited >= 4 && s.ray_tri_tests >= 2, "{s:?}");
    assert!(
        s.ray_tri_tests < tris.len() as u64 / 8,
        "the tree culls: {s:?}"
    );
}
