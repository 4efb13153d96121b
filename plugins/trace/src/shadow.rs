//! Shadow rays: for each pixel whose primary ray hit, one occlusion ray from the hit point
//! toward the point light (`bench/PROTOCOL.md` step 3).

use glam::{Vec3, Vec4};
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{
    Hit, Intersector, Ray, RayPacket, RenderSettings, TraceMode, TraversalStats,
};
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
            dispatch(ShadowBand {
                accel,
                view,
                us: &us,
                vs: &vs,
                y0: b as u32 * tile,
                hits,
                occ,
                light,
                tnear,
                edge,
                trace: settings.trace,
            })
        })
        .reduce(TraversalStats::default, |mut a, b| {
            a.add(&b);
            a
        })
}

/// [`shadow_ray_from`] for `ROW_LANES` primary rays from `eye` along `d` that hit at `t`:
/// origins, unit directions (by axis) and `tfar`.
///
/// PERF: four lanes at a time in explicit SSE / NEON vectors (glam's `Vec4`): the loop over
/// the lanes stayed scalar in the AVX copies (a division and a square root per lane).
#[inline(always)]
fn shadow_lanes(
    eye: Vec3,
    light: Vec3,
    t: &[f32; ROW_LANES],
    d: &[[f32; ROW_LANES]; 3],
) -> [[f32; ROW_LANES]; 7] {
    let mut r = [[0.0f32; ROW_LANES]; 7];
    for h in (0..ROW_LANES).step_by(4) {
        let t = Vec4::from_slice(&t[h..]);
        let p = [
            Vec4::splat(eye.x) + t * Vec4::from_slice(&d[0][h..]),
            Vec4::splat(eye.y) + t * Vec4::from_slice(&d[1][h..]),
            Vec4::splat(eye.z) + t * Vec4::from_slice(&d[2][h..]),
        ];
        let v = [
            Vec4::splat(light.x) - p[0],
            Vec4::splat(light.y) - p[1],
            Vec4::splat(light.z) - p[2],
        ];
        let dist = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        for a in 0..3 {
            p[a].write_to_slice(&mut r[a][h..]);
            (v[a] / dist).write_to_slice(&mut r[3 + a][h..]);
        }
        (dist * Vec4::splat(1.0 - 1e-4)).write_to_slice(&mut r[6][h..]);
    }
    r
}

/// One band of rows of the shadow pass, compiled for the dispatched SIMD level.
struct ShadowBand<'a> {
    accel: &'a dyn Intersector,
    view: &'a View,
    us: &'a [f32],
    vs: &'a [f32],
    /// First row of the band.
    y0: u32,
    /// The band's primary hits, row-major.
    hits: &'a [Option<Hit>],
    /// The band's answers.
    occ: &'a mut [bool],
    light: Vec3,
    tnear: f32,
    edge: u32,
    trace: TraceMode,
}

