//! The O(N log N) exact-SAH build of Wald and Havran 2006 ("On building fast kd-trees for ray
//! tracing, and on doing that in O(N log N)", section 5): the events of every reference are
//! sorted once, at the root; each node sweeps its three sorted lists for the cheapest plane
//! ([`crate::sah::sweep`]), then classifies its references as below only, above only or
//! straddling from the split axis's events, and splits every list in order. Only the
//! straddling references (`O(sqrt N)` per node on typical scenes) get new, clipped boxes;
//! their events are sorted and merged in, so no node sorts more than those.

use kinetrace_engine::Aabb;
use rayon::prelude::*;

use super::{Ctx, NodeSet, PrimRef, child_cells, side_box};
use crate::sah::{END, Event, PLANAR, START, Split, sweep};

/// Lists at least this long are sorted in parallel at the root.
const PARALLEL_SORT: usize = 32 * 1024;

/// Side of a reference after a split.
const BELOW: u8 = 0;
const ABOVE: u8 = 1;
const BOTH: u8 = 2;

/// A node's references as three sorted event lists (one per axis) over node-local indices.
#[derive(Clone, Debug)]
pub(crate) struct EventSet {
    /// Triangle index of each node-local reference.
    ids: Vec<u32>,
    /// Events per axis, sorted by [`Event::order`].
    ev: [Vec<Event>; 3],
}

impl EventSet {
    /// The sorted events of `refs` (the root's sort), in parallel when `parallel` and large.
    pub fn new(refs: Vec<PrimRef>, parallel: bool) -> Self {
        let ids: Vec<u32> = refs.iter().map(|r| r.id).collect();
        let axis = |a: usize| {
            let mut v = Vec::with_capacity(2 * refs.len());
            for (i, r) in refs.iter().enumerate() {
                Event::push_box(&mut v, r.bounds.min[a], r.bounds.max[a], i as u32);
            }
            if parallel && v.len() >= PARALLEL_SORT {
                v.par_sort_unstable_by(Event::order);
            } else {
                v.sort_unstable_by(Event::order);
            }
            v
        };
        let ev = if parallel && refs.len() >= PARALLEL_SORT / 2 {
            let (x, (y, z)) = rayon::join(|| axis(0), || rayon::join(|| axis(1), || axis(2)));
            [x, y, z]
        } else {
            [axis(0), axis(1), axis(2)]
        };
        Self { ids, ev }
    }

    /// The box of each node-local reference, read back from its events.
    fn boxes(&self) -> Vec<Aabb> {
        let mut b = vec![Aabb::EMPTY; self.ids.len()];
        for (a, ev) in self.ev.iter().enumerate() {
            for e in ev {
                let r = &mut b[e.prim as usize];
                if e.kind != END {
                    r.min[a] = e.pos;
                }
                if e.kind != START {
                    r.max[a] = e.pos;
                }
            }
        }
        b
    }

    /// Each reference's side of `split`, from the split axis's events: a box ending at or
    /// before the plane is below, one starting at or after it above, one lying in it goes
    /// where the sweep priced it.
    fn sides(&self, split: &Split) -> Vec<u8> {
        let mut side = vec![BOTH; self.ids.len()];
        for e in &self.ev[split.axis] {
            let s = &mut side[e.prim as usize];
            match e.kind {
                END if e.pos <= split.pos => *s = BELOW,
                START if e.pos >= split.pos => *s = ABOVE,
                PLANAR if e.pos < split.pos => *s = BELOW,
                PLANAR if e.pos > split.pos => *s = ABOVE,
                PLANAR => *s = if split.planar_left { BELOW } else { ABOVE },
                _ => {}
            }
        }
        side
    }
}

/// One child under construction: its ids, the new local index of each parent reference,
/// and the events of its clipped straddlers.
struct Child {
    ids: Vec<u32>,
    map: Vec<u32>,
    fresh: [Vec<Event>; 3],
}

impl Child {
    fn new(n: usize) -> Self {
        Self {
            ids: Vec::with_capacity(n),
            map: vec![u32::MAX; n],
            fresh: [Vec::new(), Vec::new(), Vec::new()],
        }
    }

    /// Takes parent reference `i` (triangle `id`), with new events from `bounds` when it
    /// straddles.
    fn take(&mut self, i: usize, id: u32, bounds: Option<&Aabb>) {
        let local = self.ids.len() as u32;
        self.map[i] = local;
        self.ids.push(id);
        if let Some(b) = bounds {
            for a in 0..3 {
                Event::push_box(&mut self.fresh[a], b.min[a], b.max[a], local);
            }
        }
    }

