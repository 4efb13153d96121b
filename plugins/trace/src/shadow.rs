//! Shadow rays: for each pixel whose primary ray hit, one occlusion test of the segment
//! between the hit point and the point light (`bench/PROTOCOL.md` step 3: from `tnear` off
//! the surface to `1e-4` of the distance short of the light). Spot lights are points too; a
//! directional light's segment runs against its light from beyond the scene (a scene
//! diagonal away) to `tnear` off the surface.
//!
//! The segment is traced **from the light end**: the ray starts at the light and runs
//! toward the hit point over the same stretch (`tnear = 1e-4 * distance`, `tfar = distance -
//! tnear`), so the answer is the same, while a block's rays now share one origin and their
//! packet's frustum is as tight as a primary packet's (from the surfaces, its origins spread
//! over every hit point of the block): a point light's shadow packet then has one origin,
//! as a primary packet has the eye.
//!
//! PERF: from the light end for the tighter frustum, which shortened the shadow pass; the
//! answers differ only by rounding at the segment's ends (measured in c2639f5).

use glam::{Vec3, Vec4};
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{
    Aabb, Hit, Intersector, LightKind, PlacedLight, Ray, RayPacket, RenderSettings, TraceMode,
    TraversalStats,
};
use rayon::prelude::*;

use crate::View;
use crate::view::ROW_LANES;

/// The shadow ray of a pixel whose primary ray hit at `t` at distance `d` from `light`: from
/// `light` toward the hit point with a unit direction, over `1e-4 * d ..= d - tnear`, the
/// protocol's segment from `tnear` off the surface to `1e-4 * d` short of the light, traced
/// from its other end (see the module).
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
    Ray::new(light, -(l / dist), dist * 1e-4, dist - tnear)
}

/// Where a light's shadow rays go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ShadowSource {
    /// To a point (point and spot lights): traced from the light (see the module).
    Point(Vec3),
    /// Against parallel light travelling along the unit `dir`, from `reach` away from the
    /// surface (beyond the scene), so that the rays share a direction as a point light's
    /// share an origin.
    Parallel {
        /// Unit direction the light travels.
        dir: Vec3,
        /// Length of the segment, at least the scene's diagonal.
        reach: f32,
    },
}

impl ShadowSource {
    /// The shadow source of `light` in a scene of bounds `scene`.
    pub fn of(light: &PlacedLight, scene: &Aabb) -> Self {
        match light.light.kind {
            LightKind::Directional => {
                let reach = if scene.is_empty() {
                    1.0
                } else {
                    scene.diagonal().max(1e-3)
                };
                Self::Parallel {
                    dir: light.direction,
                    reach,
                }
            }
            LightKind::Point | LightKind::Spot { .. } => Self::Point(light.position),
        }
    }

    /// The shadow ray of a primary ray from `eye` along `dir` that hit at `t`.
    #[inline]
    pub fn ray(&self, eye: Vec3, dir: Vec3, t: f32, tnear: f32) -> Ray {
        match *self {
            Self::Point(light) => shadow_ray_from(eye, dir, t, light, tnear),
            Self::Parallel { dir: l, reach } => {
                Ray::new(eye + t * dir - l * reach, l, 0.0, reach - tnear)
            }
        }
    }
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
    source: ShadowSource,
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
                source,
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
/// unit directions (by axis), `tnear` and `tfar` (every origin is `light`).
///
/// PERF: four lanes at a time in explicit SSE / NEON vectors (glam's `Vec4`): the loop over
/// the lanes stayed scalar in the AVX copies (a division and a square root per lane;
/// measured in c6fa4bc).
#[inline(always)]
fn shadow_lanes(
    eye: Vec3,
    light: Vec3,
    t: &[f32; ROW_LANES],
    d: &[[f32; ROW_LANES]; 3],
    tnear: f32,
) -> [[f32; ROW_LANES]; 5] {
    let mut r = [[0.0f32; ROW_LANES]; 5];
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
            (-(v[a] / dist)).write_to_slice(&mut r[a][h..]);
        }
        (dist * Vec4::splat(1e-4)).write_to_slice(&mut r[3][h..]);
        (dist - Vec4::splat(tnear)).write_to_slice(&mut r[4][h..]);
    }
    r
}

