//! Shading: each sample's hit lit by every light whose shadow ray got through
//! (`albedo x (ambient + (1 - ambient) x exposure x sum of irradiance x N·L) + emission`,
//! the albedo the base colour factor times its texture times the vertex colour), misses
//! getting a sky gradient; or, for the raycast column, the hit object's flat colour. With
//! several samples per pixel the samples' linear colours are averaged (a box filter).

mod lanes;
mod object;
mod srgb;

use glam::Vec3;
use kinetrace_engine::simd::{Isa, SimdTask, dispatch, prefetch_read};
use kinetrace_engine::{Framebuffer, Hit, TraceResult};
use rayon::prelude::*;

use lanes::{Chunk, LANES, LitBy, Textures, light_chunk};
use object::Lookup;
pub use object::{ShadeObject, ShadeObjects};
pub use srgb::{Srgb8, linear_to_srgb8};

/// How many chunks ahead of the one being shaded its hits are prefetched.
const PREFETCH_CHUNKS: usize = 4;

/// How much of the shading runs: the seed's two columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ShadeMode {
    /// The first hit's flat colour (the base colour factor), no lights, no textures: what
    /// the literature's "raycast only" figures time.
    Raycast,
    /// Textures, vertex colours, every light with its shadows, emission.
    #[default]
    Full,
}

/// Shading constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingParams {
    /// Fraction of the base colour seen without direct light.
    pub ambient: f32,
    /// Sky colour at the top of the image.
    pub sky_top: Vec3,
    /// Sky colour at the bottom of the image.
    pub sky_bottom: Vec3,
    /// Keep the linear colours in [`kinetrace_engine::Framebuffer::hdr`] too (for HDR and
    /// EXR outputs).
    pub hdr: bool,
    /// Full shading or the raycast column's flat colours.
    pub mode: ShadeMode,
}

impl Default for ShadingParams {
    fn default() -> Self {
        Self {
            ambient: 0.12,
            sky_top: Vec3::new(0.25, 0.45, 0.8),
            sky_bottom: Vec3::new(0.8, 0.85, 0.9),
            hdr: false,
            mode: ShadeMode::Full,
        }
    }
}

/// Shades `result` into `fb`: `result`'s samples are `result.spp_edge` x `result.spp_edge`
/// per pixel, so the image is `result.width / spp_edge` x `result.height / spp_edge` pixels
/// (RGBA8, row-major, row 0 at the top; [`Framebuffer::hdr`] too when `params.hdr`).
pub fn shade_pixels(
    result: &TraceResult,
    objects: &ShadeObjects<'_>,
    params: &ShadingParams,
    fb: &mut Framebuffer,
) {
    let k = result.spp_edge.max(1) as usize;
    let (w, h) = (result.width as usize / k, result.height as usize / k);
    let samples = result.width as usize * result.height as usize;
    // Each light's constants with its shadow answers, worked out once.
    let lights: Vec<(LitBy, &[bool])> = (0..result.lights.len())
        .map(|l| (LitBy::new(&result.lights[l]), result.occluded_by(l)))
        .filter(|(_, occ)| occ.len() == samples)
        .collect();
    let shader = Shader {
        result,
        objects,
        params,
        lights: &lights,
        k,
        encoder: Srgb8::new(),
    };
    fb.width = w as u32;
    fb.height = h as u32;
    if w == 0 || h == 0 || result.primary.len() != samples {
        fb.pixels.clear();
        fb.pixels.resize(w * h, [0, 0, 0, 255]);
        fb.hdr.clear();
        return;
    }
    // PERF: every pixel is written below, so a framebuffer of the right size is not
    // cleared first: clearing it was a single-threaded pass over the whole image before
    // the parallel one (measured in this commit's parent).
    fb.pixels.resize(w * h, [0, 0, 0, 255]);
    fb.pixels.truncate(w * h);
    if params.hdr {
        fb.hdr.resize(w * h, [0.0; 3]);
        fb.hdr.truncate(w * h);
        fb.pixels
            .par_chunks_mut(w)
            .zip(fb.hdr.par_chunks_mut(w))
            .enumerate()
            .for_each_init(Scratch::default, |scratch, (y, (px, hdr))| {
                dispatch(ShadeRow {
                    shader: &shader,
                    y,
                    scratch,
                    px,
                    hdr: Some(hdr),
                });
            });
    } else {
        fb.hdr.clear();
        fb.pixels.par_chunks_mut(w).enumerate().for_each_init(
            Scratch::default,
            |scratch, (y, px)| {
                dispatch(ShadeRow {
                    shader: &shader,
                    y,
                    scratch,
                    px,
                    hdr: None,
                });
            },
        );
    }
}

