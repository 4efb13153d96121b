//! The trace stage: primary rays exactly as `bench/PROTOCOL.md` defines them, spread over all
//! cores by screen tiles (rayon), then one occlusion ray per hit toward the point light.
//!
//! The core ([`View`], [`trace_primary`], [`trace_shadow`]) takes an `&dyn Intersector` and
//! plain buffers; [`TracePlugin`] wires it into `Stage::Trace`. This crate knows the accel
//! traits, never a structure's type.

mod bounds;
mod choice;
mod plugin;
mod raycast;
mod shadow;
mod tiles;
mod view;

pub use bounds::{VertexBounds, shadow_tnear, shadow_tnear_toward};
pub use choice::{AutoTrial, Candidate, TrialState, decide, is_candidate};
pub use plugin::TracePlugin;
pub use raycast::{RayCast, RayFilter, RayHit};
pub use shadow::{ShadowSource, shadow_ray, shadow_ray_from, trace_shadow};
pub use tiles::{Tile, tiles, trace_primary};
pub use view::View;

/// Pixels a [`summarize`] task sums (a fixed size, so the partial sums, and their order, do
/// not depend on the number of threads).
const SUMMARY_CHUNK: usize = 1 << 16;

/// Hits, summed distances and occluded count of a frame, as the protocol reports them.
///
/// `sum_t` is summed in f64 over fixed chunks of pixels in pixel order, the chunks' sums
/// added in chunk order, so it does not depend on threading. PERF: in parallel (rayon): on
/// one thread after every frame it showed in robot's wall time (24 MB of hits; measured in
/// b91fa72).
pub fn summarize(primary: &[Option<kinetrace_engine::Hit>], occluded: &[bool]) -> (u64, f64, u64) {
    use rayon::prelude::*;
    let parts: Vec<(u64, f64)> = primary
        .par_chunks(SUMMARY_CHUNK)
        .map(|chunk| {
            let mut hits = 0u64;
            let mut sum_t = 0.0f64;
            for h in chunk.iter().flatten() {
                hits += 1;
                sum_t += f64::from(h.t);
            }
            (hits, sum_t)
        })
        .collect();
    let (hits, sum_t) = parts
        .iter()
        .fold((0, 0.0), |(n, s), &(h, t)| (n + h, s + t));
    let occ = occluded
        .par_chunks(SUMMARY_CHUNK)
        .map(|c| c.iter().filter(|&&o| o).count() as u64)
        .sum();
    (hits, sum_t, occ)
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinetrace_engine::Hit;

    #[test]
    fn the_summary_counts_exactly_and_does_not_depend_on_threads() {
        let mut seed = 0x9e37_79b9_u32;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let n = 3 * SUMMARY_CHUNK + 1234;
        let primary: Vec<Option<Hit>> = (0..n)
            .map(|_| {
                let r = next();
                (r % 3 != 0).then(|| Hit::soup((r >> 8) as f32 * 1e-3, 0.0, 0.0, 0))
            })
            .collect();
        let occluded: Vec<bool> = (0..n).map(|_| next() % 5 == 0).collect();
        let (hits, sum_t, occ) = summarize(&primary, &occluded);
        let want_hits = primary.iter().flatten().count() as u64;
        let want_sum: f64 = primary.iter().flatten().map(|h| f64::from(h.t)).sum();
        assert_eq!(hits, want_hits);
        assert_eq!(occ, occluded.iter().filter(|&&o| o).count() as u64);
        assert!(
            (sum_t - want_sum).abs() <= 1e-12 * want_sum,
            "{sum_t} vs {want_sum}"
        );
        // The same bits on one thread and on four.
        for threads in [1, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let again = pool.install(|| summarize(&primary, &occluded));
            assert_eq!(again.0, hits);
            assert_eq!(again.1.to_bits(), sum_t.to_bits(), "{threads} threads");
            assert_eq!(again.2, occ);
        }
    }
}
