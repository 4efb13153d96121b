//! Standalone measurement of the kd-tree on a scene's world-space triangle soup (the protocol
//! of `../shared/bench/PROTOCOL.md`, primary and shadow rays of a 1024² image, rayon over
//! 16×16 tiles): build times of the exact, approximate and lazy builds, and primary rays
//! single and as packets (Mrays/s, ray–triangle tests and nodes per ray), shadow rays as
//! packets.
//!
//! ```text
//! cargo run -p kinetrace_kdtree --release --example kd_measure -- assets/bunny.glb --reps 5
//! cargo run -p kinetrace_kdtree --release --example kd_measure -- SCENE.glb --frame K --build-only 10 --approx
//! ```
//! The triangles are the scene's at `--frame` (default 0), through kinetrace's loader, in the
//! order `embree-bench --dump-tris` writes them; the camera and the light are the file's at
//! rest (not animated). Every time is the minimum over `--reps` (default 5) runs after a
//! warm-up. Prints one JSON line. `--build-only [N]` times N builds only (default 10; exact,
//! or approximate with `--approx`). `--help` lists the flags.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use glam::{Mat4, Vec3};
use kinetrace_engine::{Aabb, Hit, Intersector, Ray, RayPacket, TraversalStats};
use kinetrace_kdtree::{KdSettings, KdTree};
use rayon::prelude::*;

/// The kd-tree's builds and its single and packet primary rays and shadow packets on one
/// frame of a scene, as one JSON line.
#[derive(Parser)]
struct Args {
    /// The scene, a glTF 2.0 file (`.glb` or `.gltf`).
    scene: PathBuf,
    /// The frame (at the protocol's 60 fps) whose world-space triangles are measured.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Runs each time is the minimum of, after a warm-up.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    reps: u32,
    /// Times N builds only (for a profiler; N defaults to 10) and prints their minimum;
    /// traces nothing.
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "10", value_parser = clap::value_parser!(u32).range(1..))]
    build_only: Option<u32>,
    /// With `--build-only`, times the approximate build instead of the exact one.
    #[arg(long)]
    approx: bool,
}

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

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kd_measure: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let reps = args.reps as usize;
    let (scene, tris) =
        kinetrace_gltf::load_soup(&args.scene, args.frame).map_err(|e| e.to_string())?;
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
    if let Some(n) = args.build_only {
        // Builds only (for a profiler): `--build-only N`, exact unless `--approx`.
        let s = if args.approx {
            KdSettings::approximate()
        } else {
            KdSettings::exact()
        };
        let ms = min((0..n).map(|_| {
            let t = Instant::now();
            drop(KdTree::build(&tris, &s));
            t.elapsed().as_secs_f64() * 1e3
        }));
        println!("{{\"build_ms_min\":{ms:.1}}}");
        return Ok(());
    }
    let view = scene.view().map_err(|e| e.to_string())?;
    let (cam, yfov, light) = (Mat4::from(view.camera), view.yfov, view.light);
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
        args.scene
            .to_string_lossy()
            .rsplit('/')
            .next()
            .unwrap_or_default(),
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
    Ok(())
}
