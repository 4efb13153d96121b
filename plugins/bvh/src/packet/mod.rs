//! Packet traversal: up to [`MAX_PACKET`] coherent rays (a screen tile's primary rays, or its
//! shadow rays toward a point light) walk the wide BVH together, as Wald, Boulos and
//! Shirley 2007 ("Ray tracing deformable scenes using dynamic bounding volume hierarchies")
//! and Embree's `BVHNIntersectorKHybrid` do:
//!
//! - the packet carries interval bounds of its origins and inverse directions (its frustum,
//!   [`frustum::Frustum`]); one test of those intervals against a node's children culls
//!   every child no ray of the packet can enter ([`frustum`]);
//! - a child that survives is tested against the packet's active rays, sixteen lanes at a
//!   time ([`kernels::box_chunk`]): the rays that enter it form its mask, so a packet that
//!   diverges keeps only the rays that still agree;
//! - a child entered by one ray alone is finished by that ray with the single-ray traversal
//!   ([`crate::traverse_wide`]): per-ray work where the packet has diverged;
//! - a leaf's triangles are each tested against all of its active rays, sixteen lanes at a
//!   time ([`kernels`]), the same operations as the single-ray tests, lane by lane, so a
//!   packet reports what its rays traced one by one report.
//!
//! The kernels are plain loops over sixteen lanes that LLVM vectorises; [`kinetrace_engine::simd`] compiles
//! each entry point for AVX-512, AVX2 and the baseline (SSE2 on x86-64, NEON on aarch64) and
//! picks one at run time.

pub(crate) mod bvh;
pub(crate) mod frustum;
pub(crate) mod kernels;
pub(crate) mod single;
pub(crate) mod tlas;
pub(crate) mod walk;

pub use bvh::MIN_PACKET;

use glam::Vec3;
use kinetrace_engine::{Ray, RayPacket};

use crate::traverse::EXIT_PAD;

/// Rays in one SIMD chunk of a packet.
pub(crate) const LANES: usize = 16;

/// Most rays in one packet (a 16 x 16 tile, as the engine's [`RayPacket`]).
pub const MAX_PACKET: usize = kinetrace_engine::PACKET_RAYS;

/// Chunks of [`LANES`] rays in a full packet.
pub(crate) const CHUNKS: usize = MAX_PACKET / LANES;

/// Which rays of a packet take part, one bit per ray, chunk by chunk.
pub(crate) type Mask = [u16; CHUNKS];

/// One value per ray, aligned for 512-bit loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Lanes<T>(pub [T; MAX_PACKET]);

impl<T: Copy> Lanes<T> {
    /// The values of chunk `c`.
    #[inline(always)]
    pub fn chunk(&self, c: usize) -> &[T; LANES] {
        self.0[c * LANES..][..LANES]
            .try_into()
            .expect("chunk in range")
    }

    /// The values of chunk `c`, to write.
    #[inline(always)]
    pub fn chunk_mut(&mut self, c: usize) -> &mut [T; LANES] {
        (&mut self.0[c * LANES..][..LANES])
            .try_into()
            .expect("chunk in range")
    }
}

/// A packet's rays in SoA form with their traversal constants and their results so far.
///
/// `tfar` is the closest hit so far (closest-hit walks) or `-inf` once a ray is occluded
/// (any-hit walks), so an occluded ray enters no box and accepts no triangle.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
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
    /// `(1 / d) * EXIT_PAD`, the slab test's padded exit reciprocal.
    pub inv_far: [Lanes<f32>; 3],
    /// Smallest accepted `t`.
    pub tnear: Lanes<f32>,
    /// Largest accepted `t`: lowered by hits.
    pub tfar: Lanes<f32>,
    /// The watertight test's axis permutation `kx, ky, kz`.
    pub k: [Lanes<u32>; 3],
    /// The watertight test's shear `(d[kx] / d[kz], d[ky] / d[kz], 1 / d[kz])`.
    pub shear: [Lanes<f32>; 3],
    /// The origin on the permuted axes, `o[kx], o[ky], o[kz]`.
    pub ok: [Lanes<f32>; 3],
    /// Per chunk: the permutation its rays share ([`kernels::pack_axes`]), or
    /// [`kernels::MIXED_AXES`].
    pub axes: [u8; CHUNKS],
    /// Barycentrics of the closest hit so far.
    pub u: Lanes<f32>,
    /// See `u`.
    pub v: Lanes<f32>,
    /// Input triangle index of the closest hit so far (`u32::MAX`: none).
    pub prim: Lanes<u32>,
    /// Top-level instance (leaf order) of the closest hit so far (`u32::MAX`: none).
    pub inst: Lanes<u32>,
}

