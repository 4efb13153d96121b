//! An alpha-masked object: its BVH walked one ray at a time, each candidate hit kept only
//! where the mask is opaque, so that primary and shadow rays pass through the holes.
//!
//! Packets of rays are traced as their single rays (the trait's defaults), so a masked
//! object's hits are the same in both trace modes by construction; the top level hands such
//! an object its rays as it does any other kind's. Objects without a masked material never
//! come here and pay nothing for masks.

use std::sync::Arc;

use kinetrace_engine::{Aabb, AccelStats, AlphaMask, Hit, Intersector, Ray, TraversalStats};

use crate::Bvh;

/// A BVH whose hits are filtered by an [`AlphaMask`].
#[derive(Debug, Clone)]
pub struct MaskedBvh {
    /// The object's BVH, shared with its [`crate::Blas`].
    pub bvh: Arc<Bvh>,
    /// Where the mesh has holes.
    pub mask: Arc<AlphaMask>,
}

impl Intersector for MaskedBvh {
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        self.bvh
            .intersect_where(ray, |prim, u, v| self.mask.is_opaque(prim, u, v), stats)
    }

    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        self.bvh
            .occluded_where(ray, |prim, u, v| self.mask.is_opaque(prim, u, v), stats)
    }

    fn bounds(&self) -> Aabb {
        Intersector::bounds(&*self.bvh)
    }

    fn stats(&self) -> AccelStats {
        Intersector::stats(&*self.bvh)
    }
}
