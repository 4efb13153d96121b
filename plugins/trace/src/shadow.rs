//! Shadow rays: for each pixel whose primary ray hit, one occlusion ray from the hit point
//! toward the point light (`bench/PROTOCOL.md` step 3).

use glam::Vec3;
use kinetrace_engine::{Hit, Intersector, Ray, TraversalStats};
use rayon::prelude::*;

use crate::View;

/// The shadow ray of a pixel whose primary ray hit at `t`: from the hit point toward `light`
/// with a unit direction, `tnear` as given, `tfar = distance * (1 - 1e-4)`.
#[inline]
pub fn shadow_ray(view: &View, x: u32, y: u32, t: f32, light: Vec3, tnear: f32) -> Ray {
    let p = view.origin + t * view.dir(x, y);
    let l = light - p;
    let dist = l.length();
    Ray::new(p, l / dist, tnear, dist * (1.0 - 1e-4))
}

/// Traces the shadow rays of all hit pixels into `out` (false where the primary ray missed)
/// and returns the summed counters.
pub fn trace_shadow(
    accel: &dyn Intersector,
    view: &View,
    primary: &[Option<Hit>],
    light: Vec3,
    tnear: f32,
    tile: u32,
    out: &mut [bool],
) -> TraversalStats {
    let width = view.width as usize;
    let band = width * tile.max(1) as usize;
    out.par_chunks_mut(band)
        .zip(primary.par_chunks(band))
        .enumerate()
        .map(|(b, (occ, hits))| {
            let mut stats = TraversalStats::default();
            for (i, (o, h)) in occ.iter_mut().zip(hits).enumerate() {
                *o = match h {
                    Some(h) => {
                        let p = b * band + i;
                        let (x, y) = ((p % width) as u32, (p / width) as u32);
                        accel.occluded(&shadow_ray(view, x, y, h.t, light, tnear), &mut stats)
                    }
                    None => false,
                };
            }
            stats
        })
        .reduce(TraversalStats::default, |mut a, b| {
            a.add(&b);
            a
        })
}