/// One frame's shading, shared by the rows.
struct Shader<'f, 'a> {
    result: &'f TraceResult,
    objects: &'f ShadeObjects<'a>,
    params: &'f ShadingParams,
    lights: &'f [(LitBy, &'f [bool])],
    /// Samples per pixel along each axis.
    k: usize,
    encoder: Srgb8,
}

/// What each worker reuses from row to row: linear colours by component, a sample row's
/// and an output row's (each padded to whole chunks).
#[derive(Default)]
struct Scratch {
    samples: [Vec<f32>; 3],
    pixels: [Vec<f32>; 3],
    /// Per chunk of the last sample row: every sample missed.
    sky: Vec<bool>,
}

/// Output row `y`, shaded and encoded, compiled for the dispatched instruction set (every
/// chunk's interpolation and lighting, the averaging and the sRGB encoding are inlined
/// into it).
struct ShadeRow<'r, 'f, 'a> {
    shader: &'r Shader<'f, 'a>,
    y: usize,
    scratch: &'r mut Scratch,
    px: &'r mut [[u8; 4]],
    hdr: Option<&'r mut [[f32; 3]]>,
}

impl SimdTask for ShadeRow<'_, '_, '_> {
    type Out = ();

    #[inline(always)]
    fn run<S: Isa>(self) {
        let Self {
            shader,
            y,
            scratch,
            px,
            hdr,
        } = self;
        let k = shader.k;
        let sw = shader.result.width as usize;
        let w = sw / k;
        let Scratch {
            samples,
            pixels,
            sky,
        } = scratch;
        for c in pixels.iter_mut() {
            c.resize(w.next_multiple_of(LANES), 0.0);
        }
        if k == 1 {
            // The sky chunks' colours are needed only for the HDR output.
            shader.sample_row(y, pixels, sky, hdr.is_some());
        } else {
            for c in samples.iter_mut() {
                c.resize(sw.next_multiple_of(LANES), 0.0);
            }
            for c in pixels.iter_mut() {
                c[..w].fill(0.0);
            }
            for sy in y * k..(y + 1) * k {
                shader.sample_row(sy, samples, sky, true);
                for (o, s) in pixels.iter_mut().zip(samples.iter()) {
                    for (x, o) in o[..w].iter_mut().enumerate() {
                        // In the order a `Vec3` sum of the pixel's samples in this row
                        // adds them (the same bits as one pixel at a time).
                        let mut sum = 0.0;
                        for v in &s[x * k..(x + 1) * k] {
                            sum += v;
                        }
                        *o += sum;
                    }
                }
            }
            let inv = 1.0 / (k * k) as f32;
            for o in pixels.iter_mut() {
                o[..w].iter_mut().for_each(|c| *c *= inv);
            }
        }
        let [r, g, b] = pixels;
        if k == 1 {
            // A chunk of sky is one colour: encoded once.
            let c = shader.sky(y);
            let sky_px = shader.encoder.encode_rgb(c.x, c.y, c.z);
            // By runs of sky chunks and of others: the fast encoder gains on long runs.
            let mut c = 0;
            while c < sky.len() {
                let run = sky[c..].iter().take_while(|&&s| s == sky[c]).count();
                let (x0, x1) = (c * LANES, ((c + run) * LANES).min(w));
                if sky[c] {
                    px[x0..x1].fill(sky_px);
                } else {
                    shader
                        .encoder
                        .encode_row_fast([&r[x0..x1], &g[x0..x1], &b[x0..x1]], &mut px[x0..x1]);
                }
                c += run;
            }
        } else {
            shader
                .encoder
                .encode_row_fast([&r[..w], &g[..w], &b[..w]], px);
        }
        if let Some(hdr) = hdr {
            for (x, o) in hdr.iter_mut().enumerate() {
                *o = [r[x], g[x], b[x]];
            }
        }
    }
}

