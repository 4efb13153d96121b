//! Sixteen samples of a row in structure-of-arrays form, so that the interpolation of a
//! triangle's corners and the lighting (normalising, each light's irradiance and cosine, the
//! shadow answers) run as loops over sixteen lanes that LLVM vectorises, compiled per
//! instruction set through the row's `simd::dispatch`.

use glam::{Vec2, Vec3};
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, LightKind, PlacedLight, TextureRef};

use super::object::{Corners, ShadeObject};

/// Samples in one chunk.
pub(crate) const LANES: usize = 16;

/// One value per sample of a chunk.
pub(crate) type Lane = [f32; LANES];

/// A chunk's samples by component.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Chunk {
    /// World positions of the hits.
    pub p: [Lane; 3],
    /// Shading normals (not unit until [`light_chunk`] makes them so; zero on a miss).
    pub n: [Lane; 3],
    /// Linear albedo (zero on a miss).
    pub albedo: [Lane; 3],
    /// Linear colour added after lighting: emission on a hit, the sky on a miss.
    pub add: [Lane; 3],
}

impl Default for Chunk {
    fn default() -> Self {
        Self {
            p: [[0.0; LANES]; 3],
            n: [[0.0; LANES]; 3],
            albedo: [[0.0; LANES]; 3],
            add: [[0.0; LANES]; 3],
        }
    }
}

impl Chunk {
    /// Sample `l`'s position, normal, albedo and added colour.
    #[inline(always)]
    pub fn set(&mut self, l: usize, [p, n, albedo, add]: [Vec3; 4]) {
        for (lane, v) in [
            (&mut self.p, p),
            (&mut self.n, n),
            (&mut self.albedo, albedo),
            (&mut self.add, add),
        ] {
            lane[0][l] = v.x;
            lane[1][l] = v.y;
            lane[2][l] = v.z;
        }
    }

    /// Every sample on one triangle: positions and normals interpolated from `corners` at
    /// barycentrics `(u, v)`, as [`Corners::surface`] does one sample (the same operations
    /// in the same order, so the same bits).
    #[inline(always)]
    pub fn surface(&mut self, corners: &Corners, u: &Lane, v: &Lane) {
        let mut w = [0.0; LANES];
        for l in 0..LANES {
            w[l] = 1.0 - u[l] - v[l];
        }
        let [a, b, c] = corners.points;
        let [i, j, k] = corners.normals;
        for (d, (out, nrm)) in self.p.iter_mut().zip(&mut self.n).enumerate() {
            let (a, b, c, i, j, k) = (a[d], b[d], c[d], i[d], j[d], k[d]);
            for l in 0..LANES {
                out[l] = a * w[l] + b * u[l] + c * v[l];
                nrm[l] = i * w[l] + j * u[l] + k * v[l];
            }
        }
    }

    /// Every sample's albedo `albedo`.
    #[inline(always)]
    pub fn splat_albedo(&mut self, albedo: Vec3) {
        for (lane, v) in self.albedo.iter_mut().zip(albedo.to_array()) {
            *lane = [v; LANES];
        }
    }

    /// Every sample's albedo `factor` times the texture's colour `texture`, by component.
    #[inline(always)]
    pub fn textured_albedo(&mut self, factor: Vec3, texture: &[Lane; 3]) {
        for ((lane, f), t) in self.albedo.iter_mut().zip(factor.to_array()).zip(texture) {
            for l in 0..LANES {
                lane[l] = f * t[l];
            }
        }
    }

    /// Every sample's added colour `add`.
    #[inline(always)]
    pub fn splat_add(&mut self, add: Vec3) {
        for (lane, v) in self.add.iter_mut().zip(add.to_array()) {
            *lane = [v; LANES];
        }
    }
}

/// The lanes of a chunk still to be multiplied by their base colour texture: the texture
/// each reads (none for the others) and where.
pub(crate) struct Textures<'t> {
    texture: [Option<&'t TextureRef>; LANES],
    u: Lane,
    v: Lane,
}

impl<'t> Textures<'t> {
    pub fn new() -> Self {
        Self {
            texture: [None; LANES],
            u: [0.0; LANES],
            v: [0.0; LANES],
        }
    }

