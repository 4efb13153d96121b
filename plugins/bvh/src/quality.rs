//! The refit's quality monitor (Lauterbach et al. 2006, "RT-DEFORM: Interactive ray tracing
//! of dynamic scenes using BVHs", §4.2): at build time every inner node stores
//!
//! ```text
//! r0(n) = SA(n) / (SA(left(n)) + SA(right(n)))
//! ```
//!
//! ([`Bvh::sah_ratios`]). A refit keeps the topology and only grows or shrinks the boxes, so
//! the same ratio `r(n)`, measured on the refitted boxes, tells how far each split has moved
//! from what the SAH chose. The object's **degradation** is the area-weighted mean relative
//! change
//!
//! ```text
//!               sum over inner nodes n of  SA(n) * |r(n) - r0(n)| / r0(n)
//! degradation = ----------------------------------------------------------
//!               sum over inner nodes n of  SA(n)
//! ```
//!
//! with `SA(n)` the refitted node's surface area (0 when the tree has no inner node or all
//! its boxes are flat). It is exactly 0 right after a build, and after a refit to unchanged
//! positions, because the refit reproduces the build's boxes bit for bit and both compute
//! the ratio with [`sah_ratio`].
//!
//! Why this form:
//!
//! - **relative** per node, because ratios differ widely between nodes: 0.5 for two children
//!   as large as their parent, 0.75 for a box cut in half, 5 or 50 for two small clusters
//!   far apart. An absolute difference would let the few separated nodes (whose ratio moves
//!   most in absolute terms) decide alone; a relative one is also invariant to the object's
//!   scale (a uniform scale or a translation changes no ratio).
//! - **both directions**: a ratio falls when children swell and overlap, and rises when a
//!   parent stretches over children that stay small; either means the split no longer fits.
//! - **weighted by area**, the SAH's weighting (MacDonald and Booth 1990): `SA(n) / SA(root)`
//!   is the chance that a ray through the root visits `n`, so a change near the root, which
//!   every ray pays for, counts for more than one in a leaf's parent. Lauterbach et al.
//!   average over nodes; with our leaves of up to four triangles that mean misses the
//!   degradation that matters. Measured with `examples/refit_curve.rs` (refit only, frames
//!   1–59 from a build at frame 0), against the SAH cost of the refitted tree over a fresh
//!   build's:
//!
//!   | scene | node mean | area-weighted | SAH refit / fresh |
//!   | --- | --- | --- | --- |
//!   | fox (skinned walk) | ≤ 0.11 | ≤ 0.044 | ≤ 1.29 |
//!   | robot (19 skinned meshes) | ≤ 0.09 | ≤ 0.062 | ≤ 1.03 |
//!   | marbles (32 bouncing spheres) | 0.06–0.38 | 0.68–7.2 from frame 5 | 1.3–3.3 from frame 5 |
//!   | explode (frame 13 / 25 / 57) | 0.19 / 0.21 / 0.23 | 0.13 / 0.20 / 0.23 | 1.4 / 3.2 / 8.2 |
//!
//!   Averaged over nodes, marbles (rigid spheres: only the few nodes above them go bad) looks
//!   no worse than the walking fox; weighted by area it stands out by an order of magnitude.
//! - **a low threshold**: a node's ratio cannot fall below 0.5 (each child fits in its
//!   parent), so when everything overlaps (explode) each node's relative change saturates
//!   near `1 - 0.5 / r0`, about 0.25, while the cost compounds over the depth of the tree
//!   (8 times a fresh build's). Hence a low threshold, not the 0.3–0.4 Lauterbach et al. used
//!   with their measure: 0.35 would never rebuild explode. [`crate::UpdateSettings`]' default
//!   is lower still since selective restructuring made a rebuild cheap (see its docs and
//!   docs/bench-log.md for the measurements behind it).
//!
//! The same pass recomputes the tree's SAH cost ([`Bvh::sah_cost`]), which says what a
//! degraded tree costs rays but needs a fresh build to compare with; the degradation needs
//! nothing but the tree.

