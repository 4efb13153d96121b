//! Single-ray traversal: the stack-based front-to-back walk of Jansen 1986 and Havran 2000
//! (pbrt-v4's `KdTreeAggregate::Intersect`). At an inner node the ray's `t` interval is cut
//! at the split plane; the near child is entered at once, the far child pushed with its
//! interval. A popped entry whose interval starts beyond the best hit so far (plus a small
//! slack for rounding) is dropped, so a hit found in a leaf but lying beyond it (a triangle
//! that several leaves reference) never ends the walk early. Lazy leaves build their
//! subtree on first use and the walk continues into it.

use glam::Vec3;
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace_engine::{Aabb, Hit, Ray, TraversalStats};

use crate::{KdTree, MAX_DEPTH, Tree};

/// Stack entries a walk may need: one per level, and the lazy subtrees' levels.
pub(crate) const STACK: usize = 2 * MAX_DEPTH as usize + 2;

/// Relative slack on the best hit's `t` when culling entries: covers the rounding of the
/// plane distances and of the triangle test, so that a hit just beyond a plane is still
/// found in the cell behind it.
pub(crate) const T_SLACK: f32 = 1e-5;

/// The `t` interval of `origin + t dir` inside `cell`, within `[tnear, tfar]`; a direction
/// component of zero constrains nothing when the origin lies within the slab (inclusive).
#[inline(always)]
pub(crate) fn clip_ray(
    cell: &Aabb,
    o: Vec3,
    d: Vec3,
    inv: Vec3,
    tnear: f32,
    tfar: f32,
) -> (f32, f32) {
    let (mut t0, mut t1) = (tnear, tfar);
    for a in 0..3 {
        if d[a] == 0.0 {
            if !(o[a] >= cell.min[a] && o[a] <= cell.max[a]) {
                return (f32::INFINITY, f32::NEG_INFINITY);
            }
        } else {
            let ta = (cell.min[a] - o[a]) * inv[a];
            let tb = (cell.max[a] - o[a]) * inv[a];
            let (lo, hi) = if ta <= tb { (ta, tb) } else { (tb, ta) };
            t0 = if lo > t0 { lo } else { t0 };
            t1 = if hi < t1 { hi } else { t1 };
        }
    }
    (t0, t1)
}

/// Absolute slack of a ray's `t` in a tree whose coordinates reach `scale`.
#[inline(always)]
pub(crate) fn abs_slack(scale: f32, d: Vec3) -> f32 {
    T_SLACK * scale / d.abs().max_element()
}

/// The bound beyond which an entry starting at `t0` holds nothing closer than `best`.
#[inline(always)]
pub(crate) fn cull_bound(best: f32, slack: f32) -> f32 {
    best + T_SLACK * best.abs() + slack
}

/// One entry of the walk's stack: tree (0 main, `k + 1` lazy slot `k`), node, interval.
type Entry = (u32, u32, f32, f32);

/// Walks `tree` with `ray`: the closest hit, or for `ANY` the first hit found.
#[inline]
pub(crate) fn walk<const ANY: bool>(
    tree: &KdTree,
    ray: &Ray,
    stats: &mut TraversalStats,
) -> Option<Hit> {
    stats.ray_box_tests += 1;
    if tree.main.nodes.is_empty() {
        return None;
    }
    let (o, d) = (ray.origin, ray.dir);
    let (t0, t1) = clip_ray(&tree.cell, o, d, d.recip(), ray.tnear, ray.tfar);
    if t0.partial_cmp(&t1).is_none_or(|o| o.is_gt()) {
        return None;
    }
    let mut wr = WatertightRay::new(o, d, ray.tnear, ray.tfar);
    walk_from::<ANY>(tree, (0, 0), (t0, t1), o, d, &mut wr, stats)
}

/// Walks the subtree at `start` (tree id, node) of `tree` with the ray `origin + t dir`
/// over `interval`, from the triangle test's state `wr` (its `tfar` the best hit so far,
/// lowered by the hits found): the closest hit found below `wr.tfar`, or for `ANY` the
/// first.
///
/// PERF: packets stay packets: finishing the rays left alone in a subtree with this walk,
/// as the BVH's packet walk does, was slower on explode and no faster on bunny (measured in
/// dab8e6b).
#[inline]
pub(crate) fn walk_from<const ANY: bool>(
    tree: &KdTree,
    start: (u32, usize),
    interval: (f32, f32),
    o: Vec3,
    d: Vec3,
    wr: &mut WatertightRay,
    stats: &mut TraversalStats,
) -> Option<Hit> {
    let inv = d.recip();
    let slack = abs_slack(tree.scale, d);
    let (mut t0, mut t1) = interval;
    let mut best: Option<Hit> = None;
    let (mut tid, mut node) = start;
    let mut view: &Tree = tree.view(tid);
    let mut stack: [Entry; STACK] = [(0, 0, 0.0, 0.0); STACK];
    let mut sp = 0;
    loop {
        stats.nodes_visited += 1;
        let n = view.nodes[node];
        if !n.is_leaf() {
            let (axis, split) = (n.axis(), n.split());
            let (below, above) = (node + 1, n.above() as usize);
            if d[axis] == 0.0 {
                if o[axis] < split {
                    node = below;
                } else if o[axis] > split {
                    node = above;
                } else {
                    // In the plane: both children, with the same interval.
                    stack[sp] = (tid, above as u32, t0, t1);
                    sp += 1;
                    node = below;
                }
                continue;
            }
            let tp = (split - o[axis]) * inv[axis];
            let (near, far) = if d[axis] > 0.0 {
                (below, above)
            } else {
                (above, below)
            };
            let (go_near, go_far) = (tp >= t0, tp <= t1);
            if go_near && go_far {
                stack[sp] = (tid, far as u32, tp.max(t0), t1);
                sp += 1;
                node = near;
                t1 = tp.min(t1);
            } else if go_near {
                node = near;
            } else {
                node = far;
            }
            continue;
        }
        if n.is_lazy() {
            tid = n.slot() as u32 + 1;
            view = tree.subtree(n.slot());
            node = 0;
            continue;
        }
        for k in n.range() {
            stats.ray_tri_tests += 1;
            if let Some((t, u, v)) = intersect_watertight(wr, &view.tris[k]) {
                wr.tfar = t;
                best = Some(Hit::soup(t, u, v, view.ids[k]));
                if ANY {
                    return best;
                }
            }
        }
        let bound = cull_bound(wr.tfar, slack);
        loop {
            if sp == 0 {
                return best;
            }
            sp -= 1;
            let e = stack[sp];
            if e.2 <= bound {
                (tid, node, t0, t1) = (e.0, e.1 as usize, e.2, e.3);
                view = tree.view(tid);
                break;
            }
        }
    }
}
