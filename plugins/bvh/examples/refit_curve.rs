//! The refit's quality curve over an animated protocol scene (Lauterbach et al. 2006,
//! "RT-DEFORM"): build at the first frame, then refit to every later frame's world-space
//! triangles and print per frame the refit time against a fresh build's, the degradation the
//! monitor measures, and two cost proxies of the refitted tree against a fresh build of the
//! same frame: the SAH cost, and the nodes and triangles per primary ray of a 256² image from
//! the scene's camera.
//!
//! ```text
//! cargo run -p kinetrace_bvh --release --example refit_curve -- assets/fox.glb --frames 60
//! cargo run -p kinetrace_bvh --release --example refit_curve -- SCENE.glb --mode auto --threshold 0.2
//! ```
//! The triangles of each frame (at 60 fps, `--frame` the first, default 0, then `--frames`
//! frames in all, default 60) come through kinetrace's loader, in the order
//! `embree-bench --dump-tris` writes them; the camera is the file's at rest. `--mode auto`
//! refits and rebuilds past the threshold (`--threshold`, default [`UpdateSettings::auto`]'s)
//! as the plugin does; the default `--mode refit` never rebuilds, to show the whole curve.
//! `RAYON_NUM_THREADS=1` (rayon's own variable) gives single-core times. Prints one JSON line
//! per frame, then a summary line. `--help` lists the flags.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, ValueEnum};
use glam::{Mat4, Vec3};
use kinetrace_bvh::{Bvh, BvhSettings, UpdateMode, UpdateSettings};
use kinetrace_engine::{Intersector, Ray, TraversalStats, Triangle, UpdateAction};
use kinetrace_gltf::GltfScene;

/// The refit's time and quality, frame by frame, against a fresh build's, as JSON lines.
#[derive(Parser)]
struct Args {
    /// The scene, an animated glTF 2.0 file (`.glb` or `.gltf`).
    scene: PathBuf,
    /// The first frame (at the protocol's 60 fps): the one the BVH is built at.
    #[arg(long, default_value_t = 0)]
    frame: u64,
    /// Frames in all, the first included: the BVH is refitted to the `FRAMES - 1` after it.
    #[arg(long, value_name = "FRAMES", default_value_t = 60, value_parser = clap::value_parser!(u64).range(2..))]
    frames: u64,
    /// `refit` never rebuilds (the whole curve); `auto` rebuilds past `--threshold`, as the
    /// plugin does.
    #[arg(long, value_enum, default_value_t = Mode::Refit)]
    mode: Mode,
    /// The degradation past which `--mode auto` rebuilds (the default is
    /// `UpdateSettings::auto()`'s).
    #[arg(long, default_value_t = UpdateSettings::auto().rebuild_threshold)]
    threshold: f32,
}

/// The update strategies the curve is drawn with.
#[derive(Clone, Copy, ValueEnum)]
enum Mode {
    /// Refit only (`UpdateMode::Refit`).
    Refit,
    /// Refit, rebuild past the threshold (`UpdateMode::Auto`).
    Auto,
}

/// Edge of the image whose primary rays count the traversal work.
const PROXY_SIZE: u32 = 256;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Nodes visited and triangles tested per primary ray.
fn per_ray(bvh: &Bvh, cam: &Mat4, yfov: f32) -> (f64, f64) {
    let eye = cam.w_axis.truncate();
    let tan = (yfov * 0.5).tan();
    let mut s = TraversalStats::default();
    for y in 0..PROXY_SIZE {
        for x in 0..PROXY_SIZE {
            let u = (2.0 * (x as f32 + 0.5) / PROXY_SIZE as f32 - 1.0) * tan;
            let v = (1.0 - 2.0 * (y as f32 + 0.5) / PROXY_SIZE as f32) * tan;
            let d = cam.transform_vector3(Vec3::new(u, v, -1.0)).normalize();
            bvh.intersect(&Ray::infinite(eye, d), &mut s);
        }
    }
    let rays = s.rays as f64;
    (s.nodes_visited as f64 / rays, s.ray_tri_tests as f64 / rays)
}

/// Median milliseconds of `n` runs of `f`.
fn time_ms(n: usize, mut f: impl FnMut()) -> f64 {
    median(
        (0..n)
            .map(|_| {
                let start = Instant::now();
                f();
                start.elapsed().as_secs_f64() * 1e3
            })
            .collect(),
    )
}

