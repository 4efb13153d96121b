//! Which parts of a refitted tree a restructure keeps (the module documentation, steps 1
//! and 2): the intact subtrees, and the cut through the highest of them.

use kinetrace_engine::Triangle;

use super::Piece;
use crate::build_binned::{Bounds, leaf_ratio};
use crate::node::BvhNode;
use crate::quality::sah_ratio;

/// A leaf's ratio may drift this many times `tolerance`: the boxes of small triangles
/// change with every turn (a triangle in an axis plane has a flat box), while triangles
/// flying apart grow their leaf's box many times over.
const LEAF_TOLERANCE: f32 = 5.0;

/// Per node, whether its whole subtree still fits its build, and how many leaves it has:
/// one reverse sweep, children before parents.
pub(super) fn intact_subtrees(
    nodes: &[BvhNode],
    ratios: &[f32],
    tris: &[Triangle],
    tolerance: f32,
) -> (Vec<bool>, Vec<u32>) {
    let mut intact = vec![false; nodes.len()];
    let mut leaves = vec![0u32; nodes.len()];
    // Each node's half area, worked out once (children come after their parent, so the
    // reverse sweep has them before it needs them).
    let mut areas = vec![0.0f32; nodes.len()];
    for i in (0..nodes.len()).rev() {
        if i == 1 {
            continue;
        }
        let n = &nodes[i];
        let r0 = ratios[i];
        let area = n.aabb().half_area();
        areas[i] = area;
        if n.is_leaf() {
            let tris = &tris[n.prim_range()];
            leaves[i] = 1;
            intact[i] = tris.len() == 1 || {
                // The builder's primitive boxes, summed in leaf order, as at the build: an
                // unchanged leaf measures exactly as it was built.
                let r = leaf_ratio(area, tris.iter().map(|t| Bounds::of_points(t)));
                (r - r0).abs() <= LEAF_TOLERANCE * tolerance * r0
            };
        } else {
            let l = n.left_first as usize;
            leaves[i] = leaves[l] + leaves[l + 1];
            intact[i] = intact[l] && intact[l + 1] && {
                let r = sah_ratio(area, areas[l], areas[l + 1]);
                (r - r0).abs() <= tolerance * r0
            };
        }
    }
    (intact, leaves)
}

/// The highest intact subtrees, left to right; the triangles of leaves that are not intact.
/// Stops (returning `None`) once the cut holds more than `limit` pieces.
pub(super) fn cut(nodes: &[BvhNode], intact: &[bool], limit: usize) -> Option<Vec<Piece>> {
    let mut out = Vec::new();
    let mut stack = vec![0usize];
    while let Some(i) = stack.pop() {
        let n = &nodes[i];
        if intact[i] {
            out.push(Piece::Subtree(i as u32));
        } else if n.is_leaf() {
            out.extend(n.prim_range().map(|t| Piece::Triangle(t as u32)));
        } else {
            stack.push(n.left_first as usize + 1);
            stack.push(n.left_first as usize);
        }
        if out.len() > limit {
            return None;
        }
    }
    Some(out)
}
