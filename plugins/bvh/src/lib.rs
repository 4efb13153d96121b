//! kinetrace's bounding volume hierarchy: a binned-SAH build (Wald 2007, "On fast
//! construction of SAH-based bounding volume hierarchies"), single-ray traversal with the
//! robust slab test of Ize 2013 ("Robust BVH ray traversal") and the watertight triangle test
//! of Woop, Benthin and Wald 2013, and the two-level structure of Wald, Benthin and Slusallek
//! 2003 ("Distributed interactive ray tracing of dynamic scenes"): one object-space [`Bvh`] per
//! mesh, a [`Tlas`] over the instances rebuilt when they move.
//!
//! Deforming geometry is followed as Lauterbach et al. 2006 ("RT-DEFORM: Interactive ray
//! tracing of dynamic scenes using BVHs") and Wald, Boulos and Shirley 2007 ("Ray tracing
//! deformable scenes using dynamic bounding volume hierarchies") do: the tree is refitted
//! bottom-up to the new positions ([`Bvh::refit`]), its quality is watched through the
//! build-time surface-area ratios ([`Bvh::degradation`]), and it is rebuilt when they have
//! drifted past a threshold ([`Bvh::update_indexed`], [`UpdateSettings`]).
//!
//! One file per operation: `node.rs` (the binary node), `build_binned.rs` (the build),
//! `settings.rs` (its settings and presets), `wide.rs` (the wide traversal copy) and
//! `tri4.rs` (its four-triangle leaf test), `traverse.rs` / `traverse_wide.rs` (the
//! single-ray walks), `packet/` (packets of rays, SIMD over rays, run-time instruction-set
//! dispatch: `walk.rs` the walk, `frustum.rs` its culling, `kernels.rs` the box tests and
//! the [`Tri4`] blocks' triangles on the engine's packet core, [`kinetrace_engine::lanes`],
//! `bvh.rs` an object's BVH, `single.rs` the rays a packet leaves alone),
//! `refit.rs`, `quality.rs` (the refit's quality monitor), `restructure/` (the rebuild that
//! keeps intact subtrees), `update.rs` (the per-object refit-or-rebuild choice), `top_level/`
//! (the top level over every object of every kind, in one place: `mod.rs` the [`Tlas`] and
//! its single-ray walk, `open.rs` opens instances into it, `packet.rs` its packet walk,
//! `system.rs` its rebuild and publication), `bake.rs` (which small objects are traced in
//! world space), `validate.rs`, and the systems: `plugin.rs` (shared meshes) and
//! `deforming.rs` (deforming objects). The core knows nothing of the
//! ECS (it takes slices and returns data); [`BvhPlugin`] keeps it up to date with the
//! `World`.
//!
//! ```
//! use glam::Vec3;
//! use kinetrace_bvh::{Bvh, BvhSettings};
//! use kinetrace_engine::{Intersector, Ray, TraversalStats};
//!
//! let tri = [Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
//! let bvh = Bvh::build(&[tri], &BvhSettings::default());
//! let hit = bvh.intersect(&Ray::infinite(Vec3::new(0.0, 0.0, -2.0), Vec3::Z), &mut TraversalStats::default());
//! assert_eq!(hit.map(|h| (h.t, h.prim)), Some((2.0, 0)));
//! ```

mod bake;
mod build_binned;
mod deforming;
mod masked;
mod node;
mod packet;
mod plugin;
mod quality;
mod refit;
mod restructure;
mod settings;
mod top_level;
mod traverse;
mod traverse_wide;
mod tri4;
mod update;
mod validate;
mod wide;

#[cfg(test)]
mod tests;

use glam::Vec3;
use kinetrace_engine::{Aabb, Triangle, TriangleMesh};
use rayon::prelude::*;

