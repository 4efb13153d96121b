//! Random soups (with degenerate triangles) and rays: single rays and packets against brute
//! force, for every traversal variant.

use proptest::prelude::*;

use super::util::{arb_rays_for, arb_triangles, check_all, check_cells, runner};
use crate::{Grid, GridSettings};

#[test]
fn random_soups_match_brute_force() {
    let strategy = arb_triangles(0..120).prop_flat_map(|tris| {
        let rays = arb_rays_for(&tris, 80);
        (
            Just(tris),
            rays,
            prop_oneof![Just(1usize), Just(7), Just(16), Just(80)],
        )
    });
    runner(48)
        .run(&strategy, |(tris, rays, size)| {
            check_all(&tris, &rays, size);
            Ok(())
        })
        .unwrap();
}

#[test]
fn random_soups_list_every_overlapped_cell() {
    runner(32)
        .run(&arb_triangles(1..40), |tris| {
            for density in [0.5, 4.0, 30.0] {
                let grid = Grid::build(&tris, &GridSettings::default().with_density(density));
                grid.validate()
                    .map_err(|e| TestCaseError::fail(e.to_string()))?;
                check_cells(&grid).map_err(TestCaseError::fail)?;
            }
            Ok(())
        })
        .unwrap();
}
