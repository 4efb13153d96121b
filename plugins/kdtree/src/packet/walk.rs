//! The packet walk: per-ray plane decisions at inner nodes, the packet going into the child
//! most of its rays see first, the other pushed with its cell and rays; intervals
//! recomputed from the cell at a pop; leaves tested by [`super::kernel`].

use kinetrace_engine::TraversalStats;

use super::{CHUNKS, LANES, Mask, Packet};
use crate::traverse::T_SLACK;
use crate::{KdTree, Tree};
use kinetrace_engine::lanes::{bits, watertight_chunk};

/// A stack entry: tree (0 main, `k + 1` lazy slot `k`), node, its cell (`[min; 3]` then
/// `[max; 3]`), the rays that need it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Entry {
    tid: u32,
    node: u32,
    cell: [f32; 6],
    m: Mask,
}

/// Whether `ray`'s interval start `t0` may still hold a hit closer than `best`.
#[inline(always)]
fn alive(t0: f32, best: f32, slack: f32) -> bool {
    t0 <= best + T_SLACK * best.abs() + slack
}

/// Rays set in `m`.
#[inline(always)]
fn count(m: &Mask, chunks: usize) -> u32 {
    m[..chunks].iter().map(|b| b.count_ones()).sum()
}

/// Walks `tree` with the rays of `p.start`: closest hits, or occlusion for `ANY`.
#[inline(always)]
pub(crate) fn walk<const ANY: bool>(
    tree: &KdTree,
    p: &mut Packet,
    stack: &mut Vec<Entry>,
    stats: &mut TraversalStats,
) {
    let nc = p.rays.chunks;
    let mut m = p.start;
    if count(&m, nc) == 0 {
        return;
    }
    let mut cell = [
        tree.cell.min.x,
        tree.cell.min.y,
        tree.cell.min.z,
        tree.cell.max.x,
        tree.cell.max.y,
        tree.cell.max.z,
    ];
    let (mut tid, mut node) = (0u32, 0usize);
    let mut view: &Tree = &tree.main;
    let mut visited = 0u64;
    let mut tests = 0u64;
    'walk: loop {
        visited += 1;
        let n = view.nodes[node];
        if !n.is_leaf() {
            let (axis, split) = (n.axis(), n.split());
            let (below, above, npos) = plane(p, &m, axis, split);
            let (nb, na) = (count(&below, nc), count(&above, nc));
            let down_first = 2 * npos >= count(&m, nc);
            let go_below = if nb == 0 {
                false
            } else if na == 0 {
                true
            } else {
                let (far, far_m) = if down_first {
                    (n.above(), above)
                } else {
                    (node as u32 + 1, below)
                };
                let mut far_cell = cell;
                far_cell[if down_first { axis } else { axis + 3 }] = split;
                stack.push(Entry {
                    tid,
                    node: far,
                    cell: far_cell,
                    m: far_m,
                });
                down_first
            };
            if nb == 0 && na == 0 {
                // Every ray was culled here.
            } else {
                narrow(p, if go_below { &below } else { &above }, axis, go_below);
                if go_below {
                    m = below;
                    cell[axis + 3] = split;
                    node += 1;
                } else {
                    m = above;
                    cell[axis] = split;
                    node = n.above() as usize;
                }
                continue 'walk;
            }
        } else if n.is_lazy() {
            tid = n.slot() as u32 + 1;
            view = tree.subtree(n.slot());
            node = 0;
            continue 'walk;
        } else {
            tests += leaf::<ANY>(p, view, n.range(), &mut m);
        }
        // Pop the next entry that still has rays.
        loop {
            let Some(e) = stack.pop() else {
                break 'walk;
            };
            m = e.m;
            if ANY {
                for (x, done) in m.iter_mut().zip(&p.done).take(nc) {
                    *x &= !done;
                }
            }
            if reenter(p, &mut m, &e.cell) {
                (tid, node, cell) = (e.tid, e.node as usize, e.cell);
                view = tree.view(tid);
                continue 'walk;
            }
        }
    }
    stats.nodes_visited += visited;
    stats.ray_tri_tests += tests;
}

/// The rays of `m` that need the below and the above child of the plane `axis = split`,
/// and how many of `m` head up the axis. Stores each ray's plane `t` in `p.tp`.
#[inline(always)]
fn plane(p: &mut Packet, m: &Mask, axis: usize, split: f32) -> (Mask, Mask, u32) {
    let (mut below, mut above) = ([0u16; CHUNKS], [0u16; CHUNKS]);
    let mut npos = 0;
    for k in 0..p.rays.chunks {
        if m[k] == 0 {
            continue;
        }
        let (o, d, inv) = (
            p.rays.o[axis].chunk(k),
            p.rays.d[axis].chunk(k),
            p.rays.inv[axis].chunk(k),
        );
        let (tmin, tmax) = (p.tmin.chunk(k), p.tmax.chunk(k));
        let (best, slack) = (p.rays.tfar.chunk(k), p.slack.chunk(k));
        let mut tp = [0.0f32; LANES];
        let (mut b, mut a, mut up) = ([false; LANES], [false; LANES], [false; LANES]);
        for l in 0..LANES {
            let t = (split - o[l]) * inv[l];
            let (pos, neg) = (d[l] > 0.0, d[l] < 0.0);
            let (near_ok, far_ok) = (t >= tmin[l], t <= tmax[l]);
            let live = alive(tmin[l], best[l], slack[l]);
            let zb = o[l] <= split;
            let za = o[l] >= split;
            b[l] = live
                && if pos {
                    near_ok
                } else if neg {
                    far_ok
                } else {
                    zb
                };
            a[l] = live
                && if pos {
                    far_ok
                } else if neg {
                    near_ok
                } else {
                    za
                };
            up[l] = pos;
            tp[l] = t;
        }
        *p.tp.chunk_mut(k) = tp;
        below[k] = bits(&b) & m[k];
        above[k] = bits(&a) & m[k];
        npos += (bits(&up) & m[k]).count_ones();
    }
    (below, above, npos)
}