    /// The child's lists: `kept`, the parent's events of its one-sided references (still
    /// sorted, already renumbered), merged with its straddlers' sorted events.
    fn finish(mut self, kept: [Vec<Event>; 3]) -> EventSet {
        let mut kept = kept.into_iter();
        let ev = core::array::from_fn(|a| {
            let mut fresh = core::mem::take(&mut self.fresh[a]);
            let kept = kept.next().expect("three axes");
            if fresh.is_empty() {
                return kept;
            }
            fresh.sort_unstable_by(Event::order);
            merge(kept, &fresh)
        });
        EventSet { ids: self.ids, ev }
    }
}

/// Merges the sorted `kept` and `fresh`.
fn merge(kept: Vec<Event>, fresh: &[Event]) -> Vec<Event> {
    let mut out = Vec::with_capacity(kept.len() + fresh.len());
    let mut f = fresh.iter().peekable();
    for e in kept {
        while let Some(&&x) = f.peek() {
            if Event::order(&x, &e).is_lt() {
                out.push(x);
                f.next();
            } else {
                break;
            }
        }
        out.push(e);
    }
    out.extend(f.copied());
    out
}

/// The parent's events of the one-sided references, split into the two children's lists in
/// one pass per axis and renumbered.
fn distribute(
    parent: &[Vec<Event>; 3],
    side: &[u8],
    l: &Child,
    r: &Child,
) -> ([Vec<Event>; 3], [Vec<Event>; 3]) {
    let mut kl: [Vec<Event>; 3] = Default::default();
    let mut kr: [Vec<Event>; 3] = Default::default();
    for a in 0..3 {
        let cap = parent[a].len() / 2 + 8;
        let (dl, dr) = (&mut kl[a], &mut kr[a]);
        dl.reserve(cap);
        dr.reserve(cap);
        for e in &parent[a] {
            let i = e.prim as usize;
            match side[i] {
                BELOW => dl.push(Event {
                    prim: l.map[i],
                    ..*e
                }),
                ABOVE => dr.push(Event {
                    prim: r.map[i],
                    ..*e
                }),
                _ => {}
            }
        }
    }
    (kl, kr)
}

impl NodeSet for EventSet {
    fn len(&self) -> usize {
        self.ids.len()
    }

    fn choose(&self, cell: &Aabb, ctx: &Ctx) -> Option<Split> {
        let n = self.ids.len();
        let mut best = None;
        for (a, ev) in self.ev.iter().enumerate() {
            sweep(ev, a, n, cell, &ctx.costs, &mut best);
        }
        best.filter(|b| b.cost < ctx.costs.leaf(n))
    }

    fn partition(self, split: &Split, cell: &Aabb, ctx: &Ctx) -> (Self, Self) {
        let n = self.ids.len();
        let side = self.sides(split);
        let (lc, rc) = child_cells(cell, split);
        let boxes = (!ctx.settings.clip && side.contains(&BOTH)).then(|| self.boxes());
        let (mut l, mut r) = (Child::new(n), Child::new(n));
        for (i, &s) in side.iter().enumerate() {
            let id = self.ids[i];
            match s {
                BELOW => l.take(i, id, None),
                ABOVE => r.take(i, id, None),
                _ => {
                    let own = boxes.as_ref().map_or(Aabb::EMPTY, |b| b[i]);
                    let (bl, br) = (side_box(ctx, id, &own, &lc), side_box(ctx, id, &own, &rc));
                    // A straddler's old events are dropped on both sides (`finish` keeps
                    // one-sided references only); its new ones come in.
                    if !bl.is_empty() {
                        l.take(i, id, Some(&bl));
                    }
                    if !br.is_empty() {
                        r.take(i, id, Some(&br));
                    }
                }
            }
        }
        let (kl, kr) = distribute(&self.ev, &side, &l, &r);
        (l.finish(kl), r.finish(kr))
    }

    fn ids(&self) -> Vec<u32> {
        self.ids.clone()
    }

    fn refs(&self) -> Vec<PrimRef> {
        self.boxes()
            .into_iter()
            .zip(&self.ids)
            .map(|(bounds, &id)| PrimRef { id, bounds })
            .collect()
    }
}