impl Shader<'_, '_> {
    /// The sky's colour on sample row `sy`.
    #[inline(always)]
    fn sky(&self, sy: usize) -> Vec3 {
        let sh = self.result.height as usize;
        let s = if sh > 1 {
            sy as f32 / (sh - 1) as f32
        } else {
            0.0
        };
        self.params.sky_top.lerp(self.params.sky_bottom, s)
    }

    /// The linear colours of sample row `sy` into `out` (one per sample of the row, by
    /// component; `out`'s lengths a whole number of chunks at least the row's), and into
    /// `sky_chunks` whether each chunk is all sky; the sky chunks' colours only when
    /// `fill_sky` (otherwise left as they were).
    #[inline(always)]
    fn sample_row(
        &self,
        sy: usize,
        out: &mut [Vec<f32>; 3],
        sky_chunks: &mut Vec<bool>,
        fill_sky: bool,
    ) {
        let sw = self.result.width as usize;
        let sky = self.sky(sy);
        sky_chunks.clear();
        let hits = &self.result.primary[sy * sw..][..sw];
        let mut lookup = Lookup::new(self.objects);
        let mut chunk = Chunk::default();
        let mut lights: Vec<(LitBy, [bool; LANES])> = self
            .lights
            .iter()
            .map(|&(l, _)| (l, [false; LANES]))
            .collect();
        let all = &self.result.primary[..];
        for x0 in (0..sw).step_by(LANES) {
            // PERF: the hits a few chunks ahead (into the next row at the end of this one)
            // asked for now: their first reads here waited on memory (measured in this
            // commit's parent).
            let ahead = sy * sw + x0 + PREFETCH_CHUNKS * LANES;
            if let Some(Ok(h)) = all
                .get(ahead..ahead + LANES)
                .map(<&[Option<Hit>; LANES]>::try_from)
            {
                prefetch_read(h);
            }
            let n = LANES.min(sw - x0);
            let hits = &hits[x0..x0 + n];
            let all_sky = hits.iter().all(Option::is_none);
            sky_chunks.push(all_sky);
            if all_sky {
                // PERF: written only for the samples' mean and the HDR output; one sample
                // per pixel encodes the chunk from `sky_chunks` (measured in this commit's
                // parent).
                if fill_sky {
                    for (o, c) in out.iter_mut().zip(sky.to_array()) {
                        o[x0..x0 + n].fill(c);
                    }
                }
                continue;
            }
            let colors = if self.params.mode == ShadeMode::Raycast {
                let mut c = [[0.0; LANES]; 3];
                for (l, hit) in hits.iter().enumerate() {
                    let v = match hit.as_ref().and_then(|h| lookup.get(h.entity)) {
                        Some(obj) => obj.base_color.truncate(),
                        None => sky,
                    };
                    (c[0][l], c[1][l], c[2][l]) = (v.x, v.y, v.z);
                }
                c
            } else {
                self.fill_chunk(hits, sky, &mut lookup, &mut chunk);
                for ((_, occ), &(_, all)) in lights.iter_mut().zip(self.lights) {
                    copy_lanes(&mut occ[..], &all[sy * sw + x0..][..n]);
                }
                light_chunk(
                    &mut chunk,
                    &lights,
                    self.result.eye,
                    self.params.ambient,
                    self.result.exposure,
                )
            };
            for (o, c) in out.iter_mut().zip(&colors) {
                copy_lanes(&mut o[x0..x0 + n], &c[..n]);
            }
        }
    }

