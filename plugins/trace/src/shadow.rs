//! Shadow rays: for each pixel whose primary ray hit, one occlusion ray from the hit point
//! toward the point light (`bench/PROTOCOL.md` step 3).

use glam::Vec3;
use kinetrace_engine::{Hit, Intersector, Ray, RenderSettings, TraceMode, TraversalStats};
use rayon::prelude::*;

use crate::View;
use crate::view::ROW_LANES;

/// The shadow ray of a pixel whose primary ray hit at `t`: from the hit point toward `light`
/// with a unit direction, `tnear` as given, `tfar = distance * (1 - 1e-4)`.
#[inline]
pub fn shadow_ray(view: &View, x: u32, y: u32, t: f32, light: Vec3, tnear: f32) -> Ray {
    shadow_ray_from(view.origin, view.dir(x, y), t, light, tnear)
}

/// [`shadow_ray`] of a primary ray from `eye` along `dir` that hit at `t`.
#[inline]
pub fn shadow_ray_from(eye: Vec3, dir: Vec3, t: f32, light: Vec3, tnear: f32) -> Ray {
    let p = eye + t * dir;
    let l = light - p;
    let dist = l.length();
    Ray::new(p, l / dist, tnear, dist * (1.0 - 1e-4))
}

/// Traces the shadow rays of all hit pixels into `out` (false where the primary ray missed)
/// and returns the summed counters: one band of `settings.tile` rows per rayon task, the
/// hit pixels of each `settings.packet` x `settings.packet` block as one packet
/// ([`TraceMode::Auto`] traces a block one ray at a time when fewer than a quarter of its
/// pixels hit; [`TraceMode::Single`] always does).
pub fn trace_shadow(
    accel: &dyn Intersector,
    view: &View,
    primary: &[Option<Hit>],
    light: Vec3,
    tnear: f32,
    settings: &RenderSettings,
    out: &mut [bool],
) -> TraversalStats {
    let width = view.width as usize;
    let tile = settings.tile.max(1);
    let edge = settings.packet.clamp(1, 16);
    let band = width * tile as usize;
    let (us, vs) = view.tables();
    out.par_chunks_mut(band)
        .zip(primary.par_chunks(band))
        .enumerate()
        .map(|(b, (occ, hits))| {
            let mut stats = TraversalStats::default();
            let y0 = b as u32 * tile;
            let y1 = y0 + (occ.len() / width) as u32;
            let mut rays = Vec::with_capacity((edge * edge) as usize);
            let mut pix = Vec::with_capacity((edge * edge) as usize);
            let mut answers = vec![false; (edge * edge) as usize];
            for py in (y0..y1).step_by(edge as usize) {
                let py1 = (py + edge).min(y1);
                for px in (0..view.width).step_by(edge as usize) {
                    let px1 = (px + edge).min(view.width);
                    rays.clear();
                    pix.clear();
                    for (y, c0) in
                        (py..py1).flat_map(|y| (px..px1).step_by(ROW_LANES).map(move |c0| (y, c0)))
                    {
                        let row = (y - y0) as usize * width;
                        let cols = c0 as usize..(c0 as usize + ROW_LANES).min(px1 as usize);
                        let d = view.row_dirs(&us[cols.clone()], vs[y as usize]);
                        // `shadow_ray_from` lane by lane (misses get t = 0 and are dropped).
                        let mut t = [0.0f32; ROW_LANES];
                        for (l, x) in cols.clone().enumerate() {
                            occ[row + x] = false;
                            t[l] = hits[row + x].map_or(0.0, |h| h.t);
                        }
                        let mut r = [[0.0f32; ROW_LANES]; 7];
                        let e = view.origin;
                        for l in 0..ROW_LANES {
                            let p = [
                                e.x + t[l] * d[0][l],
                                e.y + t[l] * d[1][l],
                                e.z + t[l] * d[2][l],
                            ];
                            let v = [light.x - p[0], light.y - p[1], light.z - p[2]];
                            let dist = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                            r[0][l] = p[0];
                            r[1][l] = p[1];
                            r[2][l] = p[2];
                            r[3][l] = v[0] / dist;
                            r[4][l] = v[1] / dist;
                            r[5][l] = v[2] / dist;
                            r[6][l] = dist * (1.0 - 1e-4);
                        }
                        for (l, x) in cols.enumerate() {
                            if hits[row + x].is_some() {
                                rays.push(Ray::new(
                                    Vec3::new(r[0][l], r[1][l], r[2][l]),
                                    Vec3::new(r[3][l], r[4][l], r[5][l]),
                                    tnear,
                                    r[6][l],
                                ));
                                pix.push(row + x);
                            }
                        }
                    }
                    let block = ((px1 - px) * (py1 - py)) as usize;
                    let single = match settings.trace {
                        TraceMode::Single => true,
                        TraceMode::Auto => 4 * rays.len() < block,
                        TraceMode::Packet => false,
                    };
                    let a = &mut answers[..rays.len()];
                    if single {
                        accel.occluded_each(&rays, a, &mut stats);
                    } else {
                        accel.occluded_many(&rays, a, &mut stats);
                    }
                    for (&o, &i) in a.iter().zip(&pix) {
                        occ[i] = o;
                    }
                }
            }
            stats
        })
        .reduce(TraversalStats::default, |mut a, b| {
            a.add(&b);
            a
        })
}
