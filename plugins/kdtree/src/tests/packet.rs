//! The packet path (`intersect_many` / `occluded_many`, so packets of up to 256 rays)
//! against the single-ray path bit for bit (the same `t`, `u`, `v`; another triangle only
//! when it ties in `t`) and against brute force: random soups and packets (proptest),
//! pinhole-camera tiles of 8 x 8 and 16 x 16 from outside and inside the tree's box, shadow
//! packets toward a point light, packets with inactive rays and with zero direction
//! components, packets that miss; every SIMD level against the others; the lazy tree traced
//! from several threads at once.
//!
//! The SIMD level is process-global: only `every_simd_level_reports_the_same_hits` changes
//! it (and restores it); the other tests hold at any level.

use glam::Vec3;
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;
use rayon::prelude::*;

use super::util::{
    Rng, all_settings, arb_rays_for, arb_triangles, check_closest, runner, uv_sphere, watertight_t,
};
use crate::{KdSettings, KdTree, SimdLevel, set_simd_level, simd_level};

/// Traces `rays` through `kd` as packets and one by one, and compares: packets against
/// single rays bit for bit, single rays against brute force. Returns the hits and the
/// occlusion answers of the packet path.
pub(super) fn check_packets(
    tris: &[Triangle],
    kd: &KdTree,
    rays: &[Ray],
) -> Result<(Vec<Option<Hit>>, Vec<bool>), String> {
    let mut s = TraversalStats::default();
    let single: Vec<Option<Hit>> = rays.iter().map(|r| kd.intersect(r, &mut s)).collect();
    let single_occ: Vec<bool> = rays.iter().map(|r| kd.occluded(r, &mut s)).collect();
    let garbage = Hit::soup(f32::NAN, f32::NAN, f32::NAN, u32::MAX - 1);
    let mut many = vec![Some(garbage); rays.len()];
    let mut many_occ: Vec<bool> = single_occ.iter().map(|o| !o).collect();
    let mut ps = TraversalStats::default();
    kd.intersect_many(rays, &mut many, &mut ps);
    kd.occluded_many(rays, &mut many_occ, &mut ps);
    if ps.rays != 2 * rays.len() as u64 {
        return Err(format!("{} rays counted for 2 x {}", ps.rays, rays.len()));
    }
    let reference = BruteForce::new(tris);
    for (i, ray) in rays.iter().enumerate() {
        let at = |e: String| format!("ray {i} of {}: {e}", rays.len());
        let want = reference.intersect(ray, &mut s);
        check_closest(tris, ray, single[i], want, watertight_t)
            .map_err(|e| at(format!("single vs brute force: {e}")))?;
        check_closest(tris, ray, many[i], single[i], watertight_t)
            .map_err(|e| at(format!("packet vs single: {e}")))?;
        if many_occ[i] != single_occ[i] || single_occ[i] != want.is_some() {
            return Err(at(format!(
                "occluded: packet {} single {} reference {want:?}",
                many_occ[i], single_occ[i]
            )));
        }
    }
    Ok((many, many_occ))
}

#[test]
fn random_packets_match_single_rays_and_brute_force() {
    let scene = arb_triangles(1..300).prop_flat_map(|t| {
        let rays = (1usize..300).prop_flat_map({
            let t = t.clone();
            move |n| arb_rays_for(&t, n)
        });
        (Just(t), rays)
    });
    runner(32)
        .run(&scene, |(tris, rays)| {
            for settings in all_settings() {
                let kd = KdTree::build(&tris, &settings);
                check_packets(&tris, &kd, &rays)
                    .map_err(|e| TestCaseError::fail(format!("{settings:?}: {e}")))?;
            }
            Ok(())
        })
        .unwrap();
}

