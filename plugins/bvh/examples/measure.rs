//! Standalone measurement of the BVH on a scene's world-space triangle soup, for comparing
//! with Embree on the same machine (`../shared/bench/PROTOCOL.md`): build time (median of 7)
//! and the protocol's 1024² primary rays and shadow rays, traced with rayon over 32×32 tiles.
//!
//! ```text
//! cargo run -p kinetrace_bvh --release --example measure -- assets/bunny.glb --preset medium --test wt
//! cargo run -p kinetrace_bvh --release --example measure -- SCENE.glb --frame K --reps 9 --best --tlas
//! cargo run -p kinetrace_bvh --release --example measure -- SCENE.glb --build-only 20 --trav-cost 1.2 --bins 16
//! embree-bench SCENE.glb --trace single --frame K     # Embree on the same soup
//! ```
//! The triangles are the scene's at `--frame` (default 0), through kinetrace's loader, in the
//! order `embree-bench --dump-tris` writes them; the camera and the light are the file's at
//! rest (static scenes). Prints one JSON line (build median of 7, primary and shadow medians
//! of `--reps` frames after a warm-up, or their best with `--best`). `--build-only N` times N
//! builds only; `--trav-cost` and `--bins` override the preset. `RAYON_NUM_THREADS=1` (rayon's
//! own variable) gives stable single-core numbers on a busy machine. `--tlas` traces through a
//! top level holding the soup as one identity instance, to measure what the two-level step
//! costs. `--help` lists the flags.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use glam::{Mat4, Vec3};
use kinetrace_bvh::{Bvh, BvhSettings, TriangleTest};
use kinetrace_engine::{Aabb, Intersector, Ray, TraversalStats, Triangle};
use rayon::prelude::*;

/// The BVH's build time and the protocol's primary and shadow rays on one frame of a scene,
/// as one JSON line.
#[derive(Parser)]
struct Args {
    /// The scene, a glTF 2.0 file (`.glb` or `.gltf`).
    scene: PathBuf,
    /// The frame (at the protocol's 60 fps) whose world-space triangles are measured.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// The build preset.
    #[arg(long, value_enum, default_value_t = Preset::Medium)]
    preset: Preset,
    /// The ray–triangle test: watertight or Möller–Trumbore.
    #[arg(long, value_enum, default_value_t = Test::Wt)]
    test: Test,
    /// Overrides the preset's SAH traversal cost.
    #[arg(long, value_name = "COST")]
    trav_cost: Option<f32>,
    /// Overrides the preset's number of SAH bins.
    #[arg(long, value_name = "N")]
    bins: Option<u32>,
    /// Times N builds only and prints their median and minimum; traces nothing.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    build_only: Option<u32>,
    /// Traced frames timed after the warm-up.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    reps: u32,
    /// Reports the best primary and shadow times of the frames instead of their medians.
    #[arg(long)]
    best: bool,
    /// Traces through a top level holding the soup as one identity instance.
    #[arg(long)]
    tlas: bool,
}

/// [`BvhSettings`]' presets.
#[derive(Clone, Copy, ValueEnum)]
enum Preset {
    /// `BvhSettings::fast()`.
    Fast,
    /// `BvhSettings::medium()`.
    Medium,
    /// `BvhSettings::high()`.
    High,
}

/// The ray–triangle tests.
#[derive(Clone, Copy, PartialEq, ValueEnum)]
enum Test {
    /// Watertight (the presets' own).
    Wt,
    /// Möller–Trumbore.
    Mt,
}

const SIZE: u32 = 1024;
const TILE: u32 = 32;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

struct Frame {
    hits: u64,
    sum_t: f64,
    occluded: u64,
    primary_ms: f64,
    shadow_ms: f64,
    stats: TraversalStats,
    shadow_stats: TraversalStats,
}

/// A tile's primary hits `(x, y, t)` and counters.
type TileHits = (Vec<(u32, u32, f32)>, TraversalStats);

fn primary_dir(cam: &Mat4, tan: f32, x: u32, y: u32) -> Vec3 {
    let u = (2.0 * (x as f32 + 0.5) / SIZE as f32 - 1.0) * tan;
    let v = (1.0 - 2.0 * (y as f32 + 0.5) / SIZE as f32) * tan;
    cam.transform_vector3(Vec3::new(u, v, -1.0)).normalize()
}

