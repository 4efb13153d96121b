//! Shading: each sample's hit lit by every light whose shadow ray got through
//! (`albedo x (ambient + (1 - ambient) x exposure x sum of irradiance x N·L) + emission`,
//! the albedo the base colour factor times its texture times the vertex colour), misses
//! getting a sky gradient; or, for the raycast column, the hit object's flat colour. With
//! several samples per pixel the samples' linear colours are averaged (a box filter).

mod lanes;
mod object;
mod srgb;

use glam::Vec3;
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Framebuffer, PlacedLight, TraceResult};
use rayon::prelude::*;

use lanes::{RowLanes, RowLight};
use object::Lookup;
pub use object::{ShadeObject, ShadeObjects};
pub use srgb::{Srgb8, linear_to_srgb8};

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
    // Each light with its shadow answers, looked up once.
    let lights: Vec<(&PlacedLight, &[bool])> = (0..result.lights.len())
        .map(|l| (&result.lights[l], result.occluded_by(l)))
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
    fb.pixels.clear();
    fb.pixels.resize(w * h, [0, 0, 0, 255]);
    fb.hdr.clear();
    if w == 0 || h == 0 || result.primary.len() != samples {
        return;
    }
    if params.hdr {
        fb.hdr.resize(w * h, [0.0; 3]);
        fb.pixels
            .par_chunks_mut(w)
            .zip(fb.hdr.par_chunks_mut(w))
            .enumerate()
            .for_each_init(Scratch::default, |scratch, (y, (px, hdr))| {
                shader.row(y, scratch);
                shader.encode(&scratch.pixels, px);
                for (o, c) in hdr.iter_mut().zip(&scratch.pixels) {
                    *o = c.to_array();
                }
            });
    } else {
        fb.pixels.par_chunks_mut(w).enumerate().for_each_init(
            Scratch::default,
            |scratch, (y, px)| {
                shader.row(y, scratch);
                shader.encode(&scratch.pixels, px);
            },
        );
    }
}

/// One frame's shading, shared by the rows.
struct Shader<'f, 'a> {
    result: &'f TraceResult,
    objects: &'f ShadeObjects<'a>,
    params: &'f ShadingParams,
    lights: &'f [(&'f PlacedLight, &'f [bool])],
    /// Samples per pixel along each axis.
    k: usize,
    encoder: Srgb8,
}

/// What each worker reuses from row to row.
#[derive(Default)]
struct Scratch {
    lanes: RowLanes,
    samples: Vec<Vec3>,
    pixels: Vec<Vec3>,
}

impl Shader<'_, '_> {
    /// The linear colours of output row `y`, in `scratch.pixels`.
    fn row(&self, y: usize, scratch: &mut Scratch) {
        let sw = self.result.width as usize;
        let w = sw / self.k;
        let Scratch {
            lanes,
            samples,
            pixels,
        } = scratch;
        pixels.clear();
        pixels.resize(w, Vec3::ZERO);
        if self.k == 1 {
            self.sample_row(y, lanes, pixels);
            return;
        }
        samples.resize(sw, Vec3::ZERO);
        for sy in y * self.k..(y + 1) * self.k {
            self.sample_row(sy, lanes, samples);
            for (x, o) in pixels.iter_mut().enumerate() {
                *o += samples[x * self.k..(x + 1) * self.k].iter().sum::<Vec3>();
            }
        }
        let inv = 1.0 / (self.k * self.k) as f32;
        pixels.iter_mut().for_each(|c| *c *= inv);
    }

    /// The linear colours of sample row `sy` into `out` (one per sample of the row).
    fn sample_row(&self, sy: usize, lanes: &mut RowLanes, out: &mut [Vec3]) {
        let sw = self.result.width as usize;
        let sh = self.result.height as usize;
        let s = if sh > 1 {
            sy as f32 / (sh - 1) as f32
        } else {
            0.0
        };
        let sky = self.params.sky_top.lerp(self.params.sky_bottom, s);
        let hits = &self.result.primary[sy * sw..][..sw];
        let mut lookup = Lookup::new(self.objects);
        if self.params.mode == ShadeMode::Raycast {
            for (o, hit) in out.iter_mut().zip(hits) {
                *o = match hit.as_ref().and_then(|h| lookup.get(h.entity)) {
                    Some(obj) => obj.base_color.truncate(),
                    None => sky,
                };
            }
            return;
        }
        lanes.fill(sw, |x| {
            match hits[x]
                .as_ref()
                .and_then(|h| lookup.get(h.entity).map(|o| (h, o)))
            {
                Some((hit, obj)) => {
                    let (p, n) = lookup.surface(obj, hit);
                    let albedo = obj.albedo(hit).truncate();
                    let emission = if obj.emits() {
                        obj.emission(hit)
                    } else {
                        Vec3::ZERO
                    };
                    [p, n, albedo, emission]
                }
                None => [Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, sky],
            }
        });
        let lights: Vec<(&PlacedLight, &[bool])> = self
            .lights
            .iter()
            .map(|&(l, occ)| (l, &occ[sy * sw..][..sw]))
            .collect();
        dispatch(RowLight {
            lanes,
            lights: &lights,
            eye: self.result.eye,
            ambient: self.params.ambient,
            exposure: self.result.exposure,
            out,
        });
    }

    /// Linear colours to RGBA8, compiled for the dispatched instruction set.
    #[inline]
    fn encode(&self, row: &[Vec3], px: &mut [[u8; 4]]) {
        dispatch(EncodeRow {
            encoder: self.encoder,
            row,
            px,
        });
    }
}

/// [`Srgb8::encode_row`] as a task, so that its square roots are vectorised per
/// instruction set.
struct EncodeRow<'r> {
    encoder: Srgb8,
    row: &'r [Vec3],
    px: &'r mut [[u8; 4]],
}

impl SimdTask for EncodeRow<'_> {
    type Out = ();

    #[inline(always)]
    fn run<S: Isa>(self) {
        self.encoder.encode_row(self.row, self.px);
    }
}
