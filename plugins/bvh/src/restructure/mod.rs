//! A rebuild that keeps the refitted tree's intact subtrees: selective restructuring (Yoon,
//! Curtis and Manocha 2007, "Ray tracing dynamic scenes using selective restructuring";
//! the subtree reuse of Lauterbach et al. 2006 and Garanzha et al. 2011, "Fast
//! reconstruction of BVHs").
//!
//! When parts of an object move as rigid pieces relative to each other (32 marbles
//! bouncing in one mesh), a refit leaves each piece's subtree as good as it was built and
//! ruins only the nodes above them. A full rebuild redoes all of it. This pass instead:
//!
//! 1. marks every node whose whole subtree still fits its build: each inner node's ratio
//!    `SA(n) / (SA(left) + SA(right))` within `tolerance` (relative) of the build's (the
//!    quality monitor's measure, per node), and each leaf's `SA(leaf) / (sum of
//!    SA(triangle))` within five times `tolerance` of its build's (its triangles have not
//!    drifted apart; `cut.rs` says why leaves get more);
//! 2. takes the cut of the highest such subtrees; a leaf that failed gives up its
//!    triangles one by one;
//! 3. builds an SAH tree over the cut (`top.rs`) and hangs the kept subtrees under it, with
//!    their build-time ratios, so that their drift keeps counting until it passes
//!    `tolerance`.
//!
//! When the cut has more than [`MAX_PIECES`] pieces, or more than one per
//! [`MIN_PIECE_TRIANGLES`] triangles, too little would be kept for the restructure to pay
//! (explode.glb: every triangle flies its own way; fox.glb: 578 triangles, cheaper to build
//! again), and the caller rebuilds from scratch.
//!
//! PERF: on marbles.glb the cut holds one subtree per marble, so a frame that rebuilds
//! updates much faster, with the same hits and a tree about as good as a fresh build's; of
//! what is left, the wide conversion and the refit are the largest parts (measured in
//! bcf1099 and b6828df).

mod cut;
mod top;

use kinetrace_engine::Triangle;

use crate::build_binned::{Bounds, MAX_DEPTH};
use crate::node::{BvhNode, NodePair, PAD_NODE};
use crate::quality::{self, SahCosts};
use crate::refit::RefitPlan;
use crate::{Bvh, BvhSettings};
pub use top::MAX_PIECES;

/// A restructure needs a cut of at most one piece per this many triangles, or it rebuilds
/// from scratch: below that, a full build of the few triangles costs less than the
/// restructure, and traces alike (fox.glb's 578 triangles; measured in b655fb1).
pub const MIN_PIECE_TRIANGLES: usize = 16;
use top::{Item, Top, TopKind};

/// One element of the cut.
#[derive(Clone, Copy, Debug)]
enum Piece {
    /// A kept subtree, by its node index in the refitted tree.
    Subtree(u32),
    /// A triangle of a broken leaf, by its leaf-order index.
    Triangle(u32),
}

/// What [`Bvh::restructure`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Restructured {
    /// Subtrees kept.
    pub kept: u32,
    /// Triangles in the kept subtrees.
    pub kept_triangles: u32,
    /// Elements of the cut the new top was built over (kept subtrees and loose triangles).
    pub cut: u32,
}

impl Bvh {
    /// Rebuilds the refitted tree above its intact subtrees (see the module documentation);
    /// `None`, with the tree untouched, when the cut would have more than
    /// [`MAX_PIECES`] pieces, or more than one per [`MIN_PIECE_TRIANGLES`] triangles, or
    /// the result would be deeper than
    /// [`MAX_DEPTH`]: then a full build is the better rebuild.
    ///
    /// The tree's triangles must be the current ones (call it right after a refit).
    pub fn restructure(&mut self, tolerance: f32, settings: &BvhSettings) -> Option<Restructured> {
        let limit = MAX_PIECES.min(self.len() / MIN_PIECE_TRIANGLES);
        self.restructure_within(tolerance, settings, limit)
    }

    /// [`Bvh::restructure`] with a cut of at most `limit` pieces (tests use it to restructure
    /// trees too small for the policy).
    pub(crate) fn restructure_within(
        &mut self,
        tolerance: f32,
        settings: &BvhSettings,
        limit: usize,
    ) -> Option<Restructured> {
        if self.is_empty() {
            return None;
        }
        let nodes = self.nodes();
        let (intact, leaves) =
            cut::intact_subtrees(nodes, self.sah_ratios(), self.triangles(), tolerance);
        let cut = cut::cut(nodes, &intact, limit)?;
        let loose = cut
            .iter()
            .filter(|p| matches!(p, Piece::Triangle(_)))
            .count();
        let stats = Restructured {
            kept: (cut.len() - loose) as u32,
            kept_triangles: (self.len() - loose) as u32,
            cut: cut.len() as u32,
        };
        if cut.len() == 1 {
            // The whole tree still fits its build: nothing to rebuild.
            return Some(stats);
        }
        let items: Vec<Item> = cut
            .iter()
            .map(|p| match *p {
                Piece::Subtree(i) => {
                    Item::of(p, Bounds::of_node(&nodes[i as usize]), leaves[i as usize])
                }
                Piece::Triangle(t) => {
                    Item::of(p, Bounds::of_points(&self.triangles()[t as usize]), 0)
                }
            })
            .collect();
        let top = top::build(&items, SahCosts::of(settings));
        let tree = self.assemble(&top, &cut)?;
        self.install(tree);
        Some(stats)
    }

