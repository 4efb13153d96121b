//! Degenerate scenes: empty, everything in one cell, flat, one huge triangle, a tiny
//! detailed object in a big empty scene, rays in grid planes; and rebuilding in place.

use glam::Vec3;
use kinetrace_engine::{Intersector, Ray, TraversalStats, Triangle};

use super::util::{Rng, camera, check_all, check_cells, uv_sphere};
use crate::{Grid, GridSettings};

fn rays_at(rng: &mut Rng, tris: &[Triangle], n: usize, spread: f32) -> Vec<Ray> {
    (0..n)
        .map(|i| {
            let [a, b, c] = tris[i % tris.len()];
            let target = (a + b + c) / 3.0 + rng.cube() * 0.01 * spread;
            let o = target + rng.cube().normalize_or(Vec3::X) * 3.0 * spread;
            Ray::infinite(o, target - o)
        })
        .collect()
}

#[test]
fn empty_soup_builds_and_hits_nothing() {
    let grid = Grid::build(&[], &GridSettings::default());
    grid.validate().unwrap();
    assert_eq!(grid.space().cells(), 0);
    let r = Ray::infinite(Vec3::ZERO, Vec3::X);
    let mut s = TraversalStats::default();
    assert!(grid.intersect(&r, &mut s).is_none() && !grid.occluded(&r, &mut s));
    check_all(&[], &[r; 20], 16);
    // Only non-finite triangles: nothing to grid either.
    let nan = [[Vec3::NAN, Vec3::X, Vec3::Y]];
    let grid = Grid::build(&nan, &GridSettings::default());
    assert_eq!(grid.space().cells(), 0);
    check_all(&nan, &[r; 5], 5);
}

#[test]
fn every_triangle_in_one_cell() {
    let mut rng = Rng(1);
    // Many triangles in a tiny cluster plus two far corners: the cluster fills one cell.
    let mut tris: Vec<Triangle> = (0..300)
        .map(|_| {
            let c = rng.cube() * 0.01;
            [c, c + rng.cube() * 0.005, c + rng.cube() * 0.005]
        })
        .collect();
    tris.push([
        Vec3::splat(-10.0),
        Vec3::splat(-10.0) + Vec3::X * 0.01,
        Vec3::splat(-10.0) + Vec3::Y * 0.01,
    ]);
    tris.push([
        Vec3::splat(10.0),
        Vec3::splat(10.0) + Vec3::X * 0.01,
        Vec3::splat(10.0) + Vec3::Y * 0.01,
    ]);
    let grid = Grid::build(&tris, &GridSettings::default());
    let s = grid.space();
    let c = s.to_grid(Vec3::ZERO).floor().as_uvec3();
    assert!(
        grid.cell(s.index(c.x, c.y, c.z)).len() >= 250,
        "the cluster shares a cell"
    );
    let rays = rays_at(&mut rng, &tris[..300], 300, 0.01);
    check_all(&tris, &rays, 64);
}

#[test]
fn flat_scene_gets_one_cell_across() {
    let mut rng = Rng(2);
    let tris: Vec<Triangle> = (0..400)
        .map(|_| {
            let c = rng.cube() * 5.0;
            let c = Vec3::new(c.x, 1.5, c.z);
            let e = |r: &mut Rng| {
                let v = r.cube() * 1.5;
                Vec3::new(v.x, 0.0, v.z)
            };
            [c, c + e(&mut rng), c + e(&mut rng)]
        })
        .collect();
    let grid = Grid::build(&tris, &GridSettings::default());
    assert_eq!(grid.space().res.y, 1, "{:?}", grid.space());
    assert!(grid.space().res.x > 10 && grid.space().res.z > 10);
    check_cells(&grid).unwrap();
    let mut rays = camera(
        Vec3::new(0.0, 6.0, -6.0),
        Vec3::new(0.0, 1.5, 0.0),
        0.7,
        32,
        32,
        16,
    );
    // In the plane itself (never a hit: the triangles are edge-on) and just above it.
    rays.extend(
        (0..64).map(|i| Ray::infinite(Vec3::new(-6.0, 1.5, i as f32 * 0.1 - 3.0), Vec3::X)),
    );
    rays.extend(
        (0..64).map(|i| Ray::infinite(Vec3::new(i as f32 * 0.1 - 3.0, 8.0, 0.3), -Vec3::Y)),
    );
    let counts = check_all(&tris, &rays, 64);
    assert!(counts[0].1.hits > 200, "{}", counts[0].1.hits);
}