impl Packet {
    /// An empty packet on the heap (it is about 18 KB).
    pub fn boxed() -> Box<Self> {
        let f = Lanes([0.0f32; MAX_PACKET]);
        let z = Lanes([0u32; MAX_PACKET]);
        Box::new(Self {
            n: 0,
            chunks: 0,
            o: [f; 3],
            d: [f; 3],
            inv: [f; 3],
            inv_far: [f; 3],
            tnear: f,
            tfar: f,
            k: [z; 3],
            shear: [f; 3],
            ok: [f; 3],
            axes: [0; CHUNKS],
            u: f,
            v: f,
            prim: z,
            inst: z,
        })
    }

    /// Loads `rays` and computes their constants; lanes past the last ray of the last chunk
    /// hold a ray that enters nothing.
    #[inline(always)]
    pub fn load(&mut self, rays: &RayPacket) {
        let n = rays.len();
        // Whole chunks (fixed-size copies stay vector moves; a copy of `n` values became a
        // `memmove` call); `finish` overwrites the lanes past `n`.
        for c in 0..n.div_ceil(LANES) {
            let at = c * LANES;
            let chunk = |v: &[f32; MAX_PACKET]| -> [f32; LANES] {
                v[at..at + LANES].try_into().expect("chunk in range")
            };
            for a in 0..3 {
                *self.o[a].chunk_mut(c) = chunk(&rays.origin[a]);
                *self.d[a].chunk_mut(c) = chunk(&rays.dir[a]);
            }
            *self.tnear.chunk_mut(c) = chunk(&rays.tnear);
            *self.tfar.chunk_mut(c) = chunk(&rays.tfar);
        }
        self.finish(n);
    }

    /// Writes ray `i` (its constants come with [`Packet::finish`]).
    #[inline(always)]
    pub fn set_ray(&mut self, i: usize, origin: Vec3, dir: Vec3, tnear: f32, tfar: f32) {
        for a in 0..3 {
            self.o[a].0[i] = origin[a];
            self.d[a].0[i] = dir[a];
        }
        self.tnear.0[i] = tnear;
        self.tfar.0[i] = tfar;
    }

    /// Takes the rays of `m` from `from`, moved into the space `to_from_from` maps into, in
    /// the same lanes (the walk that follows starts with mask `m`): each ray exactly as
    /// [`Ray::transformed`] moves it (glam's operations in its order, lane by lane), the
    /// origin as a point, the direction as a vector, the interval unchanged; its constants,
    /// and no hit yet. In a chunk of `m`, the lanes outside `m` copy the first ray of `m`
    /// with an empty interval (so they widen no frustum); chunks without a ray of `m` are left
    /// as they were and must not be read.
    ///
    /// PERF: whole chunks, sixteen lanes at a time, rather than the rays of `m` gathered into
    /// the first lanes one by one and their hits scattered back: instances are mostly entered
    /// by nearly whole packets (robot's rigid parts; measured in b818d92).
    #[inline(always)]
    pub fn enter(&mut self, from: &Packet, m: &Mask, to_from_from: &glam::Affine3A) {
        self.n = from.n;
        self.chunks = from.chunks;
        let Some(first) = first_ray(m, from.chunks) else {
            return;
        };
        let mt = to_from_from.matrix3;
        let cols = [mt.x_axis, mt.y_axis, mt.z_axis].map(|c| c.to_array());
        let t = to_from_from.translation.to_array();
        for (c, &mc) in m.iter().enumerate().take(from.chunks) {
            if mc == 0 {
                continue;
            }
            let o = [
                walk::blend(mc, from.o[0].chunk(c), &[from.o[0].0[first]; LANES]),
                walk::blend(mc, from.o[1].chunk(c), &[from.o[1].0[first]; LANES]),
                walk::blend(mc, from.o[2].chunk(c), &[from.o[2].0[first]; LANES]),
            ];
            let d = [
                walk::blend(mc, from.d[0].chunk(c), &[from.d[0].0[first]; LANES]),
                walk::blend(mc, from.d[1].chunk(c), &[from.d[1].0[first]; LANES]),
                walk::blend(mc, from.d[2].chunk(c), &[from.d[2].0[first]; LANES]),
            ];
            for a in 0..3 {
                let (oa, da) = (self.o[a].chunk_mut(c), self.d[a].chunk_mut(c));
                for l in 0..LANES {
                    let v = cols[0][a] * o[0][l] + cols[1][a] * o[1][l] + cols[2][a] * o[2][l];
                    oa[l] = v + t[a];
                    da[l] = cols[0][a] * d[0][l] + cols[1][a] * d[1][l] + cols[2][a] * d[2][l];
                }
            }
            *self.tnear.chunk_mut(c) =
                walk::blend(mc, from.tnear.chunk(c), &[from.tnear.0[first]; LANES]);
            *self.tfar.chunk_mut(c) =
                walk::blend(mc, from.tfar.chunk(c), &[f32::NEG_INFINITY; LANES]);
            self.constants(c);
            self.prim.chunk_mut(c).fill(u32::MAX);
            self.inst.chunk_mut(c).fill(u32::MAX);
        }
    }

