//! The rays of a packet in SoA form with the constants every structure's kernels read: the
//! slab test's reciprocals and the watertight test's permutation, shear and permuted origin,
//! computed sixteen lanes at a time exactly as the single-ray tests compute them.

use glam::Vec3;

use super::{CHUNKS, LANES, Lanes, Mask, bits, pack_axes};
use crate::geometry::{PACKET_RAYS, Ray, RayPacket};

/// A packet's rays, their constants and their closest hits so far.
///
/// `tfar` is the closest hit so far (closest-hit walks) or `-inf` once a ray is occluded
/// (any-hit walks), so an occluded ray enters no box and accepts no triangle. Lanes past the
/// last ray of the last chunk copy the first ray with an empty interval, so they widen no
/// frustum and hit nothing.
#[derive(Clone, Debug)]
pub struct RayLanes {
    /// Rays in use.
    pub n: usize,
    /// Chunks in use, `ceil(n / LANES)`.
    pub chunks: usize,
    /// Origins by axis.
    pub o: [Lanes<f32>; 3],
    /// Directions by axis.
    pub d: [Lanes<f32>; 3],
    /// `1 / d`.
    pub inv: [Lanes<f32>; 3],
    /// Smallest accepted `t`.
    pub tnear: Lanes<f32>,
    /// Largest accepted `t`: lowered by hits, `-inf` once occluded.
    pub tfar: Lanes<f32>,
    /// The watertight test's axis permutation `kx, ky, kz`.
    pub k: [Lanes<u32>; 3],
    /// The watertight test's shear `(d[kx] / d[kz], d[ky] / d[kz], 1 / d[kz])`.
    pub shear: [Lanes<f32>; 3],
    /// The origin on the permuted axes, `o[kx], o[ky], o[kz]`.
    pub ok: [Lanes<f32>; 3],
    /// Per chunk: the permutation its rays share ([`pack_axes`]), or [`super::MIXED_AXES`].
    pub axes: [u8; CHUNKS],
    /// Barycentrics of the closest hit so far.
    pub u: Lanes<f32>,
    /// See `u`.
    pub v: Lanes<f32>,
    /// Triangle of the closest hit so far, or of the occlusion (`u32::MAX`: none).
    pub prim: Lanes<u32>,
}

impl Default for RayLanes {
    fn default() -> Self {
        Self::new()
    }
}

impl RayLanes {
    /// No rays.
    pub fn new() -> Self {
        let f = Lanes::splat(0.0f32);
        let z = Lanes::splat(0u32);
        Self {
            n: 0,
            chunks: 0,
            o: [f; 3],
            d: [f; 3],
            inv: [f; 3],
            tnear: f,
            tfar: f,
            k: [z; 3],
            shear: [f; 3],
            ok: [f; 3],
            axes: [0; CHUNKS],
            u: f,
            v: f,
            prim: z,
        }
    }

    /// Loads `rays` and computes their constants ([`RayLanes::finish`]).
    #[inline(always)]
    pub fn load(&mut self, rays: &RayPacket) {
        self.load_with(rays, |_, _| {});
    }

    /// [`RayLanes::load`], handing each chunk's reciprocals to `also` as it computes them
    /// ([`RayLanes::constants_with`]).
    #[inline(always)]
    pub fn load_with(&mut self, rays: &RayPacket, also: impl FnMut(usize, &[[f32; LANES]; 3])) {
        let n = rays.len();
        // Whole chunks (fixed-size copies stay vector moves; a copy of `n` values became a
        // `memmove` call); `finish` overwrites the lanes past `n`.
        for c in 0..n.div_ceil(LANES) {
            let at = c * LANES;
            let chunk = |v: &[f32; PACKET_RAYS]| -> [f32; LANES] {
                v[at..at + LANES].try_into().expect("chunk in range")
            };
            for a in 0..3 {
                *self.o[a].chunk_mut(c) = chunk(&rays.origin[a]);
                *self.d[a].chunk_mut(c) = chunk(&rays.dir[a]);
            }
            *self.tnear.chunk_mut(c) = chunk(&rays.tnear);
            *self.tfar.chunk_mut(c) = chunk(&rays.tfar);
        }
        self.finish_with(n, also);
    }

