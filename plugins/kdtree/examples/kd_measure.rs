//! Standalone measurement of the kd-tree on a world-space triangle soup (the protocol of
//! `../shared/bench/PROTOCOL.md`, primary and shadow rays of a 1024² image, rayon over
//! 16×16 tiles): build times of the exact, approximate and lazy builds, and primary rays
//! single and as packets (Mrays/s, ray–triangle tests and nodes per ray), shadow rays as
//! packets.
//!
//! ```text
//! embree-bench SCENE.glb --frame K --dump-tris /tmp/s.tris
//! cargo run -p kinetrace_kdtree --release --example kd_measure -- SCENE.glb /tmp/s.tris
//! ```
//! The camera and the light come from the glb's node transforms (not animated). Every time
//! is the minimum over `REPS` (default 5) runs after a warm-up. Prints one JSON line.
//! `BUILD_ONLY=N` times N builds only (exact, or approximate with `APPROX=1`).

use std::time::Instant;

use glam::{Mat4, Vec3};
use kinetrace_engine::{Aabb, Hit, Intersector, Ray, RayPacket, TraversalStats};
use kinetrace_kdtree::{KdSettings, KdTree};
use rayon::prelude::*;

// The triangle dumps and protocol camera, read as the BVH's examples read them.
#[path = "../../bvh/examples/common/mod.rs"]
mod common;
use common::{camera_and_light, read_tris};

const SIZE: u32 = 1024;
const TILE: u32 = 16;

fn primary(cam: &Mat4, tan: f32, x: u32, y: u32) -> Ray {
    let u = (2.0 * (x as f32 + 0.5) / SIZE as f32 - 1.0) * tan;
    let v = (1.0 - 2.0 * (y as f32 + 0.5) / SIZE as f32) * tan;
    let d = cam.transform_vector3(Vec3::new(u, v, -1.0)).normalize();
    Ray::infinite(cam.w_axis.truncate(), d)
}

/// One frame's primary rays tile by tile (packets or one by one), then shadow packets from
/// the hits: `(ms primary, ms shadow, hits, sum_t, occluded, primary stats)`.
fn frame(
    kd: &KdTree,
    cam: &Mat4,
    yfov: f32,
    light: Vec3,
    diag: f32,
    packets: bool,
) -> (f64, f64, u64, f64, u64, TraversalStats) {
    let tan = (yfov * 0.5).tan();
    let tiles: Vec<(u32, u32)> = (0..SIZE / TILE)
        .flat_map(|ty| (0..SIZE / TILE).map(move |tx| (tx, ty)))
        .collect();
    let start = Instant::now();
    let prim: Vec<(Vec<Ray>, Vec<Option<Hit>>, TraversalStats)> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let mut s = TraversalStats::default();
            let rays: Vec<Ray> = (ty * TILE..(ty + 1) * TILE)
                .flat_map(|y| (tx * TILE..(tx + 1) * TILE).map(move |x| (x, y)))
                .map(|(x, y)| primary(cam, tan, x, y))
                .collect();
            let mut hits = vec![None; rays.len()];
            if packets {
                kd.intersect_packet(&RayPacket::from_rays(&rays), &mut hits, &mut s);
            } else {
                kd.intersect_each(&rays, &mut hits, &mut s);
            }
            (rays, hits, s)
        })
        .collect();
    let primary_ms = start.elapsed().as_secs_f64() * 1e3;
    let start = Instant::now();
    let occluded: u64 = prim
        .par_iter()
        .map(|(rays, hits, _)| {
            let sh: Vec<Ray> = rays
                .iter()
                .zip(hits)
                .filter_map(|(r, h)| h.map(|h| r.at(h.t)))
                .map(|p| {
                    let to = light - p;
                    let dist = to.length();
                    Ray::new(p, to / dist, 1e-4 * diag, dist * (1.0 - 1e-4))
                })
                .collect();
            let mut occ = vec![false; sh.len()];
            kd.occluded_many(&sh, &mut occ, &mut TraversalStats::default());
            occ.iter().filter(|&&o| o).count() as u64
        })
        .sum();
    let shadow_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut stats = TraversalStats::default();
    let (mut hits, mut sum_t) = (0, 0.0);
    for (_, h, s) in &prim {
        stats.add(s);
        for x in h.iter().flatten() {
            hits += 1;
            sum_t += f64::from(x.t);
        }
    }
    (primary_ms, shadow_ms, hits, sum_t, occluded, stats)
}

