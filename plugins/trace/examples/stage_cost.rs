//! The trace stage's own cost: ray making, packing and hit copying, with a structure that
//! answers without tracing (a third of the pixels "hit"), at `--edge` x `--edge` pixels
//! (default 1024), minimum of 30 passes.
//!
//! ```text
//! cargo run --release -p kinetrace_trace --example stage_cost -- --edge 1024
//! ```
//! `RAYON_NUM_THREADS` (rayon's own variable) sets the threads. `--help` lists the flags.
use clap::Parser;
use glam::{Affine3A, Vec3};
use kinetrace_engine::*;
use kinetrace_trace::*;

/// The trace stage's cost without any tracing: primary and shadow passes over a structure
/// that answers at once.
#[derive(Parser)]
struct Args {
    /// The image's width and height, pixels.
    #[arg(long, value_name = "PIXELS", default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
    edge: u32,
}

struct Nothing;
impl Intersector for Nothing {
    fn intersect(&self, _: &Ray, _: &mut TraversalStats) -> Option<Hit> {
        None
    }
    fn occluded(&self, _: &Ray, _: &mut TraversalStats) -> bool {
        false
    }
    fn intersect_packet(&self, r: &RayPacket, h: &mut [Option<Hit>], _: &mut TraversalStats) {
        for (i, h) in h[..r.len()].iter_mut().enumerate() {
            *h = (r.dir[0][i] > 2.0).then(|| Hit::soup(1.0, 0.0, 0.0, 0));
        }
    }
    fn occluded_packet(&self, r: &RayPacket, o: &mut [bool], _: &mut TraversalStats) {
        for (i, o) in o[..r.len()].iter_mut().enumerate() {
            *o = r.dir[0][i] > 2.0;
        }
    }
    fn bounds(&self) -> Aabb {
        Aabb::EMPTY
    }
    fn stats(&self) -> AccelStats {
        AccelStats::default()
    }
}
fn main() {
    let e = Args::parse().edge;
    let view = View::new(
        &Affine3A::from_translation(Vec3::new(0.0, 0.0, 5.0)),
        0.8,
        e,
        e,
    );
    let settings = RenderSettings::default();
    let mut out = vec![None; view.pixels()];
    let mut occ = vec![false; view.pixels()];
    let prim: Vec<Option<Hit>> = (0..view.pixels())
        .map(|i| (i % 3 != 0).then(|| Hit::soup(3.0, 0.0, 0.0, 0)))
        .collect();
    let (mut a, mut b) = (f64::MAX, f64::MAX);
    for _ in 0..30 {
        let t = std::time::Instant::now();
        trace_primary(&Nothing, &view, &settings, &mut out);
        a = a.min(t.elapsed().as_secs_f64() * 1e3);
        let t = std::time::Instant::now();
        trace_shadow(
            &Nothing,
            &view,
            &prim,
            kinetrace_trace::ShadowSource::Point(Vec3::new(1.0, 5.0, 1.0)),
            1e-4,
            &settings,
            &mut occ,
        );
        b = b.min(t.elapsed().as_secs_f64() * 1e3);
    }
    println!(
        "min primary {a:.3} ms  shadow {b:.3} ms ({} threads)",
        rayon::current_num_threads()
    );
}