/// Two spheres over a floor and a back wall: what a camera sees.
fn room() -> Vec<Triangle> {
    let mut tris = uv_sphere(24, Vec3::new(0.0, 1.0, 0.0), 1.0);
    tris.extend(uv_sphere(10, Vec3::new(2.0, 0.5, 1.0), 0.5));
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
    tris.push([
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 4.0, -s),
    ]);
    tris.push([
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 4.0, -s),
        Vec3::new(-s, 4.0, -s),
    ]);
    tris
}

/// Primary rays of a pinhole camera at `eye` looking at `at`, in `tile` x `tile` tiles of a
/// `size` x `size` image, tile by tile (the order packets are made in).
fn camera(eye: Vec3, at: Vec3, size: usize, tile: usize) -> Vec<Ray> {
    let f = (at - eye).normalize();
    let r = f.cross(Vec3::Y).normalize_or(Vec3::X);
    let u = r.cross(f);
    let mut out = Vec::new();
    for ty in (0..size).step_by(tile) {
        for tx in (0..size).step_by(tile) {
            for y in ty..ty + tile {
                for x in tx..tx + tile {
                    let sx = (2.0 * (x as f32 + 0.5) / size as f32 - 1.0) * 0.6;
                    let sy = (1.0 - 2.0 * (y as f32 + 0.5) / size as f32) * 0.6;
                    out.push(Ray::infinite(eye, f + sx * r + sy * u));
                }
            }
        }
    }
    out
}

/// Shadow rays from the hits of `primary` toward `light`, as the protocol makes them.
fn shadows(primary: &[Ray], hits: &[Option<Hit>], light: Vec3) -> Vec<Ray> {
    primary
        .iter()
        .zip(hits)
        .filter_map(|(r, h)| h.map(|h| r.at(h.t)))
        .map(|p| {
            let d = light - p;
            Ray::new(p, d.normalize(), 1e-4 * 12.0, d.length() * (1.0 - 1e-4))
        })
        .collect()
}

#[test]
fn camera_tiles_and_shadow_packets_match() {
    let tris = room();
    let views = [
        (Vec3::new(0.0, 2.0, 8.0), Vec3::new(0.0, 1.0, 0.0), 8),
        (Vec3::new(0.0, 2.0, 8.0), Vec3::new(0.0, 1.0, 0.0), 16),
        // Inside the tree's box, looking at the spheres and the walls.
        (Vec3::new(3.0, 1.5, 3.0), Vec3::new(0.0, 1.0, 0.0), 16),
        // Down the z axis exactly: the centre rays have zero x and y components.
        (Vec3::new(0.0, 1.0, 5.0), Vec3::new(0.0, 1.0, 0.0), 16),
        // Away from everything: packets that miss.
        (Vec3::new(0.0, 2.0, 8.0), Vec3::new(0.0, 4.0, 20.0), 16),
    ];
    for settings in [
        KdSettings::exact(),
        KdSettings::approximate(),
        KdSettings::lazy(),
    ] {
        let kd = KdTree::build(&tris, &settings);
        for (eye, at, tile) in views {
            let rays = camera(eye, at, 32, tile);
            let (hits, _) = check_packets(&tris, &kd, &rays).unwrap();
            let light = Vec3::new(2.0, 3.5, 3.0);
            let sh = shadows(&rays, &hits, light);
            let (_, occ) = check_packets(&tris, &kd, &sh).unwrap();
            if at.z < 10.0 {
                assert!(hits.iter().filter(|h| h.is_some()).count() > rays.len() / 2);
                assert!(
                    occ.iter().any(|&o| o) && occ.iter().any(|&o| !o),
                    "some shadow rays are blocked"
                );
            } else {
                assert!(hits.iter().all(|h| h.is_none()));
            }
        }
    }
}