/// The soup as indexed geometry (three vertices per triangle), as the plugin sees a pose.
fn indexed(tris: &[Triangle]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v = tris.iter().flatten().copied().collect();
    let f = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    (v, f)
}

/// The scene's camera at rest: world matrix and vertical field of view.
fn camera(scene: &GltfScene) -> Result<(Mat4, f32), String> {
    let node = scene.camera_node().ok_or_else(|| {
        format!(
            "{}: has no camera; the proxy's rays start from the file's camera",
            scene.path.display()
        )
    })?;
    match (scene.rest_world()[node], scene.nodes[node].camera) {
        (Some(world), Some(yfov)) => Ok((Mat4::from(world), yfov)),
        _ => Err(format!(
            "{}: has its camera outside the scene",
            scene.path.display()
        )),
    }
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("refit_curve: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let mode = match args.mode {
        Mode::Auto => UpdateMode::Auto,
        Mode::Refit => UpdateMode::Refit,
    };
    let threshold = args.threshold;
    let update = UpdateSettings {
        mode,
        rebuild_threshold: threshold,
        ..UpdateSettings::auto()
    };
    let settings = BvhSettings::default();
    let scene = kinetrace_gltf::load(&args.scene).map_err(|e| e.to_string())?;
    let (cam, yfov) = camera(&scene)?;
    let path = args.scene.display();
    let first = scene.world_triangles(args.frame);
    if first.is_empty() {
        return Err(format!("{path}: no triangles at frame {}", args.frame));
    }
    // Every frame's soup is a pose of the first: same triangles, same order.
    let load = |k: u64| {
        let tris = scene.world_triangles(k);
        if tris.len() == first.len() {
            Ok(tris)
        } else {
            Err(format!(
                "{path}: {} triangles at frame {k}, {} at frame {}; the refit needs the same triangles",
                tris.len(),
                first.len(),
                args.frame
            ))
        }
    };
    let (v, f) = indexed(&first);
    let mut bvh = Bvh::build_indexed(&v, &f, &settings);
    let (mut refit_ms, mut build_ms, mut rebuilds) = (Vec::new(), Vec::new(), 0);
    for k in args.frame + 1..args.frame + args.frames {
        let tris = load(k)?;
        let (v, f) = indexed(&tris);
        // Refits to the same positions give the same tree, so repeats time one refit.
        let mut probe = bvh.clone();
        probe.refit_indexed(&v, &f);
        let refit = time_ms(5, || {
            probe.refit_indexed(&v, &f);
        });
        let build = time_ms(5, || {
            std::hint::black_box(Bvh::build_indexed(&v, &f, &settings));
        });
        let done = bvh.update_indexed(&v, &f, &update, &settings);
        rebuilds += usize::from(done.action == UpdateAction::Rebuild);
        let fresh = Bvh::build_indexed(&v, &f, &settings);
        let (nodes, tris_per_ray) = per_ray(&bvh, &cam, yfov);
        let (fresh_nodes, fresh_tris) = per_ray(&fresh, &cam, yfov);
        println!(
            "{{\"frame\":{k},\"action\":\"{:?}\",\"refit_ms\":{refit:.3},\"build_ms\":{build:.3},\"degradation\":{:.4},\"sah\":{:.2},\"sah_fresh\":{:.2},\"sah_ratio\":{:.3},\"nodes_per_ray\":{nodes:.2},\"fresh_nodes_per_ray\":{fresh_nodes:.2},\"tris_per_ray\":{tris_per_ray:.2},\"fresh_tris_per_ray\":{fresh_tris:.2}}}",
            done.action,
            done.degradation,
            bvh.sah_cost(),
            fresh.sah_cost(),
            bvh.sah_cost() / fresh.sah_cost(),
        );
        refit_ms.push(refit);
        build_ms.push(build);
    }
    println!(
        "{{\"summary\":true,\"triangles\":{},\"mode\":\"{mode:?}\",\"threshold\":{threshold},\"rebuilds\":{rebuilds},\"refit_ms_median\":{:.3},\"build_ms_median\":{:.3}}}",
        first.len(),
        median(refit_ms),
        median(build_ms),
    );
    Ok(())
}