    /// The new tree in its final depth-first layout: the top's nodes with each of its
    /// leaves replaced by the piece it holds; `None` when it would be deeper than
    /// [`MAX_DEPTH`].
    fn assemble(&self, top: &Top, cut: &[Piece]) -> Option<Assembled> {
        let old = self.nodes();
        let old_ratios = self.sah_ratios();
        // Every tree over these triangles has about as many nodes as this one.
        let mut out = Assembled {
            pairs: Vec::with_capacity(old.len() / 2 + top.nodes.len()),
            ratios: Vec::with_capacity(old.len() + 2 * top.nodes.len()),
            triangles: Vec::with_capacity(self.len()),
            prim_ids: Vec::with_capacity(self.len()),
        };
        out.pairs.push(NodePair([BvhNode::default(), PAD_NODE]));
        out.ratios.extend([0.0, 0.0]);
        // (source, new index, depth); the right child is pushed first so that the left
        // subtree is laid out first, as `build_binned::compact` does.
        let mut stack = Vec::with_capacity(2 * MAX_DEPTH);
        stack.push((Source::Top(0), 0u32, 1usize));
        while let Some((src, at, depth)) = stack.pop() {
            if depth > MAX_DEPTH {
                return None;
            }
            let (node, ratio, children) = match src {
                Source::Top(k) => {
                    let n = &top.nodes[k as usize];
                    match n.kind {
                        TopKind::Inner(l, r) => (
                            BvhNode::inner(n.bounds.to_aabb(), 0),
                            n.ratio,
                            Some((Source::Top(l), Source::Top(r))),
                        ),
                        TopKind::Leaf { first, count } => {
                            let pieces = &top.order[first as usize..(first + count) as usize];
                            if let [one] = pieces
                                && let Piece::Subtree(i) = cut[*one as usize]
                            {
                                stack.push((Source::Old(i), at, depth));
                                continue;
                            }
                            // Loose triangles.
                            let start = out.triangles.len() as u32;
                            for &p in pieces {
                                let Piece::Triangle(t) = cut[p as usize] else {
                                    unreachable!("a leaf of several pieces holds triangles only")
                                };
                                out.triangles.push(self.triangles()[t as usize]);
                                out.prim_ids.push(self.prim_ids()[t as usize]);
                            }
                            let leaf = BvhNode::leaf(n.bounds.to_aabb(), start, count);
                            (leaf, n.ratio, None)
                        }
                    }
                }
                Source::Old(i) => {
                    let n = old[i as usize];
                    if n.is_leaf() {
                        let first = out.triangles.len() as u32;
                        for t in n.prim_range() {
                            out.triangles.push(self.triangles()[t]);
                            out.prim_ids.push(self.prim_ids()[t]);
                        }
                        let ratio = old_ratios[i as usize];
                        (BvhNode::leaf(n.aabb(), first, n.prim_count), ratio, None)
                    } else {
                        let l = n.left_first;
                        (
                            n,
                            old_ratios[i as usize],
                            Some((Source::Old(l), Source::Old(l + 1))),
                        )
                    }
                }
            };
            out.ratios[at as usize] = ratio;
            out.pairs[at as usize / 2].0[at as usize % 2] = match children {
                None => node,
                Some((l, r)) => {
                    let pair = 2 * out.pairs.len() as u32;
                    out.pairs.push(NodePair::default());
                    out.ratios.extend([0.0; 2]);
                    stack.push((r, pair + 1, depth + 1));
                    stack.push((l, pair, depth + 1));
                    BvhNode::inner(node.aabb(), pair)
                }
            };
        }
        debug_assert_eq!(out.triangles.len(), self.len());
        Some(out)
    }

    /// Takes `tree` as this BVH's nodes, triangles and wide copy.
    fn install(&mut self, tree: Assembled) {
        let pairs = tree.pairs;
        let nodes: &[BvhNode] = bytemuck::cast_slice(&pairs);
        // The refit that follows every restructure needs the wide sources, so the plan
        // is made with the conversion rather than by converting again on that refit.
        let (wide, plan) = RefitPlan::with_wide(nodes, &tree.triangles, &tree.prim_ids);
        self.wide = wide;
        self.bounds = nodes[0].aabb();
        let m = quality::measure(nodes, &tree.ratios, self.costs);
        self.degradation = m.degradation;
        self.sah_cost = m.sah_cost;
        self.pairs = pairs;
        self.sah_ratios = tree.ratios;
        self.triangles = tree.triangles;
        self.prim_ids = tree.prim_ids;
        self.plan = Some(Box::new(plan));
    }
}

/// Where a node of the new tree comes from.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// Node `k` of the top tree.
    Top(u32),
    /// Node `i` of the refitted tree.
    Old(u32),
}

/// The new tree's arrays before they are installed.
struct Assembled {
    pairs: Vec<NodePair>,
    ratios: Vec<f32>,
    triangles: Vec<Triangle>,
    prim_ids: Vec<u32>,
}
