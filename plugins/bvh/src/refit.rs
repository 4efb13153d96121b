//! Bottom-up refit of a built [`Bvh`] to new positions of the same triangles (Lauterbach et
//! al. 2006, "RT-DEFORM: Interactive ray tracing of dynamic scenes using BVHs"; Wald, Boulos
//! and Shirley 2007, "Ray tracing deformable scenes using dynamic bounding volume
//! hierarchies"): the topology is kept, the leaf-order triangle copy is refilled, every leaf
//! box is recomputed from its triangles and every inner box is the union of its children's.
//!
//! Because nodes are stored depth-first with children after parents, the inner boxes come
//! out of one reverse sweep over the node array (tinybvh `BVH::Refit`, obvhs `refit_all`).
//! The descendants of a node also form one contiguous range of that array, so a large tree
//! is cut into disjoint subtrees that are swept in parallel (`rayon::join` over
//! `split_at_mut` halves), and then the few nodes above them are swept in order. The wide
//! traversal copy keeps its topology too: each of its child slots copies the box of the
//! binary node it was made from, and each leaf block is refilled from the new positions.
//!
//! Where the cuts fall, and which binary node fills which wide slot, is worked out once,
//! on a tree's first refit ([`RefitPlan`]), so that later refits of the same tree allocate
//! nothing. After every refit the quality monitor ([`crate::quality`]) measures the tree.
//!
//! PERF: the wide copy is refitted in place (boxes copied from the binary nodes, blocks
//! refilled), which costs less than converting it again from the refitted binary nodes, so
//! it is converted only once, for the plan, and a tree's first refit is its slowest
//! (measured in 946645f).

use core::ops::Range;

use glam::Vec3;
use kinetrace_engine::Triangle;
use rayon::prelude::*;

use crate::Bvh;
use crate::build_binned::Bounds;
use crate::node::BvhNode;
use crate::quality;
use crate::wide::{WIDTH, WideBvh};

/// Trees over at least this many triangles are refitted in parallel. PERF: dragon's 100 k
/// triangles gained; bunny's 29 k and marbles' 10 k did not, and the plugin already updates
/// several objects side by side (measured in 946645f).
const PARALLEL_REFIT: usize = 32 * 1024;

/// A subtree with fewer descendants than this is not cut further.
const MIN_CHUNK_NODES: usize = 2048;

/// How a tree is refitted, worked out on its first refit: the disjoint subtrees swept in
/// parallel, the nodes above them, and the source of every wide child slot.
#[derive(Clone, Debug, Default)]
pub(crate) struct RefitPlan {
    /// Descendant ranges of the cut nodes, ascending and disjoint.
    chunks: Vec<Range<u32>>,
    /// Every node outside the chunks (the cut nodes, their ancestors and the leaves hanging
    /// off those), in descending order so that children come before parents.
    top: Vec<u32>,
    /// Per wide node, the binary node behind each child slot.
    wide_src: Vec<[u32; WIDTH]>,
    /// Per leaf block, the leaf-order slot of its first triangle.
    block_first: Vec<u32>,
    parallel: bool,
}

impl RefitPlan {
    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.chunks.len() * size_of::<Range<u32>>()
            + self.top.len() * size_of::<u32>()
            + self.wide_src.len() * size_of::<[u32; WIDTH]>()
            + self.block_first.len() * size_of::<u32>()
    }
}

impl Bvh {
    /// Refits the tree to `triangles`, the same triangles in the same (input) order at new
    /// positions, and returns the new [`Bvh::degradation`].
    ///
    /// The topology is kept, so hits stay exact (every box still bounds its triangles) but
    /// the tree may trace more slowly the further the triangles have moved from where they
    /// were built; [`Bvh::update_indexed`] decides when to rebuild instead.
    ///
    /// ```
    /// use glam::Vec3;
    /// use kinetrace_bvh::{Bvh, BvhSettings};
    ///
    /// let tri = |x: f32| [Vec3::new(x, 0.0, 0.0), Vec3::new(x + 1.0, 0.0, 0.0), Vec3::new(x, 1.0, 0.0)];
    /// let mut bvh = Bvh::build(&[tri(0.0), tri(2.0)], &BvhSettings::default());
    /// assert_eq!(bvh.refit(&[tri(0.0), tri(2.0)]), 0.0, "unchanged: not degraded");
    /// bvh.refit(&[tri(5.0), tri(-3.0)]);
    /// assert_eq!(bvh.bounds().min.x, -3.0);
    /// bvh.validate().unwrap();
    /// ```
    ///
    /// # Performance
    ///
    /// O(n), allocation-free after the first refit of a tree, parallel from 32 Ki
    /// triangles.
    ///
    /// # Panics
    ///
    /// When `triangles.len()` differs from [`Bvh::len`].
    pub fn refit(&mut self, triangles: &[Triangle]) -> f32 {
        assert_eq!(
            triangles.len(),
            self.len(),
            "refit needs the same triangles"
        );
        self.refit_by(|i| triangles[i])
    }