/// [`ShadowSource::ray`]'s origins of parallel light along `l` for `ROW_LANES` primary rays
/// from `eye` along `d` that hit at `t` (the directions, `tnear` and `tfar` are the same for
/// every lane).
#[inline(always)]
fn parallel_lanes(
    eye: Vec3,
    l: Vec3,
    reach: f32,
    t: &[f32; ROW_LANES],
    d: &[[f32; ROW_LANES]; 3],
) -> [[f32; ROW_LANES]; 3] {
    let (e, back) = (eye.to_array(), (-l * reach).to_array());
    core::array::from_fn(|a| core::array::from_fn(|k| e[a] + t[k] * d[a][k] + back[a]))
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
    source: ShadowSource,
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
            source,
            tnear,
            edge,
            trace,
        } = self;
        let width = view.width as usize;
        let mut stats = TraversalStats::default();
        let y1 = y0 + (occ.len() / width) as u32;
        let mut packet = RayPacket::boxed();
        fill_shared_rows(&mut packet, source, tnear);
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
                    let lit = hit_distances(hits, occ, row, cols.clone(), &mut t);
                    if lit == 0 {
                        continue;
                    }
                    let d = view.row_dirs(&us[cols.clone()], vs[y as usize]);
                    let mut r = [[0.0f32; ROW_LANES]; 5];
                    let rows = varying_lanes(source, view.origin, &t, &d, tnear, &mut r);
                    // PERF: the packet is filled and traced here, not in named steps: each step
                    // that took it cost the baseline copy's hot loops reloads (measured in
                    // a26d8bf).
                    let vary = match source {
                        ShadowSource::Point(_) => &mut packet.dir,
                        ShadowSource::Parallel { .. } => &mut packet.origin,
                    };
                    if lit == ROW_LANES {
                        // Every lane hit: whole-row copies (most rows of a lit surface).
                        let at = n..n + ROW_LANES;
                        for (v, r) in vary.iter_mut().zip(&r[..3]) {
                            v[at.clone()].copy_from_slice(r);
                        }
                        if rows == 5 {
                            packet.tnear[at.clone()].copy_from_slice(&r[3]);
                            packet.tfar[at.clone()].copy_from_slice(&r[4]);
                        }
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
                        for (v, r) in vary.iter_mut().zip(&r[..3]) {
                            v[n] = r[l];
                        }
                        if rows == 5 {
                            packet.tnear[n] = r[3][l];
                            packet.tfar[n] = r[4][l];
                        }
                        pix[n] = row + x;
                        n += usize::from(hits[row + x].is_some());
                    }
                }
                packet.set_len(n);
                let block = ((px1 - px) * (py1 - py)) as usize;
                let single = one_at_a_time(trace, n, block);
                let a = &mut answers[..n];
                if single {
                    packet.rays_into(&mut rays);
                    accel.occluded_each(&rays, a, &mut stats);
                } else {
                    accel.occluded_packet(&packet, a, &mut stats);
                }
                write_answers(occ, a, &pix[..n]);
            }
        }
        stats
    }
}

/// Writes the rows of `packet` that are the same for every shadow ray toward `source`.
#[inline(always)]
fn fill_shared_rows(packet: &mut RayPacket, source: ShadowSource, tnear: f32) {
    // Toward a point every shadow ray starts at the light: the origins are written once;
    // against parallel light the directions and the span are.
    match source {
        ShadowSource::Point(light) => {
            for (origin, l) in packet.origin.iter_mut().zip(light.to_array()) {
                origin.fill(l);
            }
        }
        ShadowSource::Parallel { dir, reach } => {
            for (d, l) in packet.dir.iter_mut().zip(dir.to_array()) {
                d.fill(l);
            }
            packet.tnear.fill(0.0);
            packet.tfar.fill(reach - tnear);
        }
    }
}

/// Clears the answers of the columns `cols` of the row starting at pixel `row`, writes their
/// primary hits' `t` to `t` by lane (0 for a miss) and returns how many hit.
#[inline(always)]
fn hit_distances(
    hits: &[Option<Hit>],
    occ: &mut [bool],
    row: usize,
    cols: core::ops::Range<usize>,
    t: &mut [f32; ROW_LANES],
) -> usize {
    let mut lit = 0usize;
    for (l, x) in cols.enumerate() {
        occ[row + x] = false;
        let h = hits[row + x];
        t[l] = h.map_or(0.0, |h| h.t);
        lit += usize::from(h.is_some());
    }
    lit
}

/// Writes to `r` the rows of the shadow rays toward `source` that vary by lane, for primary
/// rays from `eye` along `d` that hit at `t`, and returns how many of its five are in use.
#[inline(always)]
fn varying_lanes(
    source: ShadowSource,
    eye: Vec3,
    t: &[f32; ROW_LANES],
    d: &[[f32; ROW_LANES]; 3],
    tnear: f32,
    r: &mut [[f32; ROW_LANES]; 5],
) -> usize {
    // The rows that vary by lane: directions and span toward a point,
    // origins against parallel light.
    match source {
        ShadowSource::Point(light) => {
            *r = shadow_lanes(eye, light, t, d, tnear);
            5
        }
        ShadowSource::Parallel { dir, reach } => {
            let o = parallel_lanes(eye, dir, reach, t, d);
            *r = [o[0], o[1], o[2], [0.0; ROW_LANES], [0.0; ROW_LANES]];
            3
        }
    }
}

/// Whether a block of `block` pixels, `n` of which hit, is traced one ray at a time.
#[inline(always)]
fn one_at_a_time(trace: TraceMode, n: usize, block: usize) -> bool {
    match trace {
        TraceMode::Single => true,
        TraceMode::Auto => 4 * n < block,
        TraceMode::Packet => false,
    }
}