impl SimdTask for ShadowBand<'_> {
    type Out = TraversalStats;

    #[inline(always)]
    fn run<S: Isa>(self) -> TraversalStats {
        let Self {
            accel,
            view,
            us,
            vs,
            y0,
            hits,
            occ,
            light,
            tnear,
            edge,
            trace,
        } = self;
        let width = view.width as usize;
        let mut stats = TraversalStats::default();
        let y1 = y0 + (occ.len() / width) as u32;
        let mut packet = RayPacket::boxed();
        let mut rays = Vec::new();
        let mut pix = vec![0usize; (edge * edge) as usize];
        let mut answers = vec![false; (edge * edge) as usize];
        for py in (y0..y1).step_by(edge as usize) {
            let py1 = (py + edge).min(y1);
            for px in (0..view.width).step_by(edge as usize) {
                let px1 = (px + edge).min(view.width);
                let mut n = 0usize;
                for (y, c0) in
                    (py..py1).flat_map(|y| (px..px1).step_by(ROW_LANES).map(move |c0| (y, c0)))
                {
                    let row = (y - y0) as usize * width;
                    let cols = c0 as usize..(c0 as usize + ROW_LANES).min(px1 as usize);
                    // `shadow_ray_from` lane by lane (misses get t = 0 and are dropped).
                    let mut t = [0.0f32; ROW_LANES];
                    let mut lit = 0usize;
                    for (l, x) in cols.clone().enumerate() {
                        occ[row + x] = false;
                        let h = hits[row + x];
                        t[l] = h.map_or(0.0, |h| h.t);
                        lit += usize::from(h.is_some());
                    }
                    if lit == 0 {
                        continue;
                    }
                    let d = view.row_dirs(&us[cols.clone()], vs[y as usize]);
                    let r = shadow_lanes(view.origin, light, &t, &d);
                    if lit == ROW_LANES {
                        // Every lane hit: whole-row copies (most rows of a lit surface).
                        let at = n..n + ROW_LANES;
                        for a in 0..3 {
                            packet.origin[a][at.clone()].copy_from_slice(&r[a]);
                            packet.dir[a][at.clone()].copy_from_slice(&r[3 + a]);
                        }
                        packet.tnear[at.clone()].fill(tnear);
                        packet.tfar[at.clone()].copy_from_slice(&r[6]);
                        for (l, p) in pix[at].iter_mut().enumerate() {
                            *p = row + c0 as usize + l;
                        }
                        n += ROW_LANES;
                        continue;
                    }
                    // Appended without branches: every lane is written at `n`, which
                    // advances past the lanes that hit (`n` stays below the block's
                    // pixel count, at most the packet's capacity).
                    for (l, x) in cols.enumerate() {
                        for a in 0..3 {
                            packet.origin[a][n] = r[a][l];
                            packet.dir[a][n] = r[3 + a][l];
                        }
                        packet.tnear[n] = tnear;
                        packet.tfar[n] = r[6][l];
                        pix[n] = row + x;
                        n += usize::from(hits[row + x].is_some());
                    }
                }
                packet.set_len(n);
                let block = ((px1 - px) * (py1 - py)) as usize;
                let single = match trace {
                    TraceMode::Single => true,
                    TraceMode::Auto => 4 * n < block,
                    TraceMode::Packet => false,
                };
                let a = &mut answers[..n];
                if single {
                    packet.rays_into(&mut rays);
                    accel.occluded_each(&rays, a, &mut stats);
                } else {
                    accel.occluded_packet(&packet, a, &mut stats);
                }
                for (&o, &i) in a.iter().zip(&pix[..n]) {
                    occ[i] = o;
                }
            }
        }
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shadow_lanes_equal_shadow_ray_from_bit_for_bit() {
        let eye = Vec3::new(0.3, -1.7, 12.5);
        let light = Vec3::new(-4.0, 9.0, 2.5);
        let mut seed = 0x2545_f491_u32;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            f32::from_bits(0x3f80_0000 | (seed >> 9)) - 1.5
        };
        for _ in 0..200 {
            let t: [f32; ROW_LANES] = core::array::from_fn(|_| 20.0 * (next() + 0.5));
            let d: [[f32; ROW_LANES]; 3] =
                core::array::from_fn(|_| core::array::from_fn(|_| next()));
            let r = shadow_lanes(eye, light, &t, &d);
            for l in 0..ROW_LANES {
                let dir = Vec3::new(d[0][l], d[1][l], d[2][l]);
                let want = shadow_ray_from(eye, dir, t[l], light, 1e-3);
                let got = [
                    r[0][l], r[1][l], r[2][l], r[3][l], r[4][l], r[5][l], r[6][l],
                ];
                let want = [
                    want.origin.x,
                    want.origin.y,
                    want.origin.z,
                    want.dir.x,
                    want.dir.y,
                    want.dir.z,
                    want.tfar,
                ];
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "lane {l}");
            }
        }
    }
}
