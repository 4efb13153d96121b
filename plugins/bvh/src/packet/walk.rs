//! The packet walk over a wide BVH (shared by object-space BVHs and the top level), and
//! the leaf work of both.
//!
//! Per node: one frustum test of the node's children ([`Frustum::test`]), then each surviving
//! child against the active rays ([`box_chunk`]); children are visited nearest first by the
//! frustum's entry bound, a popped entry keeps only the rays whose closest hit so far lies
//! beyond its entry bound (and is skipped when none is left), and an entry holding few rays
//! is finished by the single-ray walk.

use kinetrace_engine::TraversalStats;
use kinetrace_engine::lanes::blend;

use super::frustum::Frustum;
use super::kernels::{bits, box_chunk, box_chunk_octant, moller_trumbore_chunk, watertight_tri4};
use super::{CHUNKS, LANES, Mask, Packet, count};
use crate::build_binned::MAX_DEPTH;
use crate::traverse::CULL_PAD;
use crate::traverse_wide::WideSlab;
use crate::tri4::{BlockTest, MollerTrumbore4, Tri4, WatertightRay4};
use crate::wide::{EMPTY_CHILD, LEAF_BIT, WIDTH, WideBvh, WideNode, leaf_ref};

/// A traversal stack entry: child reference, the frustum's entry bound, the rays.
pub(crate) type Entry = (u32, f32, Mask);

/// An entry with at most this many rays is finished ray by ray with the single-ray walk.
pub(crate) const SINGLE_BELOW: u32 = 4;

/// A chunk with at most this many rays active at a leaf tests them one by one against the
/// leaf's four triangles at once ([`BlockTest`], the single-ray test): a chunk test costs
/// about as much for one ray as for sixteen, and a block test covers four triangles.
pub(crate) const SPARSE_LEAF: u32 = 4;

/// Entries a walk may need: each level leaves at most `WIDTH - 1` (it pushes up to `WIDTH`
/// and takes the nearest off again: `(WIDTH - 1) (MAX_DEPTH - 1) + WIDTH` at most).
pub(crate) const STACK: usize = (WIDTH - 1) * MAX_DEPTH + 1;

/// A walk's stack, kept between walks so it is allocated once per thread.
pub(crate) type Stack = Vec<Entry>;

/// A new, empty stack of [`STACK`] entries.
pub(crate) fn new_stack() -> Stack {
    vec![(0, 0.0, [0; CHUNKS]); STACK]
}

/// What a walk does at a leaf and with a ray left alone in a subtree.
pub(crate) trait Visitor {
    /// Any-hit walk: a ray stops at its first hit (its `tfar` set to `-inf`, so it enters
    /// nothing more, and its `prim` set, which is what says it is occluded: a ray may come
    /// with `tfar = -inf`).
    const ANY: bool;

    /// The leaf work of the level below: a two-level walk (the top level's) goes on into a
    /// subtree of another BVH at some of its leaves, on the same stack ([`Visitor::below`]).
    type Below: Below;

    /// Whether leaf reference `leaf`, reached by the rays of `m`, is a subtree of another
    /// BVH to walk within this walk: its child reference and the leaf work there (`None`:
    /// [`Visitor::leaf`] tests it; the default, for walks with no level below).
    #[inline(always)]
    fn below(
        &mut self,
        p: &Packet,
        leaf: u32,
        m: &Mask,
        stats: &mut TraversalStats,
    ) -> Option<(u32, Self::Below)> {
        let _ = (p, leaf, m, stats);
        None
    }

    /// Asks for leaf reference `leaf`'s data to be brought into the cache, as it goes onto
    /// the stack (the default: nothing).
    #[inline(always)]
    fn prefetch(&self, leaf: u32) {
        let _ = leaf;
    }

    /// Tests leaf reference `leaf` against the rays of `m` (`f`: the walk's frustum, which
    /// bounds every lane of `p`); returns the rays it finished (occluded, for any-hit walks;
    /// 0 otherwise).
    fn leaf(
        &mut self,
        p: &mut Packet,
        leaf: u32,
        m: &Mask,
        f: &Frustum,
        stats: &mut TraversalStats,
    ) -> u32;