fn trace(accel: &dyn Intersector, cam: &Mat4, yfov: f32, light: Vec3, diag: f32) -> Frame {
    let eye = cam.w_axis.truncate();
    let tan = (yfov * 0.5).tan();
    let tiles: Vec<(u32, u32)> = (0..SIZE / TILE)
        .flat_map(|ty| (0..SIZE / TILE).map(move |tx| (tx, ty)))
        .collect();
    let start = Instant::now();
    let prim: Vec<TileHits> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let mut s = TraversalStats::default();
            let mut out = Vec::new();
            for y in ty * TILE..(ty + 1) * TILE {
                for x in tx * TILE..(tx + 1) * TILE {
                    let d = primary_dir(cam, tan, x, y);
                    if let Some(h) = accel.intersect(&Ray::infinite(eye, d), &mut s) {
                        out.push((x, y, h.t));
                    }
                }
            }
            (out, s)
        })
        .collect();
    let primary_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut stats = TraversalStats::default();
    let mut hits = 0;
    let mut sum_t = 0.0;
    for (h, s) in &prim {
        stats.add(s);
        hits += h.len() as u64;
        sum_t += h.iter().map(|&(_, _, t)| f64::from(t)).sum::<f64>();
    }
    let start = Instant::now();
    let shadow: Vec<(u64, TraversalStats)> = prim
        .par_iter()
        .map(|(h, _)| {
            let mut s = TraversalStats::default();
            let n = h
                .iter()
                .filter(|&&(x, y, t)| {
                    let p = eye + t * primary_dir(cam, tan, x, y);
                    let to = light - p;
                    let dist = to.length();
                    let ray = Ray::new(p, to / dist, 1e-4 * diag, dist * (1.0 - 1e-4));
                    accel.occluded(&ray, &mut s)
                })
                .count() as u64;
            (n, s)
        })
        .collect();
    let occluded = shadow.iter().map(|s| s.0).sum();
    let mut shadow_stats = TraversalStats::default();
    for (_, s) in &shadow {
        shadow_stats.add(s);
    }
    let shadow_ms = start.elapsed().as_secs_f64() * 1e3;
    Frame {
        hits,
        sum_t,
        occluded,
        primary_ms,
        shadow_ms,
        stats,
        shadow_stats,
    }
}

/// The preset and triangle test of the command line, `--trav-cost` and `--bins` over them.
fn settings_from(args: &Args) -> BvhSettings {
    let mut settings = match args.preset {
        Preset::Fast => BvhSettings::fast(),
        Preset::High => BvhSettings::high(),
        Preset::Medium => BvhSettings::medium(),
    };
    if args.test == Test::Mt {
        settings = settings.with_triangle_test(TriangleTest::MollerTrumbore);
    }
    if let Some(c) = args.trav_cost {
        settings.traversal_cost = c;
    }
    if let Some(b) = args.bins {
        settings.bins = b;
    }
    settings
}

/// Milliseconds of `n` builds.
fn build_times(tris: &[Triangle], settings: &BvhSettings, n: usize) -> Vec<f64> {
    (0..n)
        .map(|_| {
            let start = Instant::now();
            std::hint::black_box(Bvh::build(tris, settings));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect()
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("measure: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let settings = settings_from(args);
    let (scene, tris) =
        kinetrace_gltf::load_soup(&args.scene, args.frame).map_err(|e| e.to_string())?;
    if let Some(n) = args.build_only {
        let ms = build_times(&tris, &settings, n as usize);
        let min = ms.iter().copied().fold(f64::MAX, f64::min);
        println!("build median {:.3} ms, min {min:.3}", median(ms));
        return Ok(());
    }
    let view = scene.view().map_err(|e| e.to_string())?;
    let (cam, yfov, light) = (Mat4::from(view.camera), view.yfov, view.light);
    let diag = Aabb::from_points(tris.iter().flatten().copied()).diagonal();
    let build_ms = median(build_times(&tris, &settings, 7));
    let bvh = Bvh::build(&tris, &settings);
    bvh.validate_against(&tris).expect("valid BVH");
    let tlas = kinetrace_bvh::Tlas::build(
        &[kinetrace_bvh::Instance::new(
            glam::Affine3A::IDENTITY,
            &bvh.bounds(),
            0,
            bevy_ecs::entity::Entity::PLACEHOLDER,
        )],
        vec![std::sync::Arc::new(bvh.clone())],
    );
    let accel: &dyn Intersector = if args.tlas { &tlas } else { &bvh };
    let _ = trace(accel, &cam, yfov, light, diag); // warm-up
    let reps = args.reps;
    let frames: Vec<Frame> = (0..reps)
        .map(|_| trace(accel, &cam, yfov, light, diag))
        .collect();
    let best = args.best;
    let pick = |v: Vec<f64>| {
        if best {
            v.iter().copied().fold(f64::MAX, f64::min)
        } else {
            median(v)
        }
    };
    let primary_ms = pick(frames.iter().map(|f| f.primary_ms).collect());
    let shadow_ms = pick(frames.iter().map(|f| f.shadow_ms).collect());
    let (f, s) = (&frames[0], &frames[0].stats);
    let per_ray = |a: u64, s: &TraversalStats| a as f64 / s.rays as f64;
    println!(
        "{{\"triangles\":{},\"build_ms\":{build_ms:.3},\"nodes\":{},\"depth\":{},\"sah\":{:.2},\"hits\":{},\"sum_t\":{:.4},\"occluded\":{},\"primary_ms\":{primary_ms:.3},\"shadow_ms\":{shadow_ms:.3},\"mrays_primary\":{:.3},\"mrays_shadow\":{:.3},\"nodes_per_ray\":{:.2},\"tris_per_ray\":{:.2},\"shadow_nodes_per_ray\":{:.2},\"shadow_tris_per_ray\":{:.2},\"diag\":{diag}}}",
        tris.len(),
        bvh.nodes().len(),
        bvh.depth(),
        bvh.sah_cost(),
        f.hits,
        f.sum_t,
        f.occluded,
        (SIZE * SIZE) as f64 / primary_ms / 1e3,
        f.hits as f64 / shadow_ms / 1e3,
        per_ray(s.nodes_visited, s),
        per_ray(s.ray_tri_tests, s),
        per_ray(f.shadow_stats.nodes_visited, &f.shadow_stats),
        per_ray(f.shadow_stats.ray_tri_tests, &f.shadow_stats),
    );
    Ok(())
}
