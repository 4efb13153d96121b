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
//! The rays, their constants and the triangle kernel are the engine's packet core
//! ([`kinetrace_engine::lanes`]), which the grid and the kd-tree share; the box kernels are
//! the BVH's ([`kernels`]). They are plain loops over sixteen lanes that LLVM vectorises;
//! [`kinetrace_engine::simd`] compiles each entry point for AVX-512, AVX2 and the baseline (SSE2 on x86-64, NEON on aarch64) and
//! picks one at run time.

pub(crate) mod bvh;
pub(crate) mod frustum;
pub(crate) mod kernels;
pub(crate) mod single;
pub(crate) mod walk;

pub use bvh::MIN_PACKET;

use kinetrace_engine::lanes::{RayLanes, blend};
use kinetrace_engine::{Ray, RayPacket};

use crate::traverse::EXIT_PAD;

pub(crate) use kinetrace_engine::lanes::{CHUNKS, LANES, Lanes, Mask, count, first_ray, for_each};

/// Most rays in one packet (a 16 x 16 tile, as the engine's [`RayPacket`]).
pub const MAX_PACKET: usize = kinetrace_engine::PACKET_RAYS;

/// A packet's rays ([`RayLanes`]: SoA, with the triangle test's constants and the closest
/// hits so far) with what the BVH's walk adds: the slab test's padded exit reciprocals and
/// the top-level instance of each closest hit.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
    /// The rays, their constants and hits.
    pub rays: RayLanes,
    /// `(1 / d) * EXIT_PAD`, the slab test's padded exit reciprocal.
    pub inv_far: [Lanes<f32>; 3],
    /// Top-level instance (leaf order) of the closest hit so far (`u32::MAX`: none).
    pub inst: Lanes<u32>,
}

impl Packet {
    /// An empty packet on the heap (it is about 18 KB).
    pub fn boxed() -> Box<Self> {
        Box::new(Self {
            rays: RayLanes::new(),
            inv_far: [Lanes::splat(0.0); 3],
            inst: Lanes::splat(0),
        })
    }

    /// Loads `rays` and computes their constants; lanes past the last ray of the last chunk
    /// hold a ray that enters nothing.
    #[inline(always)]
    pub fn load(&mut self, rays: &RayPacket) {
        let inv_far = &mut self.inv_far;
        self.rays.load_with(
            rays,
            #[inline(always)]
            |c, inv| exit_reciprocals(inv, inv_far, c),
        );
        self.inst.0[..self.rays.chunks * LANES].fill(u32::MAX);
    }

    /// Takes the first `n` rays written by [`RayLanes::set_ray`] ([`RayLanes::finish`]),
    /// with the BVH's constants and no instance hit.
    #[cfg(test)]
    pub fn finish(&mut self, n: usize) {
        let inv_far = &mut self.inv_far;
        self.rays.finish_with(
            n,
            #[inline(always)]
            |c, inv| exit_reciprocals(inv, inv_far, c),
        );
        self.inst.0[..self.rays.chunks * LANES].fill(u32::MAX);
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
        let (to, from) = (&mut self.rays, &from.rays);
        to.n = from.n;
        to.chunks = from.chunks;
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
                blend(mc, from.o[0].chunk(c), &[from.o[0].0[first]; LANES]),
                blend(mc, from.o[1].chunk(c), &[from.o[1].0[first]; LANES]),
                blend(mc, from.o[2].chunk(c), &[from.o[2].0[first]; LANES]),
            ];
            let d = [
                blend(mc, from.d[0].chunk(c), &[from.d[0].0[first]; LANES]),
                blend(mc, from.d[1].chunk(c), &[from.d[1].0[first]; LANES]),
                blend(mc, from.d[2].chunk(c), &[from.d[2].0[first]; LANES]),
            ];
            for a in 0..3 {
                let (oa, da) = (to.o[a].chunk_mut(c), to.d[a].chunk_mut(c));
                for l in 0..LANES {
                    let v = cols[0][a] * o[0][l] + cols[1][a] * o[1][l] + cols[2][a] * o[2][l];
                    oa[l] = v + t[a];
                    da[l] = cols[0][a] * d[0][l] + cols[1][a] * d[1][l] + cols[2][a] * d[2][l];
                }
            }
            *to.tnear.chunk_mut(c) = blend(mc, from.tnear.chunk(c), &[from.tnear.0[first]; LANES]);
            *to.tfar.chunk_mut(c) = blend(mc, from.tfar.chunk(c), &[f32::NEG_INFINITY; LANES]);
            let inv_far = &mut self.inv_far;
            to.constants_with(
                c,
                #[inline(always)]
                |inv| exit_reciprocals(inv, inv_far, c),
            );
            to.prim.chunk_mut(c).fill(u32::MAX);
            self.inst.chunk_mut(c).fill(u32::MAX);
        }
    }

    /// Ray `i` as a single ray (its current `tfar`).
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        self.rays.ray(i)
    }

    /// The mask of every ray in use.
    pub fn all(&self) -> Mask {
        self.rays.all()
    }
}

/// Chunk `c`'s padded exit reciprocals `inv_far` from its reciprocals `inv`.
#[inline(always)]
fn exit_reciprocals(inv: &[[f32; LANES]; 3], inv_far: &mut [Lanes<f32>; 3], c: usize) {
    for a in 0..3 {
        *inv_far[a].chunk_mut(c) = inv[a].map(|x| x * EXIT_PAD);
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
