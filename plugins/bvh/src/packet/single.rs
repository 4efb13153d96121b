//! Batches of single rays (no packets) through the same run-time dispatch as the packet
//! kernels, so the single-ray traversal too is compiled for AVX-512 or AVX2 where the CPU has
//! them: what `--trace single` and the divergent fallback trace.

use kinetrace_engine::{Hit, Intersector, Ray, RayPacket, TraversalStats};

use kinetrace_engine::simd::{Isa, SimdTask, dispatch};

/// Rays as a slice or as a packet (each its own copy of the loops).
pub(crate) trait Rays: Copy {
    fn len(self) -> usize;
    /// Runs `f` on ray `i`.
    fn with<R>(self, i: usize, f: impl FnOnce(&Ray) -> R) -> R;
}

impl Rays for &[Ray] {
    #[inline(always)]
    fn len(self) -> usize {
        <[Ray]>::len(self)
    }

    /// PERF: by reference into the slice: a copy on the stack, read back by wider loads
    /// than the stores that made it, stalled store forwarding (measured in 2e913ab).
    #[inline(always)]
    fn with<R>(self, i: usize, f: impl FnOnce(&Ray) -> R) -> R {
        f(&self[i])
    }
}

impl Rays for &RayPacket {
    #[inline(always)]
    fn len(self) -> usize {
        RayPacket::len(self)
    }

    #[inline(always)]
    fn with<R>(self, i: usize, f: impl FnOnce(&Ray) -> R) -> R {
        f(&self.ray(i))
    }
}

/// Closest hits (`hits: Some`) or occlusion (`occluded: Some`) of each ray alone.
struct Each<'a, A: ?Sized, R> {
    accel: &'a A,
    rays: R,
    hits: Option<&'a mut [Option<Hit>]>,
    occluded: Option<&'a mut [bool]>,
    stats: &'a mut TraversalStats,
}

impl<A: Intersector + ?Sized, R: Rays> SimdTask for Each<'_, A, R> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        let n = self.rays.len();
        if let Some(hits) = self.hits {
            for (i, h) in hits[..n].iter_mut().enumerate() {
                *h = self.rays.with(
                    i,
                    #[inline(always)]
                    |r| self.accel.intersect(r, self.stats),
                );
            }
        }
        if let Some(occ) = self.occluded {
            for (i, o) in occ[..n].iter_mut().enumerate() {
                *o = self.rays.with(
                    i,
                    #[inline(always)]
                    |r| self.accel.occluded(r, self.stats),
                );
            }
        }
    }
}

/// [`Intersector::intersect`] for each ray (a slice or a packet's), compiled for the
/// dispatched level.
pub(crate) fn intersect_each<A: Intersector + ?Sized, R: Rays>(
    accel: &A,
    rays: R,
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays,
        hits: Some(hits),
        occluded: None,
        stats,
    });
}

/// [`Intersector::occluded`] for each ray (a slice or a packet's), compiled for the
/// dispatched level.
pub(crate) fn occluded_each<A: Intersector + ?Sized, R: Rays>(
    accel: &A,
    rays: R,
    occluded: &mut [bool],
    stats: &mut TraversalStats,
) {
    dispatch(Each {
        accel,
        rays,
        hits: None,
        occluded: Some(occluded),
        stats,
    });
}
