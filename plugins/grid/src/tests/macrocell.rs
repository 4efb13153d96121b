//! Macrocells change which cells a single ray visits, never what it finds: with them on and
//! off, the walk reports the same hits bit for bit (and brute force's), tests the same
//! triangles, and visits no more cells; in mostly empty scenes it visits fewer.

use glam::Vec3;
use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;

use super::util::{
    Rng, arb_rays_for, arb_triangles, camera, check_closest, runner, uv_sphere, watertight_t,
};
use crate::{Grid, GridSettings};

/// Single-ray counters of `rays` with macrocells `on`, after checking every answer against
/// brute force.
fn walk(
    tris: &[Triangle],
    rays: &[Ray],
    settings: GridSettings,
    on: bool,
) -> Result<TraversalStats, String> {
    let grid = Grid::build(tris, &settings.with_macrocells(on));
    let reference = BruteForce::new(tris);
    let (mut s, mut r) = (TraversalStats::default(), TraversalStats::default());
    for ray in rays {
        check_closest(
            tris,
            ray,
            grid.intersect(ray, &mut s),
            reference.intersect(ray, &mut r),
            watertight_t,
        )?;
        if grid.occluded(ray, &mut s) != reference.occluded(ray, &mut r) {
            return Err(format!("occluded {ray:?}"));
        }
    }
    Ok(s)
}

fn compare(tris: &[Triangle], rays: &[Ray]) -> Result<(TraversalStats, TraversalStats), String> {
    for density in [0.25, GridSettings::DEFAULT_DENSITY, 8.0] {
        let settings = GridSettings::default().with_density(density);
        let (on, off) = (
            walk(tris, rays, settings, true)?,
            walk(tris, rays, settings, false)?,
        );
        if on.ray_tri_tests != off.ray_tri_tests || on.nodes_visited > off.nodes_visited {
            return Err(format!("density {density}: on {on:?}, off {off:?}"));
        }
        if density == GridSettings::DEFAULT_DENSITY {
            return Ok((on, off));
        }
    }
    unreachable!("the default density is in the list")
}

#[test]
fn random_soups_find_the_same_hits_with_and_without_macrocells() {
    let strategy =
        arb_triangles(0..120).prop_flat_map(|tris| (Just(tris.clone()), arb_rays_for(&tris, 80)));
    runner(48)
        .run(&strategy, |(tris, rays)| {
            compare(&tris, &rays).map_err(TestCaseError::fail)?;
            Ok(())
        })
        .unwrap();
}

#[test]
fn a_teapot_in_an_empty_hall_is_reached_in_fewer_steps() {
    let mut rng = Rng(11);
    let c = Vec3::new(3.0, 0.2, -1.0);
    // A detailed sphere, and a small triangle at each corner of a 200-wide hall, so the grid
    // spans the hall and nearly every block is empty.
    let mut tris = uv_sphere(24, c, 0.5);
    for k in 0..8 {
        let corner = Vec3::new(
            if k & 1 == 0 { -100.0 } else { 100.0 },
            if k & 2 == 0 { -100.0 } else { 100.0 },
            if k & 4 == 0 { -100.0 } else { 100.0 },
        );
        tris.push([corner, corner + Vec3::X, corner + Vec3::Y]);
    }
    let mut rays = camera(Vec3::new(-60.0, 40.0, -80.0), c, 0.01, 32, 32, 16);
    // Rays along the grid's planes and axes, and from inside blocks in every direction.
    for i in 0..400 {
        let o = c + rng.cube() * 90.0;
        let d = match i % 4 {
            0 => Vec3::X,
            1 => -Vec3::Z,
            2 => Vec3::new(1.0, -1.0, 0.0),
            _ => c - o + rng.cube(),
        };
        rays.push(Ray::infinite(o, d));
    }
    let (on, off) = compare(&tris, &rays).unwrap();
    assert!(
        on.nodes_visited * 2 < off.nodes_visited,
        "macrocells should halve the steps here: {} vs {}",
        on.nodes_visited,
        off.nodes_visited
    );
}

/// Rays leaving the grid through blocks that reach past its last cells (resolutions that are
/// not multiples of the block edge): the walk leaves the grid there, not at the block's side.
#[test]
fn rays_leave_through_blocks_cut_by_the_grid_side() {
    let mut rng = Rng(12);
    let mut tris = uv_sphere(16, Vec3::splat(-9.0), 0.7);
    tris.push([
        Vec3::splat(10.0),
        Vec3::new(9.9, 10.0, 10.0),
        Vec3::new(10.0, 9.9, 10.0),
    ]);
    let mut rays = Vec::new();
    for i in 0..3000 {
        let o = rng.cube() * 9.5;
        let d = match i % 5 {
            0 => Vec3::X,
            1 => Vec3::Y,
            2 => Vec3::Z,
            3 => Vec3::ONE,
            _ => rng.cube(),
        };
        rays.push(Ray::infinite(o, d));
        // Near the far corner, outward on every axis: the last row of the last slice.
        let o = Vec3::splat(8.0) + rng.cube() * 1.9;
        rays.push(Ray::infinite(o, Vec3::ONE + rng.cube() * 0.5));
    }
    for density in [0.3, 1.0, 3.0, 5.0] {
        let settings = GridSettings::default().with_density(density);
        let res = Grid::build(&tris, &settings).space().res;
        let (on, off) = (
            walk(&tris, &rays, settings, true).unwrap(),
            walk(&tris, &rays, settings, false).unwrap(),
        );
        assert_eq!(
            on.ray_tri_tests, off.ray_tri_tests,
            "density {density}, res {res}"
        );
        assert!(
            on.nodes_visited <= off.nodes_visited,
            "density {density}, res {res}"
        );
    }
}