#[test]
fn one_huge_triangle_across_the_grid() {
    let mut rng = Rng(3);
    let mut tris = uv_sphere(12, Vec3::ZERO, 1.0);
    tris.push([
        Vec3::new(-50.0, -3.0, -50.0),
        Vec3::new(50.0, 3.0, -50.0),
        Vec3::new(0.0, 1.0, 60.0),
    ]);
    let grid = Grid::build(&tris, &GridSettings::default());
    let huge = grid
        .refs()
        .iter()
        .filter(|&&r| (r & 0x7fff_ffff) as usize == tris.len() - 1)
        .count();
    assert!(
        huge > 1 && huge < grid.space().cells() / 2,
        "SAT keeps the huge triangle out of most cells: {huge}"
    );
    let mut rays = rays_at(&mut rng, &tris, 200, 1.0);
    rays.extend(camera(
        Vec3::new(0.0, 20.0, -40.0),
        Vec3::ZERO,
        0.8,
        32,
        32,
        16,
    ));
    check_all(&tris, &rays, 256);
}

#[test]
fn teapot_in_a_stadium() {
    let mut rng = Rng(4);
    let mut tris = uv_sphere(24, Vec3::new(3.0, 0.2, -1.0), 0.05);
    let s = 100.0;
    tris.push([
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 0.0, s),
    ]);
    tris.push([
        Vec3::new(-s, 30.0, -s),
        Vec3::new(s, 30.0, s),
        Vec3::new(-s, 30.0, s),
    ]);
    let mut rays = rays_at(&mut rng, &tris[..tris.len() - 2], 300, 0.05);
    rays.extend(camera(
        Vec3::new(3.0, 0.3, -1.3),
        Vec3::new(3.0, 0.2, -1.0),
        0.3,
        32,
        32,
        16,
    ));
    rays.extend(camera(
        Vec3::new(-40.0, 20.0, -60.0),
        Vec3::ZERO,
        0.5,
        16,
        16,
        16,
    ));
    let counts = check_all(&tris, &rays, 256);
    assert!(counts[0].1.hits > 500);
}

#[test]
fn rays_parallel_to_grid_planes_and_on_cell_boundaries() {
    let mut tris = Vec::new();
    // Unit quads on integer planes, so the grid's cell boundaries fall on them.
    for x in 0..6 {
        for z in 0..6 {
            let (a, b) = (x as f32, z as f32);
            tris.push([
                Vec3::new(a, 0.0, b),
                Vec3::new(a + 1.0, 0.0, b),
                Vec3::new(a + 1.0, 0.0, b + 1.0),
            ]);
            tris.push([
                Vec3::new(a, 0.0, b),
                Vec3::new(a + 1.0, 0.0, b + 1.0),
                Vec3::new(a, 0.0, b + 1.0),
            ]);
            tris.push([
                Vec3::new(3.0, a, b),
                Vec3::new(3.0, a + 1.0, b),
                Vec3::new(3.0, a, b + 1.0),
            ]);
        }
    }
    let mut rays = Vec::new();
    for i in 0..16 {
        for j in 0..16 {
            let (u, v) = (i as f32 * 0.4, j as f32 * 0.4);
            rays.push(Ray::infinite(Vec3::new(-1.0, u, v), Vec3::X));
            rays.push(Ray::infinite(Vec3::new(u, 7.0, v), -Vec3::Y));
            rays.push(Ray::infinite(Vec3::new(u, v, -1.0), Vec3::Z));
            rays.push(Ray::infinite(
                Vec3::new(u, 0.0, -1.0),
                Vec3::new(0.0, 0.0, 1.0),
            ));
            rays.push(Ray::infinite(
                Vec3::new(-1.0, v, -1.0),
                Vec3::new(1.0, 0.0, 1.0),
            ));
        }
    }
    let counts = check_all(&tris, &rays, 64);
    assert!(counts[0].1.hits > 500);
}