    /// Walks the subtree of child reference `start` with ray `i` alone; returns 1 when that
    /// finished the ray (any-hit walks), else 0.
    fn single(&mut self, p: &mut Packet, start: u32, i: usize, stats: &mut TraversalStats) -> u32;
}

/// The leaf work of a level a two-level walk descends into, with that level's nodes.
pub(crate) trait Below: Visitor {
    /// The nodes of the BVH below (root first).
    fn nodes(&self) -> &[WideNode];
}

/// The level below a walk that has none (an object-space BVH's).
pub(crate) enum Nowhere {}

impl Visitor for Nowhere {
    const ANY: bool = false;
    type Below = Nowhere;

    fn leaf(
        &mut self,
        _: &mut Packet,
        _: u32,
        _: &Mask,
        _: &Frustum,
        _: &mut TraversalStats,
    ) -> u32 {
        match *self {}
    }

    fn single(&mut self, _: &mut Packet, _: u32, _: usize, _: &mut TraversalStats) -> u32 {
        match *self {}
    }
}

impl Below for Nowhere {
    fn nodes(&self) -> &[WideNode] {
        match *self {}
    }
}

/// Walks `nodes` (root first) from child reference `root` (0: the root) with the rays of `p`
/// set in `start`. `outer` is the frustum of a walk already under way with the same rays,
/// which bounds them still; without it the walk computes its own, of all of `p`'s lanes.
///
/// At a leaf that [`Visitor::below`] opens, the walk goes on in the other BVH's subtree with
/// the same rays, frustum and stack (the entries above the leaf's are that BVH's) and comes
/// back up when the stack falls to where it was: the top level's walk descends into the
/// BVHs of instances under the identity so.
///
/// PERF: one walk over both levels, not a walk of its own per leaf of an identity instance
/// (a call, its set-up, a copy of the rays' closest hits; measured in f317ceb). The walk
/// below shares the top level's frustum, which is costly to compute (measured in e90b2e2).
#[inline(always)]
#[expect(clippy::too_many_arguments, reason = "the walk's state, passed apart")]
pub(crate) fn walk<V: Visitor>(
    nodes: &[WideNode],
    root: u32,
    p: &mut Packet,
    start: Mask,
    outer: Option<&Frustum>,
    stack: &mut Stack,
    v: &mut V,
    stats: &mut TraversalStats,
) {
    let nc = p.rays.chunks;
    let mut remaining = count(&start, nc);
    if nodes.is_empty() || remaining == 0 {
        return;
    }
    let frustum = match outer {
        Some(f) => *f,
        None => Frustum::of(p),
    };
    // Rays that share their directions' signs meet each box's planes in one order.
    let octant = frustum.octant();
    let mut alive = start;
    // The level below while the walk is in it, with the stack height at which it was
    // entered.
    let mut below: Option<(usize, V::Below)> = None;
    let mut sp = 0usize;
    let (mut cur, mut m) = (root, start);
    let (mut visited, mut boxes) = (0u64, 0u64);
    'walk: loop {
        if count(&m, nc) <= SINGLE_BELOW {
            let mut done = 0;
            // PERF: `#[inline(always)]`: left to itself LLVM kept the closure (the whole
            // single-ray walk) out of line, compiled without the dispatched SIMD level's
            // features (baseline SSE2 on x86-64; measured in 175236b).
            match &mut below {
                Some((_, b)) => super::for_each(
                    &m,
                    nc,
                    #[inline(always)]
                    |i| done += b.single(p, cur, i, stats),
                ),
                None => super::for_each(
                    &m,
                    nc,
                    #[inline(always)]
                    |i| done += v.single(p, cur, i, stats),
                ),
            }
            if V::ANY && done > 0 {
                remaining -= done;
                if remaining == 0 {
                    break 'walk;
                }
                retire(p, &mut alive);
            }
        } else if cur & LEAF_BIT == 0 {
            visited += 1;
            let level = match &below {
                Some((_, b)) => b.nodes(),
                None => nodes,
            };
            let node = &level[cur as usize];
            let (tmin, fbits) = frustum.test(node);
            // The children some ray enters go straight onto the stack, kept farthest first
            // within this node's entries (by the frustum's entry bound; of equal bounds, the
            // earlier child nearer the top), and the nearest is taken off again.
            //
            // PERF: straight onto the stack, not through a local array of the children and
            // their masks (320 bytes), zeroed at every node visit (measured in af8e274).
            let base = sp;
            let mut b = fbits;
            while b != 0 {
                let i = b.trailing_zeros() as usize;
                b &= b - 1;
                let (cm, any) = match octant {
                    Some(axes) => {
                        let bx = octant_planes(node, i, axes);
                        child_rays(p, nc, &m, &bx, &mut boxes, box_chunk_octant)
                    }
                    None => {
                        let bx = core::array::from_fn(|j| node.bounds[j][i]);
                        child_rays(p, nc, &m, &bx, &mut boxes, box_chunk)
                    }
                };
                // An empty slot only when the rays are NaN (see `traverse_wide`'s gather).
                if any != 0 && node.child[i] != EMPTY_CHILD {
                    // PERF: the child's node or leaf block asked into the cache as it goes
                    // onto the stack (forest's BVHs are some 60 MB); nodes alone gained less
                    // (measured in 31f9b72).
                    let child = node.child[i];
                    if child & LEAF_BIT == 0 {
                        kinetrace_engine::simd::prefetch_read(&level[child as usize]);
                    } else {
                        match &below {
                            Some((_, b)) => b.prefetch(child),
                            None => v.prefetch(child),
                        }
                    }
                    push_in_order(stack, base, &mut sp, (child, tmin[i], cm));
                }
            }
            if sp > base {
                sp -= 1;
                (cur, m) = (stack[sp].0, stack[sp].2);
                continue;
            }
        } else {
            visited += 1;
            let done = match &mut below {
                Some((_, b)) => b.leaf(p, cur, &m, &frustum, stats),
                None => match v.below(p, cur, &m, stats) {
                    Some((r, b)) => {
                        below = Some((sp, b));
                        cur = r;
                        continue 'walk;
                    }
                    None => v.leaf(p, cur, &m, &frustum, stats),
                },
            };
            if V::ANY && done > 0 {
                remaining -= done;
                if remaining == 0 {
                    break 'walk;
                }
                retire(p, &mut alive);
            }
        }
        // Pop the next entry that still has a ray that may find something in it, with those
        // rays only.
        loop {
            if below.as_ref().is_some_and(|&(base, _)| sp == base) {
                below = None;
            }
            if sp == 0 {
                break 'walk;
            }
            sp -= 1;
            let (r, d, mut mm) = stack[sp];
            if still_wanted::<V>(p, nc, &mut mm, &alive, d) {
                (cur, m) = (r, mm);
                break;
            }
        }
    }
    stats.nodes_visited += visited;
    stats.ray_box_tests += boxes;
}