    /// Lane `l` reads `texture` at the (transformed) coordinate `uv`.
    #[inline(always)]
    fn set(&mut self, l: usize, texture: &'t TextureRef, uv: Vec2) {
        self.texture[l] = Some(texture);
        (self.u[l], self.v[l]) = (uv.x, uv.y);
    }

    /// Lane `l`'s albedo at `hit` on `obj` before its texture, the texture's lookup left
    /// here for [`Self::apply`].
    #[inline(always)]
    pub fn albedo(&mut self, l: usize, obj: &ShadeObject<'t>, hit: &Hit) -> Vec3 {
        let (a, texture) = obj.albedo_parts(hit);
        if let Some((t, uv)) = texture {
            self.set(l, t, uv);
        }
        a
    }

    /// Multiplies each waiting lane's `albedo` by its texture's colour, one lane-wise
    /// lookup per texture the chunk reads (as [`TextureRef::sample`] would, bit for bit),
    /// and forgets the lanes.
    #[inline(always)]
    pub fn apply(&mut self, albedo: &mut [Lane; 3]) {
        while let Some(t) = self.texture.iter().flatten().next().copied() {
            let c = sample_lanes(t, &self.u, &self.v);
            for l in 0..LANES {
                if self.texture[l].is_some_and(|x| std::ptr::eq(x, t)) {
                    for (a, c) in albedo.iter_mut().zip(&c) {
                        a[l] *= c[l];
                    }
                    self.texture[l] = None;
                }
            }
        }
    }
}

/// [`kinetrace_engine::Sampler::sample_rgb_lanes`] of `t` at every lane's `(u[l], v[l])`.
///
/// Compiled once, out of line (a task of its own, dispatched from the row's): inlined at
/// each call site with every wrap and filter, it made most of the row's code.
#[inline(always)]
pub(crate) fn sample_lanes(t: &TextureRef, u: &Lane, v: &Lane) -> [Lane; 3] {
    struct Sample<'a> {
        t: &'a TextureRef,
        u: &'a Lane,
        v: &'a Lane,
    }
    impl SimdTask for Sample<'_> {
        type Out = [Lane; 3];
        #[inline(always)]
        fn run<S: Isa>(self) -> [Lane; 3] {
            self.t
                .sampler
                .sample_rgb_lanes(&self.t.texture, self.u, self.v)
        }
    }
    dispatch(Sample { t, u, v })
}

/// A light's constants for [`light_chunk`], worked out once a frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LitBy {
    kind: LitKind,
    color: Vec3,
    intensity: f32,
}

#[derive(Clone, Copy, Debug)]
enum LitKind {
    /// Toward the light, and its coloured irradiance.
    Directional { to: Vec3, e: Vec3 },
    /// A point or spot light: where it is, `1 / range²` (0 without a range) and, for a spot,
    /// its axis, the outer cone's cosine and the falloff's scale.
    Positional {
        at: Vec3,
        inv_range2: f32,
        cone: Option<(Vec3, f32, f32)>,
    },
}

impl LitBy {
    pub fn new(light: &PlacedLight) -> Self {
        let l = &light.light;
        let kind = match l.kind {
            LightKind::Directional => LitKind::Directional {
                to: -light.direction,
                e: l.color * l.intensity,
            },
            // The range window and the spot cone as `PlacedLight::toward` has them.
            kind => LitKind::Positional {
                at: light.position,
                inv_range2: l.range.filter(|&r| r > 0.0).map_or(0.0, |r| 1.0 / (r * r)),
                cone: match kind {
                    LightKind::Spot {
                        inner_cone,
                        outer_cone,
                    } => {
                        let (cos_outer, cos_inner) = (outer_cone.cos(), inner_cone.cos());
                        Some((
                            light.direction,
                            cos_outer,
                            1.0 / (cos_inner - cos_outer).max(1e-3),
                        ))
                    }
                    _ => None,
                },
            },
        };
        Self {
            kind,
            color: l.color,
            intensity: l.intensity,
        }
    }
}

