//! Measures the grid on protocol scenes: build time, 1024² primary rays (single-ray 3D-DDA
//! against coherent grid traversal on 16 x 16 tiles), shadow rays the same two ways, and the
//! ray–triangle tests per ray with and without mailboxing and frustum culling.
//!
//! ```text
//! cargo run --release -p kinetrace_grid --example grid_measure -- assets/bunny.glb --runs 5 --density 2
//! cargo run --release -p kinetrace_grid --example grid_measure -- SCENE.glb --frame K --split --runs 5
//! cargo run --release -p kinetrace_grid --example grid_measure -- SCENE.glb --cgt-only --no-macrocells
//! ```
//! The triangles are the scene's at `--frame` (default 0), through kinetrace's loader, in the
//! order `embree-bench --dump-tris` writes them; the camera and the light are the file's at
//! rest. `--split` only builds, over the soup with every triangle cut in two across its
//! longest edge (twice the triangles). Timings are minimums over `--runs` (default 5);
//! `--density` is λ, the references per cell. With `--cgt-only`, only the packets are traced
//! (to profile them); with `--no-macrocells`, single rays walk cell by cell. `--help` lists
//! the flags.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use glam::{Mat4, Vec3};
use kinetrace_engine::{Intersector, Ray, RayPacket, TraversalStats, Triangle};
use kinetrace_grid::{Grid, GridSettings};
use rayon::prelude::*;

/// The grid's build, its single rays against its packets, and its triangle tests per ray,
/// on one frame of a scene.
#[derive(Parser)]
struct Args {
    /// The scene, a glTF 2.0 file (`.glb` or `.gltf`).
    scene: PathBuf,
    /// The frame (at the protocol's 60 fps) whose world-space triangles are measured.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Runs each timing is the minimum of.
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    runs: u32,
    /// λ, the grid's density: references per cell.
    #[arg(long, value_name = "LAMBDA", default_value_t = GridSettings::DEFAULT_DENSITY, value_parser = positive)]
    density: f32,
    /// Only builds, over the soup with every triangle cut in two across its longest edge.
    #[arg(long)]
    split: bool,
    /// Traces only the packets (to profile them).
    #[arg(long)]
    cgt_only: bool,
    /// Builds without macrocells: single rays walk cell by cell.
    #[arg(long)]
    no_macrocells: bool,
}

/// A finite number above zero.
fn positive(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(_) => Err("must be finite and above 0".to_owned()),
        Err(e) => Err(e.to_string()),
    }
}

const SIZE: u32 = 1024;
const TILE: u32 = 16;

/// Every triangle cut in two across its longest edge.
fn split(tris: &[Triangle]) -> Vec<Triangle> {
    tris.iter()
        .flat_map(|&[a, b, c]| {
            let l = [(b - a).length(), (c - b).length(), (a - c).length()];
            let k = if l[0] >= l[1] && l[0] >= l[2] {
                0
            } else if l[1] >= l[2] {
                1
            } else {
                2
            };
            let [p, q, r] = [[a, b, c], [b, c, a], [c, a, b]][k];
            let m = 0.5 * (p + q);
            [[p, m, r], [m, q, r]]
        })
        .collect()
}

/// One pass of primary (and shadow) rays, tiles traced in parallel; `packets` picks CGT.
struct Pass {
    ms: f64,
    shadow_ms: f64,
    hits: u64,
    sum_t: f64,
    occluded: u64,
    stats: TraversalStats,
    shadow_stats: TraversalStats,
}

fn tile_rays(cam: &Mat4, tan: f32, tx: u32, ty: u32) -> Vec<Ray> {
    let eye = cam.w_axis.truncate();
    let mut out = Vec::with_capacity((TILE * TILE) as usize);
    for y in ty * TILE..(ty + 1) * TILE {
        for x in tx * TILE..(tx + 1) * TILE {
            let u = (2.0 * (x as f32 + 0.5) / SIZE as f32 - 1.0) * tan;
            let v = (1.0 - 2.0 * (y as f32 + 0.5) / SIZE as f32) * tan;
            let d = cam.transform_vector3(Vec3::new(u, v, -1.0)).normalize();
            out.push(Ray::infinite(eye, d));
        }
    }
    out
}

