//! Coherent grid traversal on camera-like packets: pinhole tiles of 8 x 8 and 16 x 16,
//! shadow packets toward a point light, packets with inactive rays, zero direction
//! components, origins inside and outside the grid, rays that miss it; the same hits with
//! and without mailboxing and culling (with fewer tests when they are on), and at every
//! SIMD level.
//!
//! The SIMD level is process-global: only `every_simd_level_reports_the_same_hits` changes
//! it, and the other tests hold at any level.

use glam::Vec3;
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle};

use super::util::{
    Rng, all_settings, camera, check_all, check_grid, packet_answers, shadow_rays, uv_sphere,
};
use crate::{Grid, GridSettings, SimdLevel, set_simd_level, simd_level};

/// Spheres of different sizes over a floor: occluders for shadow rays, silhouettes for tiles.
fn scene() -> Vec<Triangle> {
    let mut tris = uv_sphere(16, Vec3::new(0.0, 1.0, 0.0), 1.0);
    tris.extend(uv_sphere(8, Vec3::new(-2.0, 0.5, 1.0), 0.5));
    tris.extend(uv_sphere(6, Vec3::new(1.5, 0.3, -1.5), 0.3));
    let s = 6.0;
    tris.push([
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 0.0, s),
    ]);
    tris.push([
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, s),
        Vec3::new(-s, 0.0, s),
    ]);
    tris
}

/// Primary tiles from outside the grid, from inside it, and looking away from everything.
fn primary() -> Vec<(&'static str, Vec<Ray>, usize)> {
    vec![
        (
            "outside 16x16",
            camera(
                Vec3::new(1.0, 3.0, -8.0),
                Vec3::new(0.0, 0.8, 0.0),
                0.5,
                32,
                32,
                16,
            ),
            256,
        ),
        (
            "outside 8x8",
            camera(
                Vec3::new(-7.0, 2.0, 3.0),
                Vec3::new(0.0, 0.5, 0.0),
                0.6,
                32,
                32,
                8,
            ),
            64,
        ),
        (
            "inside 16x16",
            camera(
                Vec3::new(0.5, 1.5, -3.0),
                Vec3::new(0.0, 1.0, 0.0),
                0.9,
                32,
                32,
                16,
            ),
            256,
        ),
        (
            "wide inside",
            camera(
                Vec3::new(0.0, 3.0, 0.0),
                Vec3::new(0.1, 0.0, 0.05),
                2.0,
                16,
                16,
                16,
            ),
            256,
        ),
        (
            "away",
            camera(
                Vec3::new(0.0, 3.0, -8.0),
                Vec3::new(0.0, 3.0, -20.0),
                0.3,
                16,
                16,
                16,
            ),
            256,
        ),
        (
            "straight down z",
            (0..256)
                .map(|i| {
                    let (x, y) = ((i % 16) as f32 * 0.3 - 2.4, (i / 16) as f32 * 0.2);
                    Ray::infinite(Vec3::new(x, y, -9.0), Vec3::Z)
                })
                .collect(),
            256,
        ),
        (
            "zero x and y",
            (0..64)
                .map(|i| {
                    Ray::infinite(
                        Vec3::new(
                            (i % 8) as f32 * 0.25 - 1.0,
                            2.5,
                            (i / 8) as f32 * 0.25 - 1.0,
                        ),
                        -Vec3::Y,
                    )
                })
                .collect(),
            64,
        ),
    ]
}

#[test]
fn camera_tiles_match_brute_force() {
    let tris = scene();
    for (name, rays, size) in primary() {
        let counts = check_all(&tris, &rays, size);
        let (_, c) = counts[4];
        match name {
            "away" => assert_eq!(c.hits, 0, "{name}"),
            _ => assert!(c.hits > rays.len() / 8, "{name}: {} hits", c.hits),
        }
    }
}

