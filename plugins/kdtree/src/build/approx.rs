//! The approximate-SAH build of Hunt, Mark and Stoll 2006 ("Fast kd-tree construction with
//! an adaptive error-bounded heuristic"): a node counts its references below and above a
//! fixed number of evenly spaced sample planes per axis by binning their box ends (one pass,
//! no sort), takes the counts between samples as linear, so that the SAH is a quadratic
//! between two samples, and minimises that piecewise quadratic in closed form. The planes at
//! the references' extremes, which cut off empty space, are priced exactly. Small nodes
//! (at most [`crate::KdSettings::exact_below`] references) sort their events and sweep
//! exactly ([`crate::sah::sweep`]), as Hunt et al. switch to the exact SAH near the leaves.
//!
//! Not done: the paper's second, adaptive pass (more samples where the counts change fast);
//! the error bound comes only from the sample count and the exact small nodes.
//!
//! The same reference sets give the spatial-median tree the tests compare SAH trees with.

use kinetrace_engine::Aabb;

use super::{Ctx, NodeSet, PrimRef, Strategy, child_cells, side_box};
use crate::sah::{AxisCell, Costs, Event, Split, keep, sweep};

/// Most samples per axis.
pub const MAX_SAMPLES: usize = 256;

/// A node's references with their boxes.
#[derive(Clone, Debug)]
pub(crate) struct RefSet {
    /// The references.
    pub refs: Vec<PrimRef>,
}

impl RefSet {
    /// The exact sweep over this node's events, sorted here.
    fn exact(&self, cell: &Aabb, costs: &Costs, best: &mut Option<Split>) {
        let mut ev = Vec::with_capacity(2 * self.refs.len());
        for a in 0..3 {
            ev.clear();
            for (i, r) in self.refs.iter().enumerate() {
                Event::push_box(&mut ev, r.bounds.min[a], r.bounds.max[a], i as u32);
            }
            ev.sort_unstable_by(Event::order);
            sweep(&ev, a, self.refs.len(), cell, costs, best);
        }
    }

    /// The sampled SAH on `axis` with `samples` planes.
    fn sampled(
        &self,
        cell: &Aabb,
        axis: usize,
        samples: usize,
        costs: &Costs,
        best: &mut Option<Split>,
    ) {
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for r in &self.refs {
            lo = lo.min(r.bounds.min[axis]);
            hi = hi.max(r.bounds.max[axis]);
        }
        let (lo, hi) = (lo.max(cell.min[axis]), hi.min(cell.max[axis]));
        let n = self.refs.len() as f32;
        let Some(ac) = AxisCell::of(cell, axis) else {
            return;
        };
        let mut price = |pos: f32, nl: f32, nr: f32, planar_left: bool| {
            if let Some(cost) = costs.split_at(&ac, pos, nl, nr) {
                keep(
                    best,
                    Split {
                        axis,
                        pos,
                        planar_left,
                        cost,
                    },
                );
            }
        };
        // Empty space cut off below and above everything.
        price(lo, 0.0, n, false);
        price(hi, n, 0.0, true);
        if hi <= lo {
            return;
        }
        let bins = samples + 1;
        let scale = bins as f32 / (hi - lo);
        let mut starts = [0u32; MAX_SAMPLES + 1];
        let mut ends = [0u32; MAX_SAMPLES + 1];
        for r in &self.refs {
            let bin = |x: f32| (((x - lo) * scale).max(0.0) as usize).min(samples);
            starts[bin(r.bounds.min[axis])] += 1;
            ends[bin(r.bounds.max[axis])] += 1;
        }
        let width = (hi - lo) / bins as f32;
        let e = cell.extent();
        let ring = e[(axis + 1) % 3] + e[(axis + 2) % 3];
        let face = e[(axis + 1) % 3] * e[(axis + 2) % 3];
        let (mut below, mut above) = (0u32, self.refs.len() as u32);
        let mut prev = (lo, 0.0f32, n);
        for j in 0..=samples {
            below += starts[j];
            above -= ends[j];
            let cur = if j < samples {
                (lo + (j + 1) as f32 * width, below as f32, above as f32)
            } else {
                (hi, n, 0.0)
            };
            if j < samples {
                price(cur.0, cur.1, cur.2, true);
            }
            // Between two samples: (hl0 + g s)(cl0 + dcl s) + (hr0 - g s)(cr0 + dcr s).
            let (x0, cl0, cr0) = prev;
            let (dx, dcl, dcr) = (cur.0 - x0, cur.1 - cl0, cur.2 - cr0);
            let g = dx * ring;
            let hl0 = face + (x0 - cell.min[axis]) * ring;
            let hr0 = face + (cell.max[axis] - x0) * ring;
            let c2 = g * (dcl - dcr);
            let c1 = hl0 * dcl + g * cl0 + hr0 * dcr - g * cr0;
            if c2 > 0.0 {
                let s = -c1 / (2.0 * c2);
                if s > 0.0 && s < 1.0 {
                    price(x0 + s * dx, cl0 + s * dcl, cr0 + s * dcr, true);
                }
            }
            prev = cur;
        }
    }
}

impl NodeSet for RefSet {
    fn len(&self) -> usize {
        self.refs.len()
    }

    fn choose(&self, cell: &Aabb, ctx: &Ctx) -> Option<Split> {
        let n = self.refs.len();
        let mut best = None;
        match ctx.strategy {
            Strategy::Median => {
                let e = cell.extent();
                let axis = if e.x >= e.y && e.x >= e.z {
                    0
                } else if e.y >= e.z {
                    1
                } else {
                    2
                };
                let pos = cell.center()[axis];
                return (n > 2 && e[axis] > 0.0 && pos > cell.min[axis] && pos < cell.max[axis])
                    .then_some(Split {
                        axis,
                        pos,
                        planar_left: true,
                        cost: 0.0,
                    });
            }
            Strategy::Approximate(s) if n > ctx.settings.exact_below => {
                let s = (s as usize).min(MAX_SAMPLES);
                for a in 0..3 {
                    self.sampled(cell, a, s, &ctx.costs, &mut best);
                }
            }
            _ => self.exact(cell, &ctx.costs, &mut best),
        }
        best.filter(|b| b.cost < ctx.costs.leaf(n))
    }

    fn partition(self, split: &Split, cell: &Aabb, ctx: &Ctx) -> (Self, Self) {
        let (a, p) = (split.axis, split.pos);
        let (lc, rc) = child_cells(cell, split);
        let mut l = Vec::with_capacity(self.refs.len() / 2 + 8);
        let mut r = Vec::with_capacity(self.refs.len() / 2 + 8);
        for x in self.refs {
            let (mn, mx) = (x.bounds.min[a], x.bounds.max[a]);
            if mn == p && mx == p {
                if split.planar_left {
                    l.push(x)
                } else {
                    r.push(x)
                }
            } else if mx <= p {
                l.push(x);
            } else if mn >= p {
                r.push(x);
            } else {
                for (child, out) in [(&lc, &mut l), (&rc, &mut r)] {
                    let bounds = side_box(ctx, x.id, &x.bounds, child);
                    if !bounds.is_empty() {
                        out.push(PrimRef { id: x.id, bounds });
                    }
                }
            }
        }
        (RefSet { refs: l }, RefSet { refs: r })
    }

    fn ids(&self) -> Vec<u32> {
        self.refs.iter().map(|r| r.id).collect()
    }

    fn refs(&self) -> Vec<PrimRef> {
        self.refs.clone()
    }
}