pub use bake::Baked;
pub use build_binned::{MAX_BINS, MAX_DEPTH};
pub use deforming::DeformingBlas;
pub use kinetrace_engine::simd::{SimdLevel, detected_simd_level, set_simd_level, simd_level};
pub use masked::MaskedBvh;
pub use node::{BvhNode, NodePair};
pub use packet::{MAX_PACKET, MIN_PACKET};
pub use plugin::{Blas, BlasCache, BvhPlugin, BvhSystems};
pub use restructure::{MAX_PIECES, MIN_PIECE_TRIANGLES, Restructured};
pub use settings::{BvhSettings, TriangleTest};
pub use top_level::{Custom, Instance, ObjectRef, Tlas, TopLevel, TopRef};
pub use tri4::Tri4;
pub use update::{
    DEFAULT_BAKE_MAX_TRIANGLES, DEFAULT_RESTRUCTURE_TOLERANCE, UpdateMode, UpdateOutcome,
    UpdateSettings,
};
pub use wide::{WIDTH, WideBvh, WideNode};

use build_binned::Bounds;
use quality::SahCosts;
use refit::RefitPlan;

/// Inputs at least this large compute their primitive boxes and reorder their triangles in
/// parallel.
const PARALLEL_PREP: usize = 16 * 1024;

/// A BVH over a triangle soup, in object space.
///
/// The built format is binary: nodes ([`BvhNode`]) stored depth-first, children after
/// parents, with node 1 as padding so that siblings share a cache line, and the triangles
/// copied in leaf order so that a leaf's triangles are contiguous; [`Bvh::prim_ids`] maps
/// each back to its input index, which is what [`kinetrace_engine::Hit::prim`] reports.
/// Rays are traced through a wide copy ([`WideBvh`], SIMD box tests over eight children, four
/// triangles per leaf block) derived from it; [`Bvh::intersect_binary`] walks the binary
/// tree itself, as the scalar reference.
///
/// A deforming object's tree follows its vertices with [`Bvh::refit`] (both formats keep
/// their topology and get new boxes), whose [`Bvh::degradation`] says when to build it again
/// ([`Bvh::update_indexed`] makes that choice).
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    pairs: Vec<NodePair>,
    sah_ratios: Vec<f32>,
    triangles: Vec<Triangle>,
    prim_ids: Vec<u32>,
    wide: WideBvh,
    bounds: Aabb,
    sah_cost: f32,
    costs: SahCosts,
    triangle_test: TriangleTest,
    /// The refit's precomputed schedule, made on the first refit (a BVH that is never
    /// refitted pays nothing for it).
    plan: Option<Box<RefitPlan>>,
    degradation: f32,
    refits: u32,
}

impl Bvh {
    /// Builds a BVH over `triangles` with binned SAH.
    ///
    /// # Performance
    ///
    /// Parallel (rayon) above [`BvhSettings::parallel_threshold`] primitives; no presort and
    /// no allocation per node.
    pub fn build(triangles: &[Triangle], settings: &BvhSettings) -> Self {
        Self::build_by(triangles.len(), |i| triangles[i], settings)
    }

    /// Builds a BVH over the triangles `indices` make of `positions` (`Hit::prim` indexes
    /// `indices`), without gathering them into a soup first: the build for posed vertices.
    ///
    /// # Panics
    ///
    /// When an index is out of range of `positions`.
    pub fn build_indexed(positions: &[Vec3], indices: &[[u32; 3]], settings: &BvhSettings) -> Self {
        Self::build_by(
            indices.len(),
            |i| indices[i].map(|k| positions[k as usize]),
            settings,
        )
    }