#[test]
fn shadow_packets_match_brute_force() {
    let tris = scene();
    let reference = BruteForce::new(&tris);
    let light = Vec3::new(4.0, 6.0, -3.0);
    for (name, rays, size) in primary() {
        let shadow = shadow_rays(&reference, &rays, light, 1e-4 * 17.0);
        if shadow.is_empty() {
            continue;
        }
        let counts = check_all(&tris, &shadow, size);
        let c = counts[4].1;
        assert!(
            c.occluded > 0 && c.occluded < shadow.len(),
            "{name}: {} of {} occluded",
            c.occluded,
            shadow.len()
        );
    }
}

/// Rays of a tile made inactive in every way the engine knows: `tfar < tnear`, `tfar = -inf`,
/// a zero direction, an empty range at the hit.
#[test]
fn inactive_rays_neither_hit_nor_disturb_the_others() {
    let tris = scene();
    let rays = camera(
        Vec3::new(1.0, 3.0, -8.0),
        Vec3::new(0.0, 0.8, 0.0),
        0.5,
        16,
        16,
        16,
    );
    let holed: Vec<Ray> = rays
        .iter()
        .enumerate()
        .map(|(i, r)| match i % 5 {
            0 => Ray::new(r.origin, r.dir, 5.0, 2.0),
            1 => Ray::new(r.origin, r.dir, 0.0, f32::NEG_INFINITY),
            2 if i % 3 == 0 => Ray::new(r.origin, Vec3::ZERO, 0.0, f32::INFINITY),
            _ => *r,
        })
        .collect();
    let grid = Grid::build(&tris, &GridSettings::default());
    check_grid(&tris, &grid, &holed, 256).unwrap();
    let (hits, occ) = packet_answers(&grid, &holed, 256, &mut TraversalStats::default());
    for (i, (h, o)) in hits.iter().zip(&occ).enumerate() {
        if i % 5 <= 1 {
            assert!(h.is_none() && !o, "inactive ray {i} reported {h:?} / {o}");
        }
    }
    assert!(hits.iter().filter(|h| h.is_some()).count() > 50);
}

#[test]
fn rays_that_miss_the_grid_report_nothing() {
    let tris = scene();
    let grid = Grid::build(&tris, &GridSettings::default());
    let rays: Vec<Ray> = (0..256)
        .map(|i| {
            Ray::infinite(
                Vec3::new(20.0 + i as f32 * 0.01, 20.0, -20.0),
                Vec3::new(0.1, 1.0, 0.3),
            )
        })
        .collect();
    let mut s = TraversalStats::default();
    let (hits, occ) = packet_answers(&grid, &rays, 256, &mut s);
    assert!(hits.iter().all(Option::is_none) && occ.iter().all(|o| !o));
    assert_eq!(
        (s.nodes_visited, s.ray_tri_tests),
        (0, 0),
        "no cell visited: {s:?}"
    );
}

/// Mailboxing and culling change no hit (`check_all` checks each variant against brute
/// force) and only ever save tests.
#[test]
fn mailbox_and_culling_save_tests() {
    let tris = scene();
    let reference = BruteForce::new(&tris);
    let rays = camera(
        Vec3::new(1.0, 3.0, -8.0),
        Vec3::new(0.0, 0.8, 0.0),
        0.5,
        64,
        64,
        16,
    );
    let shadow = shadow_rays(&reference, &rays, Vec3::new(4.0, 6.0, -3.0), 1e-3);
    for batch in [&rays, &shadow] {
        let counts = check_all(&tris, batch, 256);
        // Per density: (on, on), (off, off), (mailbox only), (cull only).
        for d in counts.chunks(4) {
            let tests = |k: usize| d[k].1.packet.ray_tri_tests;
            let single = |k: usize| d[k].1.single.ray_tri_tests;
            assert!(
                tests(0) <= tests(2) && tests(2) <= tests(1),
                "{:?}",
                d.iter().map(|x| x.1.packet).collect::<Vec<_>>()
            );
            assert!(tests(0) <= tests(3) && tests(3) <= tests(1));
            assert!(tests(0) < tests(1), "both together save something");
            assert!(single(0) <= single(1));
            assert_eq!(
                d[0].1.packet.nodes_visited, d[1].1.packet.nodes_visited,
                "same cells"
            );
        }
    }
}

