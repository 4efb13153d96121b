//! [`Intersector`] for [`Grid`]: single rays by 3D-DDA, packets by coherent grid traversal.

use kinetrace_engine::{Aabb, AccelStats, Hit, Intersector, Ray, RayPacket, TraversalStats};

use crate::cgt::walk::trace_packet;
use crate::dda::walk;
use crate::grid::Grid;
use crate::mailbox::with_mailbox;

impl Grid {
    /// One ray's closest hit (`ANY`: any hit) with this thread's mailbox.
    #[inline]
    fn single<const ANY: bool>(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        if self.settings.mailbox {
            with_mailbox(|mb| walk::<ANY>(self, ray, Some(mb), stats))
        } else {
            walk::<ANY>(self, ray, None, stats)
        }
    }
}

impl Intersector for Grid {
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        self.single::<false>(ray, stats)
    }

    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        self.single::<true>(ray, stats).is_some()
    }

    fn intersect_packet(
        &self,
        rays: &RayPacket,
        hits: &mut [Option<Hit>],
        stats: &mut TraversalStats,
    ) {
        trace_packet::<false>(self, rays, stats, |i, h| hits[i] = h);
    }

    fn occluded_packet(&self, rays: &RayPacket, occluded: &mut [bool], stats: &mut TraversalStats) {
        trace_packet::<true>(self, rays, stats, |i, h| occluded[i] = h.is_some());
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn stats(&self) -> AccelStats {
        AccelStats {
            nodes: self.space.cells(),
            primitives: self.refs.len(),
            bytes: self.cell_start.len() * 4
                + self.refs.len() * 4
                + self.triangles.len() * size_of::<kinetrace_engine::Triangle>()
                + self.macros.bytes(),
            sah_cost: 0.0,
        }
    }
}