#[test]
fn rebuild_in_place_matches_a_fresh_build() {
    let mut rng = Rng(9);
    let mut grid = Grid::default();
    let settings = GridSettings {
        parallel_threshold: 0,
        ..GridSettings::default()
    };
    for frame in 0..4 {
        let n = [500, 2000, 100, 800][frame];
        let tris: Vec<Triangle> = (0..n)
            .map(|_| {
                let c = rng.cube() * (1.0 + frame as f32);
                [c, c + rng.cube() * 0.3, c + rng.cube() * 0.3]
            })
            .collect();
        grid.rebuild(&tris, &settings);
        grid.validate().unwrap();
        let fresh = Grid::build(&tris, &settings);
        assert_eq!(grid.space(), fresh.space());
        assert_eq!(grid.cell_start(), fresh.cell_start());
        for c in 0..grid.space().cells() {
            let mut a = grid.cell(c).to_vec();
            let mut b = fresh.cell(c).to_vec();
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b, "frame {frame} cell {c}");
        }
        check_cells(&fresh).unwrap();
    }
}

#[test]
fn density_sets_about_lambda_n_cells() {
    let mut rng = Rng(8);
    let tris: Vec<Triangle> = (0..5000)
        .map(|_| {
            let c = rng.cube() * Vec3::new(4.0, 1.0, 2.0);
            [c, c + rng.cube() * 0.05, c + rng.cube() * 0.05]
        })
        .collect();
    for density in [0.5f32, 2.0, 8.0] {
        let g = Grid::build(&tris, &GridSettings::default().with_density(density));
        let cells = g.space().cells() as f32;
        let want = density * tris.len() as f32;
        assert!(
            cells > 0.6 * want && cells < 1.6 * want,
            "{density}: {cells} cells"
        );
        let c = g.space().cell;
        assert!(c.max_element() / c.min_element() < 1.3, "cubic cells: {c}");
    }
}

#[test]
fn non_finite_corners_among_many_are_left_out_and_a_handed_over_soup_builds_the_same() {
    let mut rng = Rng(12);
    let mut tris: Vec<Triangle> = (0..9001)
        .map(|_| {
            let c = rng.cube() * 5.0;
            [c, c + rng.cube() * 0.2, c + rng.cube() * 0.2]
        })
        .collect();
    let finite = tris.clone();
    // Non-finite corners in some bounds blocks (and in the tail of one), far outside.
    for (i, bad) in [
        (7, f32::NAN),
        (4100, f32::INFINITY),
        (9000, f32::NEG_INFINITY),
    ] {
        tris[i][i % 3] = Vec3::new(bad, 1e6, -1e6);
    }
    let want = finite
        .iter()
        .enumerate()
        .filter(|(i, _)| ![7, 4100, 9000].contains(i))
        .fold(kinetrace_engine::Aabb::EMPTY, |b, (_, t)| {
            b.union(kinetrace_engine::Aabb::from_points(*t))
        });
    for threshold in [0, usize::MAX] {
        let settings = GridSettings {
            parallel_threshold: threshold,
            ..GridSettings::default()
        };
        let grid = Grid::build(&tris, &settings);
        grid.validate().unwrap();
        assert_eq!(grid.bounds(), want);
        let handed = Grid::build_from_vec(tris.clone(), &settings);
        assert_eq!(handed.space(), grid.space());
        assert_eq!(handed.cell_start(), grid.cell_start());
        assert_eq!(handed.refs(), grid.refs(), "the build is deterministic");
        check_cells(&grid).unwrap();
    }
    let rays = rays_at(&mut rng, &finite, 300, 1.0);
    check_all(&tris, &rays, 64);
}
