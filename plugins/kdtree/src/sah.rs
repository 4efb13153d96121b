//! The surface area heuristic of a kd-tree split with the empty-space bonus, and the
//! event sweep of Wald and Havran 2006 ("On building fast kd-trees for ray tracing, and on
//! doing that in O(N log N)", section 4.2) that finds the cheapest plane among a node's
//! sorted events on one axis.

use kinetrace_engine::Aabb;

use crate::KdSettings;

/// Event kind: a triangle's box ends at the plane.
pub(crate) const END: u8 = 0;
/// Event kind: a triangle's box lies in the plane (zero extent on this axis).
pub(crate) const PLANAR: u8 = 1;
/// Event kind: a triangle's box starts at the plane.
pub(crate) const START: u8 = 2;

/// One boundary of one reference's box on one axis; `prim` is the node-local reference.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Event {
    /// Plane position (never `-0.0`, so that equal planes sort together).
    pub pos: f32,
    /// Node-local reference index.
    pub prim: u32,
    /// [`END`], [`PLANAR`] or [`START`]: the order events at one plane sort in.
    pub kind: u8,
}

impl Event {
    /// The events of `[lo, hi]` on one axis for reference `prim`, pushed to `out`.
    #[inline]
    pub fn push_box(out: &mut Vec<Event>, lo: f32, hi: f32, prim: u32) {
        // `+ 0.0` turns -0 into +0.
        let (lo, hi) = (lo + 0.0, hi + 0.0);
        if lo == hi {
            out.push(Event {
                pos: lo,
                prim,
                kind: PLANAR,
            });
        } else {
            out.push(Event {
                pos: lo,
                prim,
                kind: START,
            });
            out.push(Event {
                pos: hi,
                prim,
                kind: END,
            });
        }
    }

    /// Sorting order: by position, then kind.
    #[inline]
    pub fn order(a: &Event, b: &Event) -> core::cmp::Ordering {
        a.pos.total_cmp(&b.pos).then(a.kind.cmp(&b.kind))
    }
}

/// A chosen split: axis, plane, which side triangles lying in the plane go to, and its SAH
/// cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Split {
    /// Split axis.
    pub axis: usize,
    /// Plane position.
    pub pos: f32,
    /// Triangles lying in the plane go below (else above).
    pub planar_left: bool,
    /// SAH cost.
    pub cost: f32,
}

/// The cost constants of the heuristic.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Costs {
    /// Cost of an inner node.
    pub traversal: f32,
    /// Cost of one triangle test.
    pub intersection: f32,
    /// `1 - empty_bonus`.
    pub empty_scale: f32,
}

impl Costs {
    /// The constants of `s`.
    pub fn of(s: &KdSettings) -> Self {
        Self {
            traversal: s.traversal_cost,
            intersection: s.intersection_cost,
            empty_scale: 1.0 - s.empty_bonus,
        }
    }

    /// Cost of making a node of `n` references a leaf.
    #[inline]
    pub fn leaf(&self, n: usize) -> f32 {
        self.intersection * n as f32
    }

    /// SAH cost of splitting the cell whose constants on the split axis are `c` at `pos`,
    /// with `nl` references below and `nr` above (fractional counts for the approximate
    /// build); `None` when the plane makes no progress (outside the cell, or at a face with
    /// nothing on the flat side).
    #[inline(always)]
    pub fn split_at(&self, c: &AxisCell, pos: f32, nl: f32, nr: f32) -> Option<f32> {
        if !(pos >= c.lo && pos <= c.hi) || (pos <= c.lo && nl == 0.0) || (pos >= c.hi && nr == 0.0)
        {
            return None;
        }
        let hl = c.face + (pos - c.lo) * c.ring;
        let hr = c.face + (c.hi - pos) * c.ring;
        let mut cost = self.traversal + self.intersection * (hl * nl + hr * nr) * c.inv_area;
        if nl == 0.0 || nr == 0.0 {
            cost *= self.empty_scale;
        }
        Some(cost)
    }
}

/// A cell's constants on one axis for pricing planes: its extent on the axis, the area of a
/// face across it, the perimeter around it, and one over its half area.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AxisCell {
    lo: f32,
    hi: f32,
    face: f32,
    ring: f32,
    inv_area: f32,
}

impl AxisCell {
    /// The constants of `cell` on `axis`; `None` for a cell of no area.
    #[inline]
    pub fn of(cell: &Aabb, axis: usize) -> Option<Self> {
        let ha = cell.half_area();
        if ha <= 0.0 || !ha.is_finite() {
            return None;
        }
        let e = cell.extent();
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        Some(Self {
            lo: cell.min[axis],
            hi: cell.max[axis],
            face: e[b] * e[c],
            ring: e[b] + e[c],
            inv_area: 1.0 / ha,
        })
    }
}

/// Keeps `cand` in `best` when it is cheaper.
#[inline]
pub(crate) fn keep(best: &mut Option<Split>, cand: Split) {
    if best.is_none_or(|b| cand.cost < b.cost) {
        *best = Some(cand);
    }
}

/// The sweep over one axis's sorted events of a node with `n` references: at each distinct
/// plane, the counts below (`N_L`), in (`N_P`) and above (`N_R`) follow from the events
/// there, and both placements of the planar triangles are priced.
pub(crate) fn sweep(
    events: &[Event],
    axis: usize,
    n: usize,
    cell: &Aabb,
    costs: &Costs,
    best: &mut Option<Split>,
) {
    let Some(ac) = AxisCell::of(cell, axis) else {
        return;
    };
    let (mut nl, mut nr) = (0usize, n);
    let mut i = 0;
    while i < events.len() {
        let pos = events[i].pos;
        let mut count = [0usize; 3];
        for kind in [END, PLANAR, START] {
            while i < events.len() && events[i].pos == pos && events[i].kind == kind {
                count[kind as usize] += 1;
                i += 1;
            }
        }
        let [ends, planar, starts] = count;
        nr -= ends + planar;
        let mut price = |l: usize, r: usize, planar_left: bool| {
            if let Some(cost) = costs.split_at(&ac, pos, l as f32, r as f32) {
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
        price(nl + planar, nr, true);
        if planar > 0 {
            price(nl, nr + planar, false);
        }
        nl += starts + planar;
    }
}