    /// Builds over the `n` triangles `tri(0..n)`.
    fn build_by(n: usize, tri: impl Fn(usize) -> Triangle + Sync, settings: &BvhSettings) -> Self {
        let large = n >= PARALLEL_PREP;
        let bounds_of = |i: usize| Bounds::of_points(&tri(i));
        let prims: Vec<Bounds> = if large {
            (0..n).into_par_iter().map(bounds_of).collect()
        } else {
            (0..n).map(bounds_of).collect()
        };
        let tree = build_binned::build(prims, settings, build_binned::LeafCost::Blocks);
        let reorder = |&i: &u32| tri(i as usize);
        let leaf_triangles: Vec<Triangle> = if large {
            tree.order.par_iter().map(reorder).collect()
        } else {
            tree.order.iter().map(reorder).collect()
        };
        // PERF: the wide copy reads the holey slots directly, so it is made while the
        // binary nodes are compacted, side by side as the two cost about the same (measured
        // in 0d3fb83).
        let compact = || tree.compact();
        let widen = || WideBvh::from_binary(&tree.slots, &leaf_triangles, &tree.order);
        let ((pairs, sah_ratios), wide) = if large {
            rayon::join(compact, widen)
        } else {
            (compact(), widen())
        };
        let mut bvh = Self {
            pairs,
            sah_ratios,
            triangles: leaf_triangles,
            prim_ids: tree.order,
            wide,
            bounds: Aabb::EMPTY,
            sah_cost: 0.0,
            costs: SahCosts::of(settings),
            triangle_test: settings.triangle_test,
            plan: None,
            degradation: 0.0,
            refits: 0,
        };
        if let Some(root) = bvh.nodes().first() {
            bvh.bounds = root.aabb();
        }
        bvh.sah_cost = quality::sah_cost(bvh.nodes(), bvh.costs);
        bvh
    }

    /// Builds a BVH over `mesh`'s triangles (`Hit::prim` indexes `mesh.indices`).
    pub fn build_mesh(mesh: &TriangleMesh, settings: &BvhSettings) -> Self {
        Self::build(&mesh.triangles(), settings)
    }

    /// The nodes in layout order (node 0 the root; empty for an empty mesh).
    #[inline]
    pub fn nodes(&self) -> &[BvhNode] {
        bytemuck::cast_slice(&self.pairs)
    }

    /// Per node, the build-time ratio `SA(node) / (SA(left) + SA(right))` of Lauterbach et
    /// al. 2006, for a refit's quality monitor; for a leaf, `SA(leaf) / (sum of
    /// SA(triangle))`, for [`Bvh::restructure`]; 0 for the padding node.
    pub fn sah_ratios(&self) -> &[f32] {
        &self.sah_ratios
    }

    /// The wide traversal format.
    pub fn wide(&self) -> &WideBvh {
        &self.wide
    }

    /// The triangles in leaf order.
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// For each triangle in leaf order, its index in the input.
    pub fn prim_ids(&self) -> &[u32] {
        &self.prim_ids
    }

    /// The box around all triangles (empty for an empty mesh).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when the BVH holds no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The leaf test this BVH was built for.
    pub fn triangle_test(&self) -> TriangleTest {
        self.triangle_test
    }

    /// SAH cost of the tree (as built, or as last refitted) with the build's costs: `sum(inner) C_t A(n) / A(root) +
    /// sum(leaves) C_i ceil(N / 4) A(n) / A(root)` (leaves are tested in blocks of four).
    pub fn sah_cost(&self) -> f32 {
        self.sah_cost
    }

    /// Depth of the deepest leaf (the root alone has depth 1; 0 when empty).
    pub fn depth(&self) -> usize {
        let nodes = self.nodes();
        if nodes.is_empty() {
            return 0;
        }
        let mut stack = vec![(0usize, 1usize)];
        let mut deepest = 0;
        while let Some((i, d)) = stack.pop() {
            deepest = deepest.max(d);
            let n = nodes[i];
            if !n.is_leaf() {
                stack.push((n.left_first as usize, d + 1));
                stack.push((n.left_first as usize + 1, d + 1));
            }
        }
        deepest
    }

    /// Bytes held by nodes, ratios, triangles and ids.
    pub fn bytes(&self) -> usize {
        self.pairs.len() * size_of::<NodePair>()
            + self.sah_ratios.len() * size_of::<f32>()
            + self.triangles.len() * size_of::<Triangle>()
            + self.prim_ids.len() * size_of::<u32>()
            + self.wide.nodes.len() * size_of::<WideNode>()
            + self.wide.blocks.len() * size_of::<Tri4>()
            + self.plan.as_ref().map_or(0, |p| p.bytes())
    }
}