fn run(grid: &Grid, cam: &Mat4, yfov: f32, light: Vec3, packets: bool) -> Pass {
    let tan = (yfov * 0.5).tan();
    let diag = grid.bounds().diagonal();
    let tiles: Vec<(RayPacket, Vec<Ray>)> = (0..SIZE / TILE)
        .flat_map(|ty| (0..SIZE / TILE).map(move |tx| (tx, ty)))
        .map(|(tx, ty)| {
            let r = tile_rays(cam, tan, tx, ty);
            (*RayPacket::from_rays(&r), r)
        })
        .collect();
    let trace = |p: &RayPacket, r: &[Ray], s: &mut TraversalStats, out: &mut Vec<_>| {
        out.resize(r.len(), None);
        if packets {
            grid.intersect_packet(p, out, s);
        } else {
            grid.intersect_each(r, out, s);
        }
    };
    let start = Instant::now();
    let prim: Vec<_> = tiles
        .par_iter()
        .map(|(p, r)| {
            let mut s = TraversalStats::default();
            let mut out = Vec::new();
            trace(p, r, &mut s, &mut out);
            (out, s)
        })
        .collect();
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let shadow_tiles: Vec<(RayPacket, Vec<Ray>)> = prim
        .iter()
        .zip(&tiles)
        .map(|((hits, _), (_, rays))| {
            let r: Vec<Ray> = hits
                .iter()
                .zip(rays)
                .filter_map(|(h, r)| h.map(|h| r.at(h.t)))
                .map(|p| {
                    let to = light - p;
                    let d = to.length();
                    Ray::new(p, to / d, 1e-4 * diag, d * (1.0 - 1e-4))
                })
                .collect();
            (*RayPacket::from_rays(&r), r)
        })
        .collect();
    let start = Instant::now();
    let shadow: Vec<_> = shadow_tiles
        .par_iter()
        .map(|(p, r)| {
            let mut s = TraversalStats::default();
            let mut occ = vec![false; r.len()];
            if packets {
                grid.occluded_packet(p, &mut occ, &mut s);
            } else {
                grid.occluded_each(r, &mut occ, &mut s);
            }
            (occ.iter().filter(|&&o| o).count() as u64, s)
        })
        .collect();
    let shadow_ms = start.elapsed().as_secs_f64() * 1e3;
    let (mut stats, mut shadow_stats) = (TraversalStats::default(), TraversalStats::default());
    let (mut hits, mut sum_t) = (0, 0.0);
    for (h, s) in &prim {
        stats.add(s);
        hits += h.iter().flatten().count() as u64;
        sum_t += h.iter().flatten().map(|h| f64::from(h.t)).sum::<f64>();
    }
    let mut occluded = 0;
    for (n, s) in &shadow {
        occluded += n;
        shadow_stats.add(s);
    }
    Pass {
        ms,
        shadow_ms,
        hits,
        sum_t,
        occluded,
        stats,
        shadow_stats,
    }
}

fn per_ray(s: &TraversalStats) -> String {
    let r = s.rays.max(1) as f64;
    format!(
        "cells/ray {:.2}, tests/ray {:.2} ({} tests)",
        s.nodes_visited as f64 / r,
        s.ray_tri_tests as f64 / r,
        s.ray_tri_tests
    )
}

/// The minimum over `runs` of [`Grid::rebuild_from_vec`] (the soup handed over, not copied)
/// and of [`Grid::rebuild`] (copied).
fn build_ms(tris: &[Triangle], settings: &GridSettings, runs: usize) -> (Grid, f64, f64) {
    let mut grid = Grid::build(tris, settings);
    let (mut best, mut best_copy) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..runs {
        let soup = grid.take_triangles();
        let t = Instant::now();
        grid.rebuild_from_vec(soup, settings);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        let t = Instant::now();
        grid.rebuild(tris, settings);
        best_copy = best_copy.min(t.elapsed().as_secs_f64() * 1e3);
    }
    (grid, best, best_copy)
}