/// The packets' cells and tests, from which the paper's table is made, are lower than
/// single rays' tests for a coherent tile set.
#[test]
fn coherent_packets_test_fewer_triangles_per_ray_than_single_rays() {
    let tris = scene();
    let rays = camera(
        Vec3::new(1.0, 3.0, -8.0),
        Vec3::new(0.0, 0.8, 0.0),
        0.5,
        64,
        64,
        16,
    );
    let grid = Grid::build(&tris, &GridSettings::default());
    let c = check_grid(&tris, &grid, &rays, 256).unwrap();
    assert!(c.packet.nodes_visited < c.single.nodes_visited / 4, "{c:?}");
}

/// Digest of what a grid reports for a batch: hits by bits, occlusion.
type Digest = (Vec<Option<(u32, u32, u32, u32)>>, Vec<bool>);

fn digest(grid: &Grid, rays: &[Ray]) -> Digest {
    let (hits, occ) = packet_answers(grid, rays, 256, &mut TraversalStats::default());
    let bits = |h: Hit| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim);
    (hits.into_iter().map(|h| h.map(bits)).collect(), occ)
}

#[test]
fn every_simd_level_reports_the_same_hits() {
    struct Restore;
    impl Drop for Restore {
        fn drop(&mut self) {
            set_simd_level(None);
        }
    }
    let _restore = Restore;
    let tris = scene();
    let reference = BruteForce::new(&tris);
    let mut batches: Vec<Vec<Ray>> = primary().into_iter().map(|b| b.1).collect();
    batches.push(shadow_rays(
        &reference,
        &batches[0],
        Vec3::new(4.0, 6.0, -3.0),
        1e-3,
    ));
    let mut rng = Rng(5);
    batches.push(
        (0..256)
            .map(|_| Ray::infinite(rng.cube() * 3.0, rng.cube()))
            .collect(),
    );
    let grids: Vec<Grid> = all_settings()
        .iter()
        .map(|s| Grid::build(&tris, s))
        .collect();
    let mut first = None;
    for level in [SimdLevel::Baseline, SimdLevel::Avx2, SimdLevel::Avx512] {
        let now = set_simd_level(Some(level));
        assert_eq!(simd_level(), now);
        if now != level {
            eprintln!(
                "{level:?} is not available on this CPU: its copy is not tested here (capped to {now:?})"
            );
        }
        let mut run = Vec::new();
        for grid in &grids {
            for rays in &batches {
                check_grid(&tris, grid, rays, 256).unwrap_or_else(|e| panic!("{now:?}: {e}"));
                run.push(digest(grid, rays));
            }
        }
        match &first {
            None => first = Some((now, run)),
            Some((l, r)) => assert!(*r == run, "{now:?} differs from {l:?}"),
        }
    }
}

#[test]
fn a_packet_of_one_ray_and_an_empty_packet_work() {
    let tris = scene();
    let grid = Grid::build(&tris, &GridSettings::default());
    let r = Ray::infinite(Vec3::new(0.0, 1.0, -5.0), Vec3::Z);
    let mut hits = [None];
    grid.intersect_packet(
        &RayPacket::from_rays(&[r]),
        &mut hits,
        &mut TraversalStats::default(),
    );
    assert_eq!(
        hits[0].map(|h| h.t),
        grid.intersect(&r, &mut TraversalStats::default())
            .map(|h| h.t)
    );
    assert!(hits[0].is_some());
    let mut none: [Option<Hit>; 0] = [];
    grid.intersect_packet(
        &RayPacket::from_rays(&[]),
        &mut none,
        &mut TraversalStats::default(),
    );
}