    /// Writes ray `i` (its constants come with [`RayLanes::finish`]).
    #[inline(always)]
    pub fn set_ray(&mut self, i: usize, origin: Vec3, dir: Vec3, tnear: f32, tfar: f32) {
        for a in 0..3 {
            self.o[a].0[i] = origin[a];
            self.d[a].0[i] = dir[a];
        }
        self.tnear.0[i] = tnear;
        self.tfar.0[i] = tfar;
    }

    /// Takes the first `n` rays written by [`RayLanes::set_ray`] (or [`RayLanes::load`]):
    /// pads the last chunk with copies of the first ray that enter nothing (`tfar = -inf`),
    /// computes every ray's constants, clears the hits.
    #[inline(always)]
    pub fn finish(&mut self, n: usize) {
        self.finish_with(n, |_, _| {});
    }

    /// [`RayLanes::finish`], handing each chunk's reciprocals to `also`
    /// ([`RayLanes::constants_with`]).
    #[inline(always)]
    pub fn finish_with(&mut self, n: usize, mut also: impl FnMut(usize, &[[f32; LANES]; 3])) {
        self.n = n;
        self.chunks = n.div_ceil(LANES);
        // Padding lanes copy the first ray (so they widen no frustum) with an empty interval.
        if n > 0 {
            let (o, d) = (self.ray(0).origin, self.ray(0).dir);
            let tnear = self.tnear.0[0];
            for i in n..self.chunks * LANES {
                self.set_ray(i, o, d, tnear, f32::NEG_INFINITY);
            }
        }
        for c in 0..self.chunks {
            self.constants_with(
                c,
                #[inline(always)]
                |inv| also(c, inv),
            );
        }
        self.prim.0[..self.chunks * LANES].fill(u32::MAX);
    }

    /// The reciprocals and the watertight test's axes, shear and permuted origin for chunk
    /// `c`, lane by lane exactly as [`crate::geometry::WatertightRay::new`] computes them.
    #[inline(always)]
    pub fn constants(&mut self, c: usize) {
        self.constants_with(c, |_| {});
    }

    /// [`RayLanes::constants`], handing the chunk's reciprocals to `also` while they are in
    /// registers (a structure's own per-ray constants, such as the BVH's padded exit
    /// reciprocals: a second loop reloaded them).
    #[inline(always)]
    pub fn constants_with(&mut self, c: usize, also: impl FnOnce(&[[f32; LANES]; 3])) {
        let o = [
            *self.o[0].chunk(c),
            *self.o[1].chunk(c),
            *self.o[2].chunk(c),
        ];
        let d = [
            *self.d[0].chunk(c),
            *self.d[1].chunk(c),
            *self.d[2].chunk(c),
        ];
        let mut inv = [[0.0f32; LANES]; 3];
        let mut k = [[0u32; LANES]; 3];
        let mut s = [[0.0f32; LANES]; 3];
        let mut ok = [[0.0f32; LANES]; 3];
        for l in 0..LANES {
            // Selects between values already in registers: indexing the arrays by a lane's
            // axis became gathers.
            let pick = |v: &[[f32; LANES]; 3], axis: u32| {
                let (x, y, z) = (v[0][l], v[1][l], v[2][l]);
                let xy = if axis == 0 { x } else { y };
                if axis == 2 { z } else { xy }
            };
            for a in 0..3 {
                inv[a][l] = 1.0 / d[a][l];
            }
            let (ax, ay, az) = (d[0][l].abs(), d[1][l].abs(), d[2][l].abs());
            let kz: u32 = if ax >= ay && ax >= az {
                0
            } else if ay >= az {
                1
            } else {
                2
            };
            let kx0 = if kz == 2 { 0 } else { kz + 1 };
            let ky0 = if kx0 == 2 { 0 } else { kx0 + 1 };
            let dz = pick(&d, kz);
            let swap = dz < 0.0;
            let kx = if swap { ky0 } else { kx0 };
            let ky = if swap { kx0 } else { ky0 };
            s[0][l] = pick(&d, kx) / dz;
            s[1][l] = pick(&d, ky) / dz;
            s[2][l] = 1.0 / dz;
            k[0][l] = kx;
            k[1][l] = ky;
            k[2][l] = kz;
            ok[0][l] = pick(&o, kx);
            ok[1][l] = pick(&o, ky);
            ok[2][l] = pick(&o, kz);
        }
        let first = pack_axes(k[0][0], k[1][0], k[2][0]);
        let same: [bool; LANES] =
            core::array::from_fn(|l| pack_axes(k[0][l], k[1][l], k[2][l]) == first);
        self.axes[c] = if bits(&same) == u16::MAX {
            first
        } else {
            super::MIXED_AXES
        };
        also(&inv);
        for a in 0..3 {
            *self.inv[a].chunk_mut(c) = inv[a];
            *self.k[a].chunk_mut(c) = k[a];
            *self.shear[a].chunk_mut(c) = s[a];
            *self.ok[a].chunk_mut(c) = ok[a];
        }
    }