#[test]
fn inactive_rays_and_zero_components_in_a_packet() {
    let tris = room();
    let kd = KdTree::build(&tris, &KdSettings::default());
    let mut rays = camera(Vec3::new(0.0, 1.0, 5.0), Vec3::new(0.0, 1.0, 0.0), 16, 16);
    for (i, r) in rays.iter_mut().enumerate() {
        match i % 7 {
            0 => r.tfar = f32::NEG_INFINITY,
            1 => (r.tnear, r.tfar) = (3.0, 2.0),
            2 => r.dir.x = 0.0,
            3 => r.dir = Vec3::new(0.0, 0.0, -1.0),
            4 => r.dir = Vec3::new(0.0, -1.0, 0.0),
            _ => {}
        }
    }
    let (hits, occ) = check_packets(&tris, &kd, &rays).unwrap();
    for i in (0..rays.len()).filter(|i| i % 7 < 2) {
        assert!(hits[i].is_none() && !occ[i], "ray {i} is inactive");
    }
    assert!(hits.iter().any(|h| h.is_some()));
}

#[test]
fn every_simd_level_reports_the_same_hits() {
    let tris = room();
    let kd = KdTree::build(&tris, &KdSettings::default());
    let rays = camera(Vec3::new(0.0, 2.0, 8.0), Vec3::new(0.0, 1.0, 0.0), 32, 16);
    let before = simd_level();
    let mut answers = Vec::new();
    for level in [SimdLevel::Baseline, SimdLevel::Avx2, SimdLevel::Avx512] {
        let now = set_simd_level(Some(level));
        if now != level {
            eprintln!(
                "{level:?} is not available on this CPU: its copy is not tested here (capped to {now:?})"
            );
        }
        let (hits, occ) = check_packets(&tris, &kd, &rays).unwrap();
        let bits: Vec<_> = hits
            .iter()
            .map(|h| h.map(|h| (h.t.to_bits(), h.u.to_bits(), h.v.to_bits(), h.prim)))
            .collect();
        answers.push((now, bits, occ));
    }
    set_simd_level(Some(before));
    assert_eq!(answers[0].0, SimdLevel::Baseline);
    for a in &answers[1..] {
        assert!(
            a.1 == answers[0].1 && a.2 == answers[0].2,
            "{:?} differs from the baseline",
            a.0
        );
    }
}

#[test]
fn the_lazy_tree_traced_from_several_threads_gives_the_same_hits() {
    let mut rng = Rng(11);
    let mut tris = room();
    for _ in 0..2000 {
        let a = Vec3::new(0.0, 2.0, 0.0) + 4.0 * rng.cube();
        tris.push([a, a + 0.2 * rng.cube(), a + 0.2 * rng.cube()]);
    }
    let eager = KdTree::build(&tris, &KdSettings::exact());
    let rays = camera(Vec3::new(0.0, 2.0, 8.0), Vec3::new(0.0, 1.0, 0.0), 64, 16);
    let mut s = TraversalStats::default();
    let want: Vec<Option<Hit>> = rays.iter().map(|r| eager.intersect(r, &mut s)).collect();
    for settings in [
        KdSettings {
            lazy_below: 32,
            ..KdSettings::lazy()
        },
        KdSettings {
            lazy_below: 32,
            ..KdSettings::exact().with_lazy(true)
        },
    ] {
        let lazy = KdTree::build(&tris, &settings);
        assert_eq!(lazy.lazy_subtrees().0, 0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(4)
            .build()
            .unwrap();
        let got: Vec<(usize, Vec<Option<Hit>>)> = pool.install(|| {
            rays.par_chunks(256)
                .enumerate()
                .map(|(i, chunk)| {
                    let mut s = TraversalStats::default();
                    let mut h = vec![None; chunk.len()];
                    if i % 2 == 0 {
                        lazy.intersect_many(chunk, &mut h, &mut s);
                    } else {
                        lazy.intersect_each(chunk, &mut h, &mut s);
                    }
                    (i, h)
                })
                .collect()
        });
        for (i, h) in got {
            for (j, g) in h.iter().enumerate() {
                let k = i * 256 + j;
                check_closest(&tris, &rays[k], *g, want[k], watertight_t).unwrap();
            }
        }
        assert!(lazy.lazy_subtrees().0 > 0);
        lazy.validate().unwrap();
    }
}
