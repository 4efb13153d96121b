//! kinetrace's kd-tree: the classic baseline the BVH and the uniform grid are measured
//! against. A SAH kd-tree over a world-space triangle soup, built in O(N log N) after Wald
//! and Havran 2006 ("On building fast kd-trees for ray tracing, and on doing that in
//! O(N log N)"): events sorted once, the exact SAH with an empty-space bonus swept per node,
//! straddling triangles clipped to each child ("perfect splits"), termination by the SAH and
//! a depth limit of `8 + 1.3 log2 N`. Two options after Hunt, Mark and Stoll 2006 ("Fast
//! kd-tree construction with an adaptive error-bounded heuristic"): the SAH sampled at a
//! fixed number of planes per axis ([`KdMode::Approximate`]), and a lazy build that makes a
//! subtree only when a ray first reaches it ([`KdSettings::lazy`]). The tree is rebuilt
//! when the geometry deforms; there is no refit.
//!
//! Rays walk it front to back with a stack (single rays, `traverse.rs`) or as packets of up
//! to 256 coherent rays (Wald 2004's packet kd-tree traversal, `packet/`), leaves tested 16
//! rays at a time. Every traversal uses the engine's watertight triangle test, so the hits
//! are those of the BVH and of [`kinetrace_engine::BruteForce`].
//!
//! One file per operation: `node.rs` (the 8-byte node), `settings.rs`, `sah.rs` (the cost
//! and the event sweep), `clip.rs` (perfect splits), `build/` (the driver, the exact and the
//! approximate builds), `traverse.rs`, `packet/`, `validate.rs` (structure checks, SAH cost,
//! build statistics); the core is ECS-free, and `plugin.rs` is its thin ECS side
//! ([`KdTreePlugin`]).
//!
//! ```
//! use glam::Vec3;
//! use kinetrace_kdtree::{KdSettings, KdTree};
//! use kinetrace_engine::{Intersector, Ray, TraversalStats};
//!
//! let tri = [Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
//! let kd = KdTree::build(&[tri], &KdSettings::default());
//! let hit = kd.intersect(&Ray::infinite(Vec3::new(0.0, 0.0, -2.0), Vec3::Z), &mut TraversalStats::default());
//! assert_eq!(hit.map(|h| (h.t, h.prim)), Some((2.0, 0)));
//! ```

mod build;
mod clip;
mod node;
mod packet;
mod plugin;
mod sah;
mod settings;
mod traverse;
mod validate;

#[cfg(test)]
mod tests;

use std::sync::OnceLock;

use glam::Vec3;
use kinetrace_engine::{
    Aabb, AccelStats, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle,
};
use rayon::prelude::*;

pub use build::approx::MAX_SAMPLES;
pub use kinetrace_engine::simd::{SimdLevel, detected_simd_level, set_simd_level, simd_level};
pub use node::KdNode;
pub use packet::MIN_PACKET;
pub use plugin::{KdBuilder, KdTreePlugin};
pub use settings::{KdMode, KdSettings};
pub use validate::KdBuildStats;

use build::{Built, Ctx, Pending, PrimRef, Strategy};

/// Deepest level any tree reaches (the depth limit is capped here).
pub const MAX_DEPTH: u32 = 64;

/// Inputs at least this large compute their triangle boxes in parallel.
const PARALLEL_PREP: usize = 16 * 1024;

/// Nodes, references and leaf-ordered triangles of a built (sub)tree.
#[derive(Clone, Debug, Default)]
pub(crate) struct Tree {
    /// Nodes, root first, depth-first.
    pub nodes: Vec<KdNode>,
    /// Triangle index of each reference.
    pub ids: Vec<u32>,
    /// The triangle of each reference, copied in leaf order.
    pub tris: Vec<Triangle>,
}

impl Tree {
    fn of(built: &Built, soup: &[Triangle]) -> Self {
        Self {
            nodes: built.nodes.clone(),
            ids: built.ids.clone(),
            tris: built.ids.iter().map(|&i| soup[i as usize]).collect(),
        }
    }
}

/// A subtree of the lazy build: its references until a ray reaches it, then its tree.
#[derive(Debug)]
pub(crate) struct LazySlot {
    /// What the build needs.
    pub pending: Pending,
    /// The subtree, built once by the first ray that reaches it.
    pub tree: OnceLock<Tree>,
}

/// A SAH kd-tree over a world-space triangle soup (`Hit::prim` indexes the soup).
///
/// Built with [`KdTree::build`]; traced through [`Intersector`] (single rays and packets),
/// from any number of threads at once (`&self`; a lazy subtree is built by the first thread
/// that reaches it, others wait for it).
#[derive(Debug)]
pub struct KdTree {
    pub(crate) main: Tree,
    pub(crate) slots: Vec<LazySlot>,
    /// The input soup (lazy builds and validation read it).
    pub(crate) soup: Vec<Triangle>,
    /// The root cell: the triangles' bounds, padded by a few ulps.
    pub(crate) cell: Aabb,
    bounds: Aabb,
    /// Largest coordinate magnitude plus the diagonal, for the traversal's `t` slack.
    pub(crate) scale: f32,
    settings: KdSettings,
    max_depth: u32,
}