/// Writes a block's `answers` to their pixels `pix`.
#[inline(always)]
fn write_answers(occ: &mut [bool], answers: &[bool], pix: &[usize]) {
    for (&o, &i) in answers.iter().zip(pix) {
        occ[i] = o;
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
            let r = shadow_lanes(eye, light, &t, &d, 1e-3);
            for l in 0..ROW_LANES {
                let dir = Vec3::new(d[0][l], d[1][l], d[2][l]);
                let want = shadow_ray_from(eye, dir, t[l], light, 1e-3);
                assert_eq!(want.origin, light);
                let got = [r[0][l], r[1][l], r[2][l], r[3][l], r[4][l]];
                let want = [want.dir.x, want.dir.y, want.dir.z, want.tnear, want.tfar];
                assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "lane {l}");
            }
        }
    }

    /// The ray from the light covers the protocol's segment: the points it reaches at its
    /// `tnear` and `tfar` lie within rounding of the segment's ends (`1e-4 * d` short of
    /// the light, `tnear` off the surface), and it runs from the light to the hit point.
    #[test]
    fn the_shadow_ray_from_the_light_spans_the_protocols_segment() {
        let eye = Vec3::new(0.3, -1.7, 12.5);
        let light = Vec3::new(-4.0, 9.0, 2.5);
        for (i, t) in [0.5f32, 3.0, 11.0, 40.0].into_iter().enumerate() {
            let dir = Vec3::new(0.2 * i as f32 - 0.3, -0.4, -1.0).normalize();
            let p = eye + t * dir;
            let tnear = 1e-3;
            let r = shadow_ray_from(eye, dir, t, light, tnear);
            let d = (light - p).length();
            let near_light = light + (p - light) * 1e-4;
            let off_surface = p + (light - p) * (tnear / d);
            let tol = 1e-5 * (d + light.length() + p.length());
            assert!((r.at(r.tnear) - near_light).length() <= tol, "{t}");
            assert!((r.at(r.tfar) - off_surface).length() <= tol, "{t}");
            assert!((r.dir.length() - 1.0).abs() < 1e-6);
            assert!(r.dir.dot(p - light) > 0.0);
        }
    }

    #[test]
    fn parallel_lanes_equal_the_sources_ray_bit_for_bit() {
        let eye = Vec3::new(0.3, -1.7, 12.5);
        let l = Vec3::new(0.3, -0.9, 0.2).normalize();
        let source = ShadowSource::Parallel {
            dir: l,
            reach: 37.5,
        };
        let d: [[f32; ROW_LANES]; 3] =
            core::array::from_fn(|a| core::array::from_fn(|k| (k as f32 * 0.37 + a as f32).sin()));
        let t: [f32; ROW_LANES] = core::array::from_fn(|k| 0.5 + 1.7 * k as f32);
        let o = parallel_lanes(eye, l, 37.5, &t, &d);
        for k in 0..ROW_LANES {
            let dir = Vec3::new(d[0][k], d[1][k], d[2][k]);
            let want = source.ray(eye, dir, t[k], 1e-3);
            let got = Vec3::new(o[0][k], o[1][k], o[2][k]);
            assert_eq!(
                got.to_array().map(f32::to_bits),
                want.origin.to_array().map(f32::to_bits)
            );
            assert_eq!((want.dir, want.tnear, want.tfar), (l, 0.0, 37.5 - 1e-3));
        }
    }

    /// Against parallel light the ray comes from a scene diagonal away, along the light, and
    /// stops `tnear` off the surface; a directional light's source is that, a spot's a point.
    #[test]
    fn a_directional_lights_shadow_ray_comes_from_beyond_the_scene() {
        let scene = Aabb {
            min: Vec3::splat(-2.0),
            max: Vec3::splat(2.0),
        };
        let sun = kinetrace_engine::TraceLight::directional(2.0)
            .placed(&glam::Affine3A::from_rotation_x(-1.0));
        let source = ShadowSource::of(&sun, &scene);
        let reach = scene.diagonal();
        assert_eq!(
            source,
            ShadowSource::Parallel {
                dir: sun.direction,
                reach
            }
        );
        let (eye, dir, t) = (Vec3::new(0.0, 1.0, 9.0), Vec3::NEG_Z, 9.5);
        let p = eye + t * dir;
        let r = source.ray(eye, dir, t, 1e-3);
        assert!(!scene.contains(r.origin), "{:?}", r.origin);
        assert!((r.at(r.tfar) - (p - sun.direction * 1e-3)).length() < 1e-5);
        let spot = kinetrace_engine::TraceLight::spot(1.0, 0.1, 0.2)
            .placed(&glam::Affine3A::from_translation(Vec3::Y));
        assert_eq!(
            ShadowSource::of(&spot, &scene),
            ShadowSource::Point(Vec3::Y)
        );
    }
}
