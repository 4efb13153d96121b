//! The trace stage: primary rays exactly as `bench/PROTOCOL.md` defines them, spread over all
//! cores by screen tiles (rayon), then one occlusion ray per hit toward the point light.
//!
//! The core ([`View`], [`trace_primary`], [`trace_shadow`]) takes an `&dyn Intersector` and
//! plain buffers; [`TracePlugin`] wires it into `Stage::Trace`. This crate knows the accel
//! traits, never a structure's type.

mod bounds;
mod choice;
mod plugin;
mod shadow;
mod tiles;
mod view;

pub use bounds::{VertexBounds, shadow_tnear};
pub use choice::{AutoTrial, Candidate, TrialState, is_candidate};
pub use plugin::TracePlugin;
pub use shadow::{shadow_ray, shadow_ray_from, trace_shadow};
pub use tiles::{Tile, tiles, trace_primary};
pub use view::View;

/// Hits, summed distances and occluded count of a frame, as the protocol reports them.
///
/// `sum_t` is summed in f64 in pixel order, so it does not depend on threading.
pub fn summarize(primary: &[Option<kinetrace_engine::Hit>], occluded: &[bool]) -> (u64, f64, u64) {
    let mut hits = 0;
    let mut sum_t = 0.0;
    for h in primary.iter().flatten() {
        hits += 1;
        sum_t += f64::from(h.t);
    }
    (hits, sum_t, occluded.iter().filter(|&&o| o).count() as u64)
}