impl KdTree {
    /// Builds a kd-tree over `tris` with `settings`. Triangles with a non-finite corner are
    /// left out (no ray hits them).
    ///
    /// # Performance
    ///
    /// O(N log N) with [`KdMode::Exact`]; subtrees of at least
    /// [`KdSettings::parallel_threshold`] references in parallel (rayon).
    pub fn build(tris: &[Triangle], settings: &KdSettings) -> Self {
        Self::build_with(tris, settings, None)
    }

    /// Builds with `strategy` instead of the settings' mode (the tests' median tree).
    pub(crate) fn build_with(
        tris: &[Triangle],
        settings: &KdSettings,
        strategy: Option<Strategy>,
    ) -> Self {
        let prep = |(i, t): (usize, &Triangle)| {
            t.iter().all(|p| p.is_finite()).then(|| PrimRef {
                id: i as u32,
                bounds: Aabb::from_points(*t),
            })
        };
        let refs: Vec<PrimRef> = if tris.len() >= PARALLEL_PREP {
            tris.par_iter().enumerate().filter_map(prep).collect()
        } else {
            tris.iter().enumerate().filter_map(prep).collect()
        };
        let bounds = refs.iter().fold(Aabb::EMPTY, |b, r| b.union(r.bounds));
        let scale = if bounds.is_empty() {
            1.0
        } else {
            bounds.min.abs().max(bounds.max.abs()).max_element() + bounds.diagonal()
        };
        let pad = Vec3::splat(4.0 * f32::EPSILON * scale);
        let cell = if bounds.is_empty() {
            bounds
        } else {
            Aabb::new(bounds.min - pad, bounds.max + pad)
        };
        let mut ctx = Ctx::new(tris, settings, refs.len());
        if let Some(s) = strategy {
            ctx.strategy = s;
        }
        let max_depth = ctx.max_depth;
        let built = if refs.is_empty() {
            Built::default()
        } else {
            build::build(refs, cell, 0, &ctx)
        };
        let main = Tree::of(&built, tris);
        let slots = built
            .pending
            .into_iter()
            .map(|pending| LazySlot {
                pending,
                tree: OnceLock::new(),
            })
            .collect();
        Self {
            main,
            slots,
            soup: tris.to_vec(),
            cell,
            bounds,
            scale,
            settings: *settings,
            max_depth,
        }
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &KdSettings {
        &self.settings
    }

    /// The eagerly built nodes (lazy subtrees are separate).
    pub fn nodes(&self) -> &[KdNode] {
        &self.main.nodes
    }

    /// Lazy subtrees: `(built, total)`.
    pub fn lazy_subtrees(&self) -> (usize, usize) {
        (
            self.slots.iter().filter(|s| s.tree.get().is_some()).count(),
            self.slots.len(),
        )
    }

    /// Builds every lazy subtree not built yet (in parallel), as if every one were reached.
    pub fn build_all(&self) {
        (0..self.slots.len()).into_par_iter().for_each(|s| {
            self.subtree(s);
        });
    }

    /// Lazy slot `slot`'s subtree, built on first use.
    #[inline]
    pub(crate) fn subtree(&self, slot: usize) -> &Tree {
        let s = &self.slots[slot];
        s.tree.get_or_init(|| self.build_slot(&s.pending))
    }

    /// The tree `tid` of a walk's stack entry (0 main, `k + 1` lazy slot `k`).
    #[inline(always)]
    pub(crate) fn view(&self, tid: u32) -> &Tree {
        if tid == 0 {
            &self.main
        } else {
            self.subtree(tid as usize - 1)
        }
    }

    #[cold]
    #[inline(never)]
    fn build_slot(&self, p: &Pending) -> Tree {
        let mut ctx = Ctx::new(&self.soup, &self.settings, self.soup.len());
        ctx.max_depth = self.max_depth;
        ctx.lazy_below = None;
        ctx.parallel_threshold = usize::MAX;
        let built = build::build(p.refs.clone(), p.cell, p.depth, &ctx);
        debug_assert!(built.pending.is_empty());
        Tree::of(&built, &self.soup)
    }
}

impl Intersector for KdTree {
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        stats.count_ray(|s| traverse::walk::<false>(self, ray, s))
    }

    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        stats.count_ray(|s| traverse::walk::<true>(self, ray, s).is_some())
    }

    fn intersect_packet(
        &self,
        rays: &RayPacket,
        hits: &mut [Option<Hit>],
        stats: &mut TraversalStats,
    ) {
        packet::closest(self, rays, hits, stats);
    }

    fn occluded_packet(&self, rays: &RayPacket, occluded: &mut [bool], stats: &mut TraversalStats) {
        packet::occluded(self, rays, occluded, stats);
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn stats(&self) -> AccelStats {
        let b = self.build_stats();
        AccelStats {
            nodes: b.inner_nodes + b.leaves,
            primitives: b.references,
            bytes: b.bytes,
            sah_cost: b.sah_cost,
        }
    }
}