/// Narrows the intervals of the rays of `m` to the below (`to_below`) or above child of the
/// plane whose `t` is in `p.tp`.
#[expect(
    clippy::needless_range_loop,
    reason = "chunk k indexes the masks and the lanes alike"
)]
#[inline(always)]
fn narrow(p: &mut Packet, m: &Mask, axis: usize, to_below: bool) {
    for k in 0..p.rays.chunks {
        if m[k] == 0 {
            continue;
        }
        let d = *p.rays.d[axis].chunk(k);
        let tp = *p.tp.chunk(k);
        let (tmin, tmax) = (p.tmin.chunk_mut(k), p.tmax.chunk_mut(k));
        for l in 0..LANES {
            // Crossing from this child into the other: the plane ends the interval; from the
            // other into this one: it starts it.
            let ends = if to_below { d[l] > 0.0 } else { d[l] < 0.0 };
            let starts = if to_below { d[l] < 0.0 } else { d[l] > 0.0 };
            tmin[l] = if starts && tp[l] > tmin[l] {
                tp[l]
            } else {
                tmin[l]
            };
            tmax[l] = if ends && tp[l] < tmax[l] {
                tp[l]
            } else {
                tmax[l]
            };
        }
    }
}

/// Recomputes the intervals of the rays of `m` in `cell` and drops those that miss it or
/// start beyond their best hit; whether any ray is left.
#[expect(
    clippy::needless_range_loop,
    reason = "chunk k indexes the masks and the lanes alike"
)]
#[inline(always)]
fn reenter(p: &mut Packet, m: &mut Mask, cell: &[f32; 6]) -> bool {
    let mut any = 0u16;
    for k in 0..p.rays.chunks {
        if m[k] == 0 {
            continue;
        }
        let o = [
            p.rays.o[0].chunk(k),
            p.rays.o[1].chunk(k),
            p.rays.o[2].chunk(k),
        ];
        let d = [
            p.rays.d[0].chunk(k),
            p.rays.d[1].chunk(k),
            p.rays.d[2].chunk(k),
        ];
        let inv = [
            p.rays.inv[0].chunk(k),
            p.rays.inv[1].chunk(k),
            p.rays.inv[2].chunk(k),
        ];
        let (tnear, tfar) = (p.rays.tnear.chunk(k), p.end.chunk(k));
        let (best, slack) = (p.rays.tfar.chunk(k), p.slack.chunk(k));
        let (mut t0s, mut t1s) = ([0.0f32; LANES], [0.0f32; LANES]);
        let mut ok = [false; LANES];
        for l in 0..LANES {
            let (mut t0, mut t1) = (tnear[l], tfar[l]);
            let mut inside = true;
            for a in 0..3 {
                let ta = (cell[a] - o[a][l]) * inv[a][l];
                let tb = (cell[a + 3] - o[a][l]) * inv[a][l];
                let (lo, hi) = if ta <= tb { (ta, tb) } else { (tb, ta) };
                let flat = d[a][l] == 0.0;
                inside &= !flat || (o[a][l] >= cell[a] && o[a][l] <= cell[a + 3]);
                t0 = if !flat && lo > t0 { lo } else { t0 };
                t1 = if !flat && hi < t1 { hi } else { t1 };
            }
            ok[l] = inside && t0 <= t1 && alive(t0, best[l], slack[l]);
            t0s[l] = t0;
            t1s[l] = t1;
        }
        *p.tmin.chunk_mut(k) = t0s;
        *p.tmax.chunk_mut(k) = t1s;
        m[k] &= bits(&ok);
        any |= m[k];
    }
    any != 0
}

/// Tests the leaf references `range` of `view` against the rays of `m`; for `ANY`, drops the
/// rays found occluded from `m` (and marks them done). Returns the ray–triangle tests.
#[expect(
    clippy::needless_range_loop,
    reason = "chunk k indexes the masks and the lanes alike"
)]
#[inline(always)]
fn leaf<const ANY: bool>(
    p: &mut Packet,
    view: &Tree,
    range: core::ops::Range<usize>,
    m: &mut Mask,
) -> u64 {
    let mut tests = 0u64;
    for r in range {
        let (tri, id) = (&view.tris[r], view.ids[r]);
        let mut left = 0u16;
        for k in 0..p.rays.chunks {
            if m[k] == 0 {
                continue;
            }
            tests += u64::from(m[k].count_ones());
            let hit = watertight_chunk::<ANY>(&mut p.rays, k, &tri.map(|q| q.to_array()), m[k], id);
            if ANY {
                m[k] &= !hit;
                p.done[k] |= hit;
            }
            left |= m[k];
        }
        if ANY && left == 0 {
            break;
        }
    }
    tests
}