    /// Ray `i` as a single ray (its current `tfar`).
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        let v = |l: &[Lanes<f32>; 3]| Vec3::new(l[0].0[i], l[1].0[i], l[2].0[i]);
        Ray::new(v(&self.o), v(&self.d), self.tnear.0[i], self.tfar.0[i])
    }

    /// The mask of every ray in use.
    #[inline(always)]
    pub fn all(&self) -> Mask {
        let mut m = [0u16; CHUNKS];
        for (c, bits) in m.iter_mut().enumerate().take(self.chunks) {
            let left = self.n - c * LANES;
            *bits = if left >= LANES {
                u16::MAX
            } else {
                (1u16 << left) - 1
            };
        }
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::WatertightRay;

    #[test]
    fn constants_are_the_single_ray_tests_own() {
        let mut state = 7u32;
        let mut rng = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32
        };
        let mut lanes = RayLanes::new();
        let n = 37;
        let mut rays = Vec::new();
        for i in 0..n {
            let o = Vec3::new(rng(), rng(), rng()) * 10.0;
            // Some directions with equal or zero components, to exercise the ties.
            let d = match i % 4 {
                0 => Vec3::new(rng(), rng(), rng()) - 0.5,
                1 => Vec3::new(1.0, -1.0, 0.0),
                2 => Vec3::new(0.0, 0.0, -2.0),
                _ => Vec3::new(-0.3, 0.3, 0.3),
            };
            lanes.set_ray(i, o, d, 0.5, 100.0);
            rays.push((o, d));
        }
        lanes.finish(n);
        for (i, &(o, d)) in rays.iter().enumerate() {
            let wr = WatertightRay::new(o, d, 0.5, 100.0);
            let k = wr.axes();
            for a in 0..3 {
                assert_eq!(lanes.k[a].0[i], k[a] as u32, "ray {i} axis {a}");
                assert_eq!(lanes.shear[a].0[i].to_bits(), wr.shear()[a].to_bits());
                assert_eq!(lanes.ok[a].0[i].to_bits(), o[k[a]].to_bits());
                assert_eq!(lanes.inv[a].0[i].to_bits(), d.recip()[a].to_bits());
            }
        }
        // Padding lanes hit nothing; no hits yet.
        assert!(
            lanes.tfar.0[n..lanes.chunks * LANES]
                .iter()
                .all(|&t| t == f32::NEG_INFINITY)
        );
        assert!(
            lanes.prim.0[..lanes.chunks * LANES]
                .iter()
                .all(|&p| p == u32::MAX)
        );
        assert_eq!(lanes.all(), super::super::first_rays(n));
    }
}