    /// Takes the first `n` rays written by [`Packet::set_ray`]: pads the last chunk with
    /// copies of the first ray that enter nothing (`tfar = -inf`), computes every ray's constants, clears the hits.
    #[inline(always)]
    pub fn finish(&mut self, n: usize) {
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
            self.constants(c);
        }
        let end = self.chunks * LANES;
        self.prim.0[..end].fill(u32::MAX);
        self.inst.0[..end].fill(u32::MAX);
    }

    /// The slab test's reciprocals and the watertight test's axes, shear and permuted origin
    /// for chunk `c`, lane by lane exactly as `WatertightRay::new` computes them.
    #[inline(always)]
    fn constants(&mut self, c: usize) {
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
        let mut invf = [[0.0f32; LANES]; 3];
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
                invf[a][l] = inv[a][l] * EXIT_PAD;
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
        let first = kernels::pack_axes(k[0][0], k[1][0], k[2][0]);
        let same: [bool; LANES] =
            core::array::from_fn(|l| kernels::pack_axes(k[0][l], k[1][l], k[2][l]) == first);
        self.axes[c] = if kernels::bits(&same) == u16::MAX {
            first
        } else {
            kernels::MIXED_AXES
        };
        for a in 0..3 {
            *self.inv[a].chunk_mut(c) = inv[a];
            *self.inv_far[a].chunk_mut(c) = invf[a];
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

/// Whether a ray of `rays` reaches back behind its origin (`tnear < 0`). Such packets are
/// traced ray by ray: the single-ray slab test adds the absolute exit slack those rays need
/// ([`crate::traverse::BACK_PAD`]), which the packet kernels and the frustum leave out of
/// their hot loops. Engines' primary and shadow rays start at `tnear >= 0`.
#[inline]
pub(crate) fn reaches_back(rays: &RayPacket) -> bool {
    rays.tnear[..rays.len()]
        .iter()
        .fold(false, |a, &t| a | (t < 0.0))
}

/// The first ray set in `m`, if any.
#[inline(always)]
pub(crate) fn first_ray(m: &Mask, chunks: usize) -> Option<usize> {
    m[..chunks]
        .iter()
        .position(|&b| b != 0)
        .map(|c| c * LANES + m[c].trailing_zeros() as usize)
}

/// Rays set in `m`.
#[inline(always)]
pub(crate) fn count(m: &Mask, chunks: usize) -> u32 {
    m[..chunks].iter().map(|b| b.count_ones()).sum()
}

/// The rays of `m`, one index at a time.
#[inline(always)]
pub(crate) fn for_each(m: &Mask, chunks: usize, mut f: impl FnMut(usize)) {
    for (c, &bits) in m[..chunks].iter().enumerate() {
        let mut b = bits;
        while b != 0 {
            f(c * LANES + b.trailing_zeros() as usize);
            b &= b - 1;
        }
    }
}