/// Child `i`'s planes as rays whose directions share the signs of the frustum's
/// [`Frustum::octant`] `[x, y, z]` meet them: `[entry x, exit x, entry y, ...]`.
#[inline(always)]
fn octant_planes(node: &WideNode, i: usize, [x, y, z]: [usize; 3]) -> [f32; 6] {
    let b = &node.bounds;
    [
        b[x][i],
        b[x ^ 1][i],
        b[y][i],
        b[y ^ 1][i],
        b[z][i],
        b[z ^ 1][i],
    ]
}

/// The rays of `m` (in its first `nc` chunks) that enter the box `bx` by `kernel`
/// ([`box_chunk`] or [`box_chunk_octant`]), chunk by chunk, and whether any does; counts
/// the box tests.
#[inline(always)]
fn child_rays(
    p: &Packet,
    nc: usize,
    m: &Mask,
    bx: &[f32; 6],
    boxes: &mut u64,
    kernel: impl Fn(&Packet, usize, &[f32; 6], u16) -> u16,
) -> (Mask, u16) {
    let mut cm = [0u16; CHUNKS];
    let mut any = 0u16;
    for k in 0..nc {
        if m[k] != 0 {
            *boxes += u64::from(m[k].count_ones());
            cm[k] = kernel(p, k, bx, m[k]);
            any |= cm[k];
        }
    }
    (cm, any)
}