    /// Writes the chunk's samples for `hits` (at most [`LANES`], at least one a hit): one
    /// triangle's samples interpolated lane-wise, others one by one.
    #[inline(always)]
    fn fill_chunk<'o>(
        &self,
        hits: &[Option<Hit>],
        sky: Vec3,
        lookup: &mut Lookup<'o, '_>,
        chunk: &mut Chunk,
    ) {
        let Some(first) = hits.iter().flatten().next() else {
            return;
        };
        // PERF: plain loops over the slots: `flatten` over the chunk's hits unrolled into
        // a tangle of spilled iterator state (measured in this commit's parent).
        let (mut u, mut v) = ([0.0; LANES], [0.0; LANES]);
        let mut one_triangle = true;
        for (h, (u, v)) in hits.iter().zip(u.iter_mut().zip(v.iter_mut())) {
            // `&`, not `&&`, and both arms values: no branch a lane.
            let (hu, hv, same) = match h {
                Some(h) => (
                    h.u,
                    h.v,
                    (h.entity == first.entity) & (h.prim == first.prim),
                ),
                None => (0.0, 0.0, false),
            };
            (*u, *v) = (hu, hv);
            one_triangle &= same;
        }
        if one_triangle && let Some(obj) = lookup.get(first.entity) {
            let corners = lookup.corners(obj, first.entity, first.prim);
            chunk.surface(&corners, &u, &v);
            // The texture's coordinates are worked out only when the albedo is not flat.
            let textured = || obj.texture_lanes(first.prim, &u, &v);
            match obj.flat_albedo().ok_or_else(textured) {
                Ok(a) => chunk.splat_albedo(a),
                // The texture coordinates interpolated and the albedo written lane-wise, as
                // the positions are, not one lane at a time.
                Err(Some((t, [tu, tv]))) => {
                    let c = lanes::sample_lanes(t, &tu, &tv);
                    chunk.textured_albedo(obj.base_color.truncate(), &c);
                }
                Err(None) => {
                    // Every lane is a hit here; `match`, not `map_or`, whose closure was
                    // compiled out of line in the baseline build.
                    let mut textures = Textures::new();
                    for (l, h) in hits.iter().enumerate().take(LANES) {
                        let a = match h {
                            Some(h) => textures.albedo(l, obj, h),
                            None => Vec3::ZERO,
                        };
                        (chunk.albedo[0][l], chunk.albedo[1][l], chunk.albedo[2][l]) =
                            (a.x, a.y, a.z);
                    }
                    textures.apply(&mut chunk.albedo);
                }
            }
            match obj.flat_emission() {
                Some(e) => chunk.splat_add(e),
                None => {
                    for (l, h) in hits.iter().enumerate().take(LANES) {
                        let e = match h {
                            Some(h) => obj.emission(h),
                            None => Vec3::ZERO,
                        };
                        (chunk.add[0][l], chunk.add[1][l], chunk.add[2][l]) = (e.x, e.y, e.z);
                    }
                }
            }
            return;
        }
        // PERF: the textures looked up after the loop, lane-wise: one lookup at a time,
        // each lane's texel cache misses waited on the one before (measured in this
        // commit's parent).
        let mut textures = Textures::new();
        for (l, hit) in hits.iter().enumerate() {
            let sample = match hit
                .as_ref()
                .and_then(|h| lookup.get(h.entity).map(|o| (h, o)))
            {
                Some((hit, obj)) => {
                    let (p, n) = lookup.surface(obj, hit);
                    let albedo = match obj.flat_albedo() {
                        Some(a) => a,
                        None => textures.albedo(l, obj, hit),
                    };
                    let emission = obj.flat_emission().unwrap_or_else(|| obj.emission(hit));
                    [p.into(), n.into(), albedo, emission]
                }
                None => [Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, sky],
            };
            chunk.set(l, sample);
        }
        textures.apply(&mut chunk.albedo);
    }
}

/// `to[..from.len()] = from` for at most [`LANES`] values.
///
/// PERF: a whole chunk as one fixed-size copy (vector moves; a partial one only at a row's
/// end): `copy_from_slice` of a run-time length called `memcpy` several times a chunk
/// (measured in this commit's parent).
#[inline(always)]
fn copy_lanes<T: Copy>(to: &mut [T], from: &[T]) {
    match (
        <&mut [T; LANES]>::try_from(&mut to[..]),
        <&[T; LANES]>::try_from(from),
    ) {
        (Ok(to), Ok(from)) => *to = *from,
        _ => to[..from.len()].copy_from_slice(from),
    }
}
