//! Batches of single rays (no packets) through the same run-time dispatch as the packet
//! kernels, so the single-ray traversal too is compiled for AVX-512 or AVX2 where the CPU has
//! them: what `--trace single` and the divergent fallback trace.

use kinetrace_engine::{Hit, Intersector, Ray, TraversalStats};

use super::simd::{Isa, SimdTask, dispatch};

/// Closest hits (`hits: Some`) or occlusion (`occluded: Some`) of each ray alone.
struct Each<'a, A: ?Sized> {
    accel: &'a A,
    rays: &'a [Ray],
    hits: Option<&'a mut [Option<Hit>]>,
    occluded: Option<&'a mut [bool]>,
    stats: &'a mut TraversalStats,
}

impl<A: Intersector + ?Sized> SimdTask for Each<'_, A> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        if let Some(hits) = self.hits {
            for (r, h) in self.rays.iter().zip(hits.iter_mut()) {
                *h = self.accel.intersect(r, self.stats);
            }
        }
        if let Some(occ) = self.occluded {
            for (r, o) in self.rays.iter().zip(occ.iter_mut()) {
                *o = self.accel.occluded(r, self.stats);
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
        rays,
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
        rays,
        hits: None,
        occluded: Some(occluded),
        stats,
    });
}