fn main() -> ExitCode {
    match run_args(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("grid_measure: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_args(args: &Args) -> Result<(), String> {
    let (scene, tris) =
        kinetrace_gltf::load_soup(&args.scene, args.frame).map_err(|e| e.to_string())?;
    let runs = args.runs as usize;
    let density = args.density;
    if args.split {
        let tris = split(&tris);
        let (grid, ms, copy_ms) =
            build_ms(&tris, &GridSettings::default().with_density(density), runs);
        let st = grid.stats();
        println!(
            "split soup: {} triangles, λ {density}, res {}, {} refs, build min {ms:.1} ms (copying the soup {copy_ms:.1} ms) over {runs}",
            tris.len(),
            grid.space().res,
            st.primitives
        );
        return Ok(());
    }
    let view = scene.view().map_err(|e| e.to_string())?;
    let (cam, yfov, light) = (Mat4::from(view.camera), view.yfov, view.light);
    let settings = GridSettings::default()
        .with_density(density)
        .with_macrocells(!args.no_macrocells);
    let (mut grid, ms, copy_ms) = build_ms(&tris, &settings, runs);
    let st = grid.stats();
    println!(
        "{} triangles, λ {density}, res {}, {} refs ({:.2}/tri), {:.1} MB, build min {ms:.2} ms (copying {copy_ms:.2} ms) over {runs}",
        tris.len(),
        grid.space().res,
        st.primitives,
        st.primitives as f64 / tris.len() as f64,
        st.bytes as f64 / 1e6
    );
    let mrays = |n: u64, ms: f64| n as f64 / ms / 1e3;
    let counts: Vec<u32> = grid.cell_start().windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = counts.clone();
    sorted.sort_unstable();
    let pct = |q: f64| sorted[((sorted.len() - 1) as f64 * q) as usize];
    println!(
        "cells: {:.1} % empty, refs per cell p50 {} p90 {} p99 {} max {}; per non-empty cell {:.2}",
        100.0 * counts.iter().filter(|&&c| c == 0).count() as f64 / counts.len() as f64,
        pct(0.5),
        pct(0.9),
        pct(0.99),
        sorted.last().unwrap(),
        st.primitives as f64 / counts.iter().filter(|&&c| c > 0).count() as f64
    );
    let mut best = [(f64::INFINITY, f64::INFINITY); 2];
    if args.cgt_only {
        // For profiling the packets alone.
        let mut best = (f64::INFINITY, f64::INFINITY);
        for _ in 0..runs {
            let p = run(&grid, &cam, yfov, light, true);
            best = (best.0.min(p.ms), best.1.min(p.shadow_ms));
        }
        println!(
            "CGT only: primary {:.1} ms, shadow {:.1} ms",
            best.0, best.1
        );
        return Ok(());
    }
    let mut last = Vec::new();
    for _ in 0..runs {
        last.clear();
        for (k, packets) in [false, true].into_iter().enumerate() {
            let p = run(&grid, &cam, yfov, light, packets);
            best[k].0 = best[k].0.min(p.ms);
            best[k].1 = best[k].1.min(p.shadow_ms);
            last.push(p);
        }
    }
    for (k, name) in ["single DDA", "CGT 16x16"].iter().enumerate() {
        let p = &last[k];
        println!(
            "{name}: primary {:.2} Mrays/s ({:.1} ms), shadow {:.2} Mrays/s ({:.1} ms); hits {} sum_t {:.6e} occluded {}",
            mrays(p.stats.rays, best[k].0),
            best[k].0,
            mrays(p.shadow_stats.rays, best[k].1),
            best[k].1,
            p.hits,
            p.sum_t,
            p.occluded
        );
        println!(
            "  primary {}\n  shadow  {}",
            per_ray(&p.stats),
            per_ray(&p.shadow_stats)
        );
    }
    println!(
        "CGT / single: primary {:.2}x, shadow {:.2}x",
        best[0].0 / best[1].0,
        best[0].1 / best[1].1
    );
    for (mb, cull) in [(false, false), (true, false), (false, true), (true, true)] {
        grid.set_traversal(mb, cull);
        let p = run(&grid, &cam, yfov, light, true);
        let s = run(&grid, &cam, yfov, light, false);
        println!(
            "mailbox {mb:5} cull {cull:5}: CGT primary {} | shadow {} | single primary {}",
            per_ray(&p.stats),
            per_ray(&p.shadow_stats),
            per_ray(&s.stats)
        );
    }
    Ok(())
}
