//! The tree a restructure builds over its cut: a full SAH sweep (every split of the pieces
//! sorted by centroid, on each axis; MacDonald and Booth 1990), which a cut of a few
//! hundred pieces affords, with each piece weighed by what it costs a ray that enters it.
//!
//! A kept subtree weighs its leaf blocks, as the builder's SAH counts a node's triangles in
//! blocks of four; loose triangles (of broken leaves) count in blocks of four too, and up to
//! four of them share a leaf when no split of them pays, as the builder decides. Binning
//! instead of sweeping, or counting every piece alike, made worse trees (SAH cost against a
//! fresh build's) on spheres moving apart, where the cut is a dozen pieces (measured in
//! bcf1099).

use super::Piece;
use crate::build_binned::Bounds;
use crate::build_binned::leaf_ratio;
use crate::quality::{SahCosts, sah_ratio};

/// Most pieces a cut may have for the sweep (about `k log² k` work); larger cuts rebuild.
pub const MAX_PIECES: usize = 256;

/// A node of the top tree.
#[derive(Clone, Copy, Debug)]
pub(super) struct TopNode {
    pub bounds: Bounds,
    /// The build ratio: [`sah_ratio`] of an inner node's box and its children's, or a
    /// leaf's `SA(leaf) / (sum of SA(triangle))`.
    pub ratio: f32,
    pub kind: TopKind,
}

#[derive(Clone, Copy, Debug)]
pub(super) enum TopKind {
    /// Children's indices in [`Top::nodes`].
    Inner(u32, u32),
    /// `count` pieces from `first` in [`Top::order`]: one subtree, or up to four loose
    /// triangles.
    Leaf { first: u32, count: u32 },
}

/// The top tree: node 0 the root.
pub(super) struct Top {
    pub nodes: Vec<TopNode>,
    /// Piece indices in leaf order.
    pub order: Vec<u32>,
}

/// What the sweep needs of a piece.
#[derive(Clone, Copy, Debug)]
pub(super) struct Item {
    pub bounds: Bounds,
    /// Leaf blocks of a kept subtree; 0 for a loose triangle.
    pub blocks: u32,
    pub loose: bool,
}

impl Item {
    pub fn of(piece: &Piece, bounds: Bounds, blocks: u32) -> Self {
        Self {
            bounds,
            blocks,
            loose: matches!(piece, Piece::Triangle(_)),
        }
    }
}

/// Builds the top tree over `items` (at least one).
pub(super) fn build(items: &[Item], costs: SahCosts) -> Top {
    let mut top = Top {
        nodes: Vec::with_capacity(2 * items.len()),
        order: (0..items.len() as u32).collect(),
    };
    let mut order = std::mem::take(&mut top.order);
    let mut keys = Vec::with_capacity(items.len());
    node(items, &mut order, 0, costs, &mut top.nodes, &mut keys);
    top.order = order;
    top
}

/// Blocks of a side with `blocks` from subtrees and `loose` triangles.
#[inline]
fn weight(blocks: u32, loose: u32) -> f32 {
    (blocks + loose.div_ceil(4)) as f32
}

/// Builds the node over `ids` (pieces `first..` of the leaf order) and its subtree into
/// `nodes`; returns its index.
fn node(
    items: &[Item],
    ids: &mut [u32],
    first: u32,
    costs: SahCosts,
    nodes: &mut Vec<TopNode>,
    keys: &mut Vec<(f32, u32)>,
) -> u32 {
    let at = nodes.len() as u32;
    let bounds = union_of(items, ids);
    let area = bounds.to_aabb().half_area();
    let all_loose = ids.iter().all(|&i| items[i as usize].loose);
    let leaf = TopNode {
        bounds,
        ratio: leaf_ratio(area, ids.iter().map(|&i| items[i as usize].bounds)),
        kind: TopKind::Leaf {
            first,
            count: ids.len() as u32,
        },
    };
    if ids.len() == 1 {
        nodes.push(leaf);
        return at;
    }
    let may_be_leaf = all_loose && ids.len() <= 4;
    // The best split, unless these are loose triangles a leaf holds for less.
    let split = sweep(items, ids, keys).filter(|&(_, _, cost)| {
        !(may_be_leaf
            && costs.intersection * area <= costs.traversal * area + costs.intersection * cost)
    });
    let mid = match split {
        Some((axis, mid, _)) => {
            sort_on(items, ids, axis, keys);
            mid
        }
        None if may_be_leaf => {
            nodes.push(leaf);
            return at;
        }
        // No split found (every centroid the same): halves.
        None => ids.len() / 2,
    };
    let (l, r) = ids.split_at_mut(mid);
    let (lb, rb) = (union_of(items, l), union_of(items, r));
    nodes.push(leaf); // replaced below, once the children are known
    let left = node(items, l, first, costs, nodes, keys);
    let right = node(items, r, first + mid as u32, costs, nodes, keys);
    nodes[at as usize] = TopNode {
        bounds,
        ratio: sah_ratio(area, lb.to_aabb().half_area(), rb.to_aabb().half_area()),
        kind: TopKind::Inner(left, right),
    };
    at
}

fn union_of(items: &[Item], ids: &[u32]) -> Bounds {
    ids.iter()
        .fold(Bounds::EMPTY, |b, &i| b.union(items[i as usize].bounds))
}

/// Sorts `ids` by centroid on `axis` (ties by index, so the order is deterministic).
fn sort_on(items: &[Item], ids: &mut [u32], axis: usize, keys: &mut Vec<(f32, u32)>) {
    keys.clear();
    keys.extend(ids.iter().map(|&i| {
        let b = &items[i as usize].bounds;
        (b.min[axis] + b.max[axis], i)
    }));
    keys.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for (id, &(_, i)) in ids.iter_mut().zip(keys.iter()) {
        *id = i;
    }
}

/// The cheapest split over the three axes: `(axis, left count, A_L W_L + A_R W_R)`.
fn sweep(
    items: &[Item],
    ids: &mut [u32],
    keys: &mut Vec<(f32, u32)>,
) -> Option<(usize, usize, f32)> {
    let n = ids.len();
    let mut right = vec![(0.0f32, 0.0f32); n];
    let mut best: Option<(usize, usize, f32)> = None;
    for axis in 0..3 {
        sort_on(items, ids, axis, keys);
        if keys[0].0 == keys[n - 1].0 {
            continue;
        }
        let (mut b, mut blocks, mut loose) = (Bounds::EMPTY, 0u32, 0u32);
        for k in (1..n).rev() {
            let it = &items[ids[k] as usize];
            b = b.union(it.bounds);
            blocks += it.blocks;
            loose += u32::from(it.loose);
            right[k] = (b.to_aabb().half_area(), weight(blocks, loose));
        }
        let (mut b, mut blocks, mut loose) = (Bounds::EMPTY, 0u32, 0u32);
        for k in 1..n {
            let it = &items[ids[k - 1] as usize];
            b = b.union(it.bounds);
            blocks += it.blocks;
            loose += u32::from(it.loose);
            let cost = b.to_aabb().half_area() * weight(blocks, loose) + right[k].0 * right[k].1;
            if best.is_none_or(|(_, _, c)| cost < c) {
                best = Some((axis, k, cost));
            }
        }
    }
    best
}