/// Pushes `entry` among the entries above `base`, kept farthest first by their entry
/// bounds (of equal bounds, the one pushed earlier nearer the top).
#[inline(always)]
fn push_in_order(stack: &mut Stack, base: usize, sp: &mut usize, entry: (u32, f32, Mask)) {
    let mut j = *sp;
    while j > base && stack[j - 1].1 <= entry.1 {
        stack[j] = stack[j - 1];
        j -= 1;
    }
    stack[j] = entry;
    *sp += 1;
}

/// Keeps in a popped entry's rays `mm` (its first `nc` chunks) those that may still find
/// something in it (any-hit:
/// not yet occluded; closest-hit: their closest hit so far lies beyond its entry bound
/// `d`); whether any is left.
#[inline(always)]
fn still_wanted<V: Visitor>(p: &Packet, nc: usize, mm: &mut Mask, alive: &Mask, d: f32) -> bool {
    if V::ANY {
        for k in 0..nc {
            mm[k] &= alive[k];
        }
        !mm[..nc].iter().all(|&x| x == 0)
    } else {
        closer_than(p, mm, d)
    }
}

/// Clears from `alive` the rays an any-hit walk has finished (`tfar = -inf`).
#[inline(always)]
fn retire(p: &Packet, alive: &mut Mask) {
    for (k, a) in alive.iter_mut().enumerate().take(p.rays.chunks) {
        if *a != 0 {
            let tfar = p.rays.tfar.chunk(k);
            let done: [bool; LANES] = core::array::from_fn(|l| tfar[l] == f32::NEG_INFINITY);
            *a &= !bits(&done);
        }
    }
}

/// Drops from `m` the rays whose closest hit so far lies before `d` (they can find nothing
/// nearer in an entry whose rays enter no sooner than `d`); whether any is left. A NaN `d`
/// drops none.
///
/// PERF: ray by ray, not the entry dropped only when all of its rays had hit something
/// nearer (the largest `tfar` of its rays against `d`): fewer box tests (measured in 91f9398).
#[inline(always)]
fn closer_than(p: &Packet, m: &mut Mask, d: f32) -> bool {
    let mut any = 0u16;
    for (k, mk) in m.iter_mut().enumerate().take(p.rays.chunks) {
        if *mk != 0 {
            let t = p.rays.tfar.chunk(k);
            let before: [bool; LANES] = core::array::from_fn(|l| t[l] * CULL_PAD < d);
            *mk &= !bits(&before);
            any |= *mk;
        }
    }
    any != 0
}

/// A packet test of one triangle of a block against one chunk.
pub(crate) trait PacketTest: BlockTest {
    /// Tests the rays of chunk `c` in `active` against triangle `lane` of `tri` (input
    /// index `id`), records their hits (closest so far, or occlusion for `ANY`) and
    /// returns them.
    fn chunk<const ANY: bool>(
        p: &mut Packet,
        c: usize,
        tri: &Tri4,
        lane: usize,
        active: u16,
        id: u32,
    ) -> u16;
}

impl PacketTest for WatertightRay4 {
    #[inline(always)]
    fn chunk<const ANY: bool>(
        p: &mut Packet,
        c: usize,
        tri: &Tri4,
        lane: usize,
        active: u16,
        id: u32,
    ) -> u16 {
        watertight_tri4::<ANY>(p, c, tri, lane, active, id)
    }
}

impl PacketTest for MollerTrumbore4 {
    #[inline(always)]
    fn chunk<const ANY: bool>(
        p: &mut Packet,
        c: usize,
        tri: &Tri4,
        lane: usize,
        active: u16,
        id: u32,
    ) -> u16 {
        moller_trumbore_chunk::<ANY>(p, c, tri, lane, active, id)
    }
}