    /// [`Bvh::refit`] to the triangles `indices` make of `positions` (as
    /// [`Bvh::build_indexed`] takes them), without gathering them into a soup first.
    ///
    /// # Panics
    ///
    /// When `indices.len()` differs from [`Bvh::len`], or an index is out of range.
    pub fn refit_indexed(&mut self, positions: &[Vec3], indices: &[[u32; 3]]) -> f32 {
        assert_eq!(indices.len(), self.len(), "refit needs the same triangles");
        self.refit_by(|i| indices[i].map(|k| positions[k as usize]))
    }

    /// How far the tree has drifted from its build, as the quality monitor measured it
    /// after the last refit (0 after a build; after a restructure, what its kept subtrees
    /// had drifted): the mean over inner nodes, weighted by their
    /// surface area, of the relative change of `SA(node) / (SA(left) + SA(right))` since the
    /// build. See `quality.rs` for the formula and why.
    pub fn degradation(&self) -> f32 {
        self.degradation
    }

    /// Refits since the tree was built.
    pub fn refits(&self) -> u32 {
        self.refits
    }

    fn refit_by(&mut self, tri: impl Fn(usize) -> Triangle + Sync) -> f32 {
        let degradation = self.refit_binary_by(tri);
        self.refit_wide();
        degradation
    }

    /// The first half of a refit: the leaf-order triangles, the binary nodes and the
    /// quality measure, leaving the wide copy stale. [`Bvh::refit_wide`] finishes the
    /// refit; a rebuild or a restructure, which make the wide copy anew, may take its
    /// place.
    pub(crate) fn refit_binary_by(&mut self, tri: impl Fn(usize) -> Triangle + Sync) -> f32 {
        self.refits = self.refits.saturating_add(1);
        if self.is_empty() {
            return 0.0;
        }
        let plan = match self.plan.take() {
            Some(plan) => plan,
            None => Box::new(self.plan_refit()),
        };
        gather(&mut self.triangles, &self.prim_ids, &tri, plan.parallel);
        refit_nodes(
            bytemuck::cast_slice_mut(&mut self.pairs),
            &self.triangles,
            &plan,
        );
        let nodes: &[BvhNode] = bytemuck::cast_slice(&self.pairs);
        self.bounds = nodes[0].aabb();
        let m = quality::measure(nodes, &self.sah_ratios, self.costs);
        self.degradation = m.degradation;
        self.sah_cost = m.sah_cost;
        self.plan = Some(plan);
        self.degradation
    }

    /// The second half of a refit: the wide copy's boxes and leaf blocks from the
    /// refitted binary nodes and triangles.
    pub(crate) fn refit_wide(&mut self) {
        let Some(plan) = self.plan.as_deref() else {
            return;
        };
        let par = plan.parallel;
        let nodes: &[BvhNode] = bytemuck::cast_slice(&self.pairs);
        self.wide.refit_boxes(nodes, &plan.wide_src, par);
        self.wide
            .refit_blocks(&self.triangles, &plan.block_first, par);
    }

    /// Works out the cuts and the wide sources. The wide copy is converted again from
    /// the compacted nodes, to learn which binary node fills each of its slots (it was made
    /// from the build's holey slot array, whose indices are gone). PERF: this costs about
    /// one conversion, once per tree; recording the sources at every build instead would
    /// charge every static mesh for it (measured in 946645f).
    fn plan_refit(&mut self) -> RefitPlan {
        let nodes: &[BvhNode] = bytemuck::cast_slice(&self.pairs);
        let (wide, plan) = RefitPlan::with_wide(nodes, &self.triangles, &self.prim_ids);
        self.wide = wide;
        plan
    }
}

impl RefitPlan {
    /// The wide copy of the compacted `nodes` over the leaf-order `tris` (input indices
    /// `prim_ids`), and the plan to refit both.
    pub(crate) fn with_wide(
        nodes: &[BvhNode],
        tris: &[Triangle],
        prim_ids: &[u32],
    ) -> (WideBvh, Self) {
        let parallel = tris.len() >= PARALLEL_REFIT;
        let (chunks, top) = schedule(nodes, parallel);
        let (wide, wide_src) = WideBvh::from_binary_with_sources(nodes, tris, prim_ids);
        let block_first = wide.block_firsts(nodes, &wide_src);
        let plan = RefitPlan {
            chunks,
            top,
            wide_src,
            block_first,
            parallel,
        };
        (wide, plan)
    }
}

