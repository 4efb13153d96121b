//! The refit's quality curve over an animated protocol scene (Lauterbach et al. 2006,
//! "RT-DEFORM"): build at frame 0, then refit to every later frame's world-space triangles
//! and print per frame the refit time against a fresh build's, the degradation the monitor
//! measures, and two cost proxies of the refitted tree against a fresh build of the same
//! frame: the SAH cost, and the nodes and triangles per primary ray of a 256² image from
//! the scene's camera.
//!
//! ```text
//! for k in $(seq 0 59); do embree-bench SCENE.glb --frame $k --no-warmup --dump-tris /tmp/d/s_$k.tris; done
//! cargo run -p kinetrace_bvh --release --example refit_curve -- SCENE.glb /tmp/d/s [FRAMES]
//! ```
//! `MODE=auto` refits and rebuilds past the threshold (`THRESHOLD`, default [`UpdateSettings::auto`]'s) as the
//! plugin does; the default `MODE=refit` never rebuilds, to show the whole curve.
//! `RAYON_NUM_THREADS=1` gives single-core times. Prints one JSON line per frame, then a
//! summary line.

mod common;

use std::time::Instant;

use common::{camera_and_light, read_tris};
use glam::{Mat4, Vec3};
use kinetrace_bvh::{Bvh, BvhSettings, UpdateMode, UpdateSettings};
use kinetrace_engine::{Intersector, Ray, TraversalStats, Triangle, UpdateAction};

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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (glb, prefix) = (&args[1], &args[2]);
    let frames: usize = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(60);
    let mode = match std::env::var("MODE").as_deref() {
        Ok("auto") => UpdateMode::Auto,
        _ => UpdateMode::Refit,
    };
    let threshold = std::env::var("THRESHOLD")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(UpdateSettings::auto().rebuild_threshold);
    let update = UpdateSettings {
        mode,
        rebuild_threshold: threshold,
        ..UpdateSettings::auto()
    };
    let settings = BvhSettings::default();
    let (cam, yfov, _) = camera_and_light(glb);
    let load = |k: usize| read_tris(&format!("{prefix}_{k}.tris"));
    let first = load(0);
    let (v, f) = indexed(&first);
    let mut bvh = Bvh::build_indexed(&v, &f, &settings);
    let (mut refit_ms, mut build_ms, mut rebuilds) = (Vec::new(), Vec::new(), 0);
    for k in 1..frames {
        let tris = load(k);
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
}