/// The lighting of a chunk: the normals made unit and turned toward the eye, each light's
/// irradiance times the cosine where its shadow ray got through (`lights[i]` with its
/// chunk's shadow answers), then `albedo x (ambient + (1 - ambient) x exposure x direct) +
/// add`, by component.
#[inline(always)]
pub(crate) fn light_chunk(
    chunk: &mut Chunk,
    lights: &[(LitBy, [bool; LANES])],
    eye: Vec3,
    ambient: f32,
    exposure: f32,
) -> [Lane; 3] {
    let [px, py, pz] = &chunk.p;
    let [nx, ny, nz] = &mut chunk.n;
    for x in 0..LANES {
        let len2 = nx[x] * nx[x] + ny[x] * ny[x] + nz[x] * nz[x];
        let inv = if len2 > 0.0 { 1.0 / len2.sqrt() } else { 0.0 };
        let facing = nx[x] * (eye.x - px[x]) + ny[x] * (eye.y - py[x]) + nz[x] * (eye.z - pz[x]);
        let s = if facing < 0.0 { -inv } else { inv };
        nx[x] *= s;
        ny[x] *= s;
        nz[x] *= s;
    }
    let (mut dr, mut dg, mut db) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
    for (light, occluded) in lights {
        // PERF: a light every sample's shadow ray found blocked adds nothing (measured in
        // this commit's parent).
        if occluded.iter().all(|&o| o) {
            continue;
        }
        let color = light.color;
        let mut c = [0.0f32; LANES];
        match light.kind {
            LitKind::Directional { to, e } => {
                for x in 0..LANES {
                    let cos = (nx[x] * to.x + ny[x] * to.y + nz[x] * to.z).max(0.0);
                    c[x] = if occluded[x] { 0.0 } else { cos };
                }
                for x in 0..LANES {
                    dr[x] += e.x * c[x];
                    dg[x] += e.y * c[x];
                    db[x] += e.z * c[x];
                }
                continue;
            }
            LitKind::Positional {
                at,
                inv_range2,
                cone,
            } => {
                let (mut tx, mut ty, mut tz) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
                let (mut d2s, mut e) = ([0.0; LANES], [0.0; LANES]);
                for x in 0..LANES {
                    let (vx, vy, vz) = (at.x - px[x], at.y - py[x], at.z - pz[x]);
                    let d2 = (vx * vx + vy * vy + vz * vz).max(f32::MIN_POSITIVE);
                    let inv_d = 1.0 / d2.sqrt();
                    (tx[x], ty[x], tz[x]) = (vx * inv_d, vy * inv_d, vz * inv_d);
                    d2s[x] = d2;
                    e[x] = light.intensity / d2;
                }
                if inv_range2 > 0.0 {
                    for x in 0..LANES {
                        let q = d2s[x] * inv_range2;
                        e[x] *= (1.0 - q * q).clamp(0.0, 1.0);
                    }
                }
                if let Some((axis, cos_outer, scale)) = cone {
                    for x in 0..LANES {
                        let a = ((-(axis.x * tx[x] + axis.y * ty[x] + axis.z * tz[x]) - cos_outer)
                            * scale)
                            .clamp(0.0, 1.0);
                        e[x] *= a * a;
                    }
                }
                for x in 0..LANES {
                    let cos = (nx[x] * tx[x] + ny[x] * ty[x] + nz[x] * tz[x]).max(0.0) * e[x];
                    c[x] = if occluded[x] { 0.0 } else { cos };
                }
            }
        }
        for x in 0..LANES {
            dr[x] += color.x * c[x];
            dg[x] += color.y * c[x];
            db[x] += color.z * c[x];
        }
    }
    let k = (1.0 - ambient) * exposure;
    let [ar, ag, ab] = &chunk.albedo;
    let [er, eg, eb] = &chunk.add;
    let mut out = [[0.0; LANES]; 3];
    for x in 0..LANES {
        out[0][x] = ar[x] * (ambient + k * dr[x]) + er[x];
        out[1][x] = ag[x] * (ambient + k * dg[x]) + eg[x];
        out[2][x] = ab[x] * (ambient + k * db[x]) + eb[x];
    }
    out
}