/// The leaf work of an object-space BVH: each triangle of the block against the rays.
pub(crate) struct TriangleLeaves<'a, T, const ANY: bool> {
    /// The wide BVH.
    pub wide: &'a WideBvh,
    /// The triangle test (only its type is used).
    pub test: core::marker::PhantomData<T>,
    /// The top-level instance the BVH is walked as, written to the `inst` of the rays
    /// whose closest hit it finds (closest-hit walks within the top level's), if any.
    pub inst: Option<u32>,
}

impl<T: PacketTest, const ANY: bool> Visitor for TriangleLeaves<'_, T, ANY> {
    const ANY: bool = ANY;
    type Below = Nowhere;

    #[inline(always)]
    fn prefetch(&self, leaf: u32) {
        if let Some(b) = self.wide.blocks.get(leaf_ref(leaf).0) {
            kinetrace_engine::simd::prefetch_read(b);
        }
    }

    #[inline(always)]
    fn leaf(
        &mut self,
        p: &mut Packet,
        leaf: u32,
        m: &Mask,
        _: &Frustum,
        stats: &mut TraversalStats,
    ) -> u32 {
        let (block, n) = leaf_ref(leaf);
        let b = &self.wide.blocks[block];
        let mut done = 0u32;
        let mut tris = 0u64;
        for (k, &mk) in m.iter().enumerate().take(p.rays.chunks) {
            if mk == 0 {
                continue;
            }
            if mk.count_ones() <= SPARSE_LEAF {
                tris += u64::from(mk.count_ones()) * u64::from(n);
                // Ray by ray, the block's triangles four at a time.
                let mut bits = mk;
                while bits != 0 {
                    let i = k * LANES + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let test = T::from_lane(p, i);
                    if ANY {
                        if test.occluded(b, n, p.rays.tfar.0[i]) {
                            p.rays.tfar.0[i] = f32::NEG_INFINITY;
                            p.rays.prim.0[i] = b.ids[0];
                            done += 1;
                        }
                    } else if let Some((t, u, v, lane)) = test.intersect(b, n, p.rays.tfar.0[i]) {
                        p.rays.tfar.0[i] = t;
                        p.rays.u.0[i] = u;
                        p.rays.v.0[i] = v;
                        p.rays.prim.0[i] = b.ids[lane];
                        if let Some(k) = self.inst {
                            p.inst.0[i] = k;
                        }
                    }
                }
                continue;
            }
            let mut mk = mk;
            let mut found = 0u16;
            for lane in 0..n as usize {
                if mk == 0 {
                    break;
                }
                tris += u64::from(mk.count_ones());
                let hit = T::chunk::<ANY>(p, k, b, lane, mk, b.ids[lane]);
                if ANY && hit != 0 {
                    done += hit.count_ones();
                    mk &= !hit;
                }
                found |= hit;
            }
            if let Some(inst) = self.inst
                && !ANY
                && found != 0
            {
                let ids = p.inst.chunk_mut(k);
                *ids = blend(found, &[inst; LANES], ids);
            }
        }
        stats.ray_tri_tests += tris;
        done
    }

    #[inline(always)]
    fn single(&mut self, p: &mut Packet, start: u32, i: usize, stats: &mut TraversalStats) -> u32 {
        // The constants come from the packet's lanes; the ray itself only gives `tfar`.
        let ray = p.ray(i);
        let (slab, test) = (WideSlab::from_lane(p, i), T::from_lane(p, i));
        if ANY {
            if self.wide.occluded_with(start, &ray, &slab, &test, stats) {
                p.rays.tfar.0[i] = f32::NEG_INFINITY;
                p.rays.prim.0[i] = 0;
                return 1;
            }
        } else if let Some((t, u, v, prim)) =
            self.wide.closest_with(start, &ray, &slab, &test, stats)
        {
            p.rays.tfar.0[i] = t;
            p.rays.u.0[i] = u;
            p.rays.v.0[i] = v;
            p.rays.prim.0[i] = prim;
            if let Some(k) = self.inst {
                p.inst.0[i] = k;
            }
        }
        0
    }
}