#[cfg(doc)]
use crate::Bvh;
use crate::BvhSettings;
use crate::node::BvhNode;

/// The ratio `SA(parent) / (SA(left) + SA(right))` from half areas, 1 when both children
/// have no area: the build and the monitor share it, so that an unchanged tree measures
/// exactly as it was built.
#[inline]
pub(crate) fn sah_ratio(parent: f32, left: f32, right: f32) -> f32 {
    let denom = left + right;
    if denom > 0.0 { parent / denom } else { 1.0 }
}

/// The SAH's costs a tree was built with, kept to recompute its cost after a refit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SahCosts {
    pub traversal: f32,
    pub intersection: f32,
}

impl SahCosts {
    pub fn of(settings: &BvhSettings) -> Self {
        Self {
            traversal: settings.traversal_cost,
            intersection: settings.intersection_cost,
        }
    }
}

/// What one pass over a tree measured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Measure {
    /// See the module documentation.
    pub degradation: f32,
    /// As [`sah_cost`] computes it.
    pub sah_cost: f32,
}

/// Degradation against the build ratios `stored`, and the SAH cost, in one pass over
/// `nodes` (the padding node 1 skipped). PERF: a pass of its own, a fair part of a refit;
/// fusing it into the refit's sweep would save some of that at the price of mixing the two
/// (measured in 946645f).
pub(crate) fn measure(nodes: &[BvhNode], stored: &[f32], costs: SahCosts) -> Measure {
    let Some(root) = nodes.first() else {
        return Measure {
            degradation: 0.0,
            sah_cost: 0.0,
        };
    };
    let (mut change, mut weight, mut cost) = (0.0f64, 0.0f64, 0.0f64);
    // PERF: each node's area worked out once (an inner node needs its children's too), not
    // three times; the same values bit for bit (measured in 33e561f).
    let areas: Vec<f32> = nodes.iter().map(|n| n.aabb().half_area()).collect();
    for (i, n) in nodes.iter().enumerate() {
        if i == 1 {
            continue;
        }
        let area = areas[i];
        cost += node_cost(n, area, costs);
        if n.is_leaf() {
            continue;
        }
        let l = n.left_first as usize;
        let (a, b) = (areas[l], areas[l + 1]);
        let r0 = stored[i];
        let w = f64::from(area);
        change += w * f64::from((sah_ratio(area, a, b) - r0).abs() / r0);
        weight += w;
    }
    let degradation = if weight > 0.0 {
        (change / weight) as f32
    } else {
        0.0
    };
    Measure {
        degradation,
        sah_cost: normalise_cost(cost, root),
    }
}

/// SAH cost of a tree: `sum(inner) C_t A(n) / A(root) + sum(leaves) C_i ceil(N / 4) A(n) /
/// A(root)` (leaves are tested in blocks of four), 0 for an empty tree.
pub(crate) fn sah_cost(nodes: &[BvhNode], costs: SahCosts) -> f32 {
    let Some(root) = nodes.first() else {
        return 0.0;
    };
    let cost = nodes
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != 1)
        .map(|(_, n)| node_cost(n, n.aabb().half_area(), costs))
        .sum();
    normalise_cost(cost, root)
}

/// A node's term of the SAH cost before the division by the root's area.
#[inline]
fn node_cost(n: &BvhNode, area: f32, costs: SahCosts) -> f64 {
    let a = f64::from(area);
    if n.is_leaf() {
        a * f64::from(costs.intersection) * f64::from(n.prim_count.div_ceil(4))
    } else {
        a * f64::from(costs.traversal)
    }
}

fn normalise_cost(cost: f64, root: &BvhNode) -> f32 {
    let root_area = root.aabb().half_area().max(f32::MIN_POSITIVE);
    (cost / f64::from(root_area)) as f32
}