/// Refills the leaf-order triangle copy from `tri(input index)`.
fn gather(
    tris: &mut [Triangle],
    ids: &[u32],
    tri: &(impl Fn(usize) -> Triangle + Sync),
    parallel: bool,
) {
    let set = |(t, &id): (&mut Triangle, &u32)| *t = tri(id as usize);
    if parallel {
        tris.par_iter_mut()
            .zip(ids.par_iter())
            .with_min_len(4096)
            .for_each(set);
    } else {
        tris.iter_mut().zip(ids).for_each(set);
    }
}

/// Recomputes every node box: the chunks (in parallel), then the nodes above them.
fn refit_nodes(nodes: &mut [BvhNode], tris: &[Triangle], plan: &RefitPlan) {
    refit_chunks(nodes, 0, tris, &plan.chunks);
    for &i in &plan.top {
        refit_node(nodes, i as usize, 0, tris);
    }
}

/// Sweeps `chunks` (ascending, disjoint, inside `nodes`, whose first node has index `base`),
/// halving the list with `rayon::join`.
fn refit_chunks(nodes: &mut [BvhNode], base: usize, tris: &[Triangle], chunks: &[Range<u32>]) {
    match chunks {
        [] => {}
        [one] => {
            let (start, end) = (one.start as usize, one.end as usize);
            let part = &mut nodes[start - base..end - base];
            for j in (0..part.len()).rev() {
                refit_node(part, j, start, tris);
            }
        }
        _ => {
            let mid = chunks.len() / 2;
            let split = chunks[mid].start as usize - base;
            let (lo, hi) = nodes.split_at_mut(split);
            rayon::join(
                || refit_chunks(lo, base, tris, &chunks[..mid]),
                || refit_chunks(hi, base + split, tris, &chunks[mid..]),
            );
        }
    }
}

/// Node `j` of `nodes` (whose first node has index `base`): a leaf gets the box of its
/// triangles, an inner node the union of its children's boxes (already refitted).
#[inline(always)]
fn refit_node(nodes: &mut [BvhNode], j: usize, base: usize, tris: &[Triangle]) {
    let n = nodes[j];
    let b = if n.is_leaf() {
        // The build's primitive boxes, so that unchanged positions give the same boxes.
        tris[n.prim_range()]
            .iter()
            .fold(Bounds::EMPTY, |b, t| b.union(Bounds::of_points(t)))
    } else {
        let c = n.left_first as usize - base;
        Bounds::of_node(&nodes[c]).union(Bounds::of_node(&nodes[c + 1]))
    };
    nodes[j].min = b.min.into();
    nodes[j].max = b.max.into();
}

/// The cuts: starting from the root, the subtree with the most descendants is replaced by
/// its children until there are four per thread or none is worth cutting (a sequential
/// plan cuts only the root). Returns the chunks and the top nodes (see [`RefitPlan`]).
fn schedule(nodes: &[BvhNode], parallel: bool) -> (Vec<Range<u32>>, Vec<u32>) {
    if nodes[0].is_leaf() {
        return (Vec::new(), vec![0]);
    }
    let target = if parallel {
        4 * rayon::current_num_threads()
    } else {
        1
    };
    let mut cut: Vec<(u32, Range<u32>)> = vec![(0, descendants(nodes, 0))];
    let mut top = Vec::new();
    while cut.len() < target {
        let Some(k) = (0..cut.len()).max_by_key(|&k| cut[k].1.len()) else {
            break;
        };
        if cut[k].1.len() < MIN_CHUNK_NODES {
            break;
        }
        let (f, _) = cut.swap_remove(k);
        top.push(f);
        let l = nodes[f as usize].left_first;
        for c in [l, l + 1] {
            if nodes[c as usize].is_leaf() {
                top.push(c);
            } else {
                cut.push((c, descendants(nodes, c as usize)));
            }
        }
    }
    let mut chunks: Vec<Range<u32>> = cut.iter().map(|(_, r)| r.clone()).collect();
    chunks.sort_unstable_by_key(|r| r.start);
    top.extend(cut.iter().map(|&(f, _)| f));
    top.sort_unstable_by(|a, b| b.cmp(a));
    (chunks, top)
}

/// The index range of inner node `f`'s descendants: its child pair, the left child's
/// descendants, then the right child's (the depth-first layout `validate` checks), so it
/// ends where the descendants of its last inner child end.
fn descendants(nodes: &[BvhNode], f: usize) -> Range<u32> {
    let start = nodes[f].left_first;
    let mut x = f;
    loop {
        let l = nodes[x].left_first as usize;
        if !nodes[l + 1].is_leaf() {
            x = l + 1;
        } else if !nodes[l].is_leaf() {
            x = l;
        } else {
            return start..l as u32 + 2;
        }
    }
}