fn min(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(f64::INFINITY, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert!(args.len() >= 3, "usage: kd_measure SCENE.glb TRIS");
    let reps: usize = std::env::var("REPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let tris = read_tris(&args[2]);
    let (cam, yfov, light) = camera_and_light(&args[1]);
    let diag = Aabb::from_points(tris.iter().flatten().copied()).diagonal();
    let time_build = |s: &KdSettings| {
        let _ = KdTree::build(&tris, s);
        min((0..reps).map(|_| {
            let t = Instant::now();
            let kd = KdTree::build(&tris, s);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            drop(kd);
            ms
        }))
    };
    if let Ok(n) = std::env::var("BUILD_ONLY") {
        // Builds only (for a profiler): `BUILD_ONLY=N`, exact unless `APPROX=1`.
        let s = if std::env::var("APPROX").is_ok() {
            KdSettings::approximate()
        } else {
            KdSettings::exact()
        };
        let ms = min((0..n.parse().unwrap_or(10)).map(|_| {
            let t = Instant::now();
            drop(KdTree::build(&tris, &s));
            t.elapsed().as_secs_f64() * 1e3
        }));
        println!("{{\"build_ms_min\":{ms:.1}}}");
        return;
    }
    let (exact_ms, approx_ms, lazy_ms) = (
        time_build(&KdSettings::exact()),
        time_build(&KdSettings::approximate()),
        time_build(&KdSettings::lazy()),
    );
    // The lazy build's first frame (top levels built, subtrees built by the rays that reach them).
    let lazy_frame_ms = min((0..reps).map(|_| {
        let t = Instant::now();
        let kd = KdTree::build(&tris, &KdSettings::lazy());
        let _ = frame(&kd, &cam, yfov, light, diag, true);
        t.elapsed().as_secs_f64() * 1e3
    }));
    let mut out = format!(
        "{{\"scene\":\"{}\",\"triangles\":{},\"build_ms\":{{\"exact\":{exact_ms:.1},\"approximate\":{approx_ms:.1},\"lazy_top\":{lazy_ms:.1},\"lazy_first_frame_total\":{lazy_frame_ms:.1}}}",
        args[1].rsplit('/').next().unwrap(),
        tris.len()
    );
    for (name, settings) in [
        ("exact", KdSettings::exact()),
        ("approximate", KdSettings::approximate()),
    ] {
        let kd = KdTree::build(&tris, &settings);
        let b = kd.build_stats();
        out += &format!(
            ",\"{name}\":{{\"sah\":{:.2},\"depth\":{},\"leaves\":{},\"empty_leaves\":{},\"refs_per_leaf\":{:.2},\"refs\":{},\"mb\":{:.1}",
            b.sah_cost,
            b.depth,
            b.leaves,
            b.empty_leaves,
            b.refs_per_leaf,
            b.references,
            b.bytes as f64 / 1e6
        );
        for (mode, packets) in [("single", false), ("packet", true)] {
            let _ = frame(&kd, &cam, yfov, light, diag, packets);
            let runs: Vec<_> = (0..reps)
                .map(|_| frame(&kd, &cam, yfov, light, diag, packets))
                .collect();
            let (p, s) = (min(runs.iter().map(|r| r.0)), min(runs.iter().map(|r| r.1)));
            let r = &runs[0];
            let n = f64::from(SIZE * SIZE);
            out += &format!(
                ",\"{mode}\":{{\"primary_ms\":{p:.1},\"primary_mrays\":{:.2},\"tri_tests_per_ray\":{:.2},\"nodes_per_ray\":{:.2},\"hits\":{},\"sum_t\":{:.1},\"occluded\":{},\"shadow_packet_ms\":{s:.1}}}",
                n / p / 1e3,
                r.5.ray_tri_tests as f64 / n,
                r.5.nodes_visited as f64 / n,
                r.2,
                r.3,
                r.4
            );
        }
        out += "}";
    }
    println!("{out}}}");
}
