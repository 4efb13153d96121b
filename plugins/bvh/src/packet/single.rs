//! Batches of single rays (no packets) through the same run-time dispatch as the packet
//! kernels, so the single-ray traversal too is compiled for AVX-512 or AVX2 where the CPU has
//! them: what `--trace single` and the divergent fallback trace.

use kinetrace_engine::{Hit, Intersector, Ray, RayPacket, TraversalStats};

use kinetrace_engine::simd::{Isa, SimdTask, dispatch};

/// Rays as a slice or as a packet.
#[derive(Clone, Copy)]
enum Rays<'a> {
    Slice(&'a [Ray]),
    Packet(&'a RayPacket),
}

impl Rays<'_> {
    #[inline(always)]
    fn len(self) -> usize {
        match self {
            Rays::Slice(r) => r.len(),
            Rays::Packet(p) => p.len(),
        }
    }

    #[inline(always)]
    fn get(self, i: usize) -> Ray {
        match self {
            Rays::Slice(r) => r[i],
            Rays::Packet(p) => p.ray(i),
        }
    }
}

/// Closest hits (`hits: Some`) or occlusion (`occluded: Some`) of each ray alone.
struct Each<'a, A: ?Sized> {
    accel: &'a A,
    rays: Rays<'a>,
    hits: Option<&'a mut [Option<Hit>]>,
    occluded: Option<&'a mut [bool]>,
    stats: &'a mut TraversalStats,
}

impl<A: Intersector + ?Sized> SimdTask for Each<'_, A> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        let n = self.rays.len();
        if let Some(hits) = self.hits {
            for (i, h) in hits[..n].iter_mut().enumerate() {
                *h = self.accel.intersect(&self.rays.get(i), self.stats);
            }
        }
        if let Some(occ) = self.occluded {
            for (i, o) in occ[..n].iter_mut().enumerate() {
                *o = self.accel.occluded(&self.rays.get(i), self.stats);
            }
        }
    }
}

/// [`Intersector::intersect`] for each ray, compiled for the dispatched level.
pub(crate) fn intersect_each<A: Intersector + ?Sized>(
    accel: &A,
    rays: &[Ray],
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays: Rays::Slice(rays),
        hits: Some(hits),
        occluded: None,
        stats,
    });
}

/// [`Intersector::occluded`] for each ray, compiled for the dispatched level.
pub(crate) fn occluded_each<A: Intersector + ?Sized>(
    accel: &A,
    rays: &[Ray],
    occluded: &mut [bool],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays: Rays::Slice(rays),
        hits: None,
        occluded: Some(occluded),
        stats,
    });
}

/// [`intersect_each`] on the rays of a packet.
pub(crate) fn intersect_packet<A: Intersector + ?Sized>(
    accel: &A,
    rays: &RayPacket,
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays: Rays::Packet(rays),
        hits: Some(hits),
        occluded: None,
        stats,
    });
}

/// [`occluded_each`] on the rays of a packet.
pub(crate) fn occluded_packet<A: Intersector + ?Sized>(
    accel: &A,
    rays: &RayPacket,
    occluded: &mut [bool],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays: Rays::Packet(rays),
        hits: None,
        occluded: Some(occluded),
        stats,
    });
}
