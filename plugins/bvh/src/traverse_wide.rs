//! Single-ray traversal of the wide format ([`WideBvh`]): one SIMD slab test for a node's
//! [`WIDTH`] children (a lane loop LLVM vectorises), the hit children visited nearest first
//! (sorted by entry distance, as Embree's `BVHNIntersector1` does), a far child skipped when
//! a closer hit was found since it was pushed, and four triangles tested at once per leaf
//! ([`Tri4`](crate::tri4::Tri4)).
//!
//! The slab test is [`crate::traverse`]'s, [`WIDTH`] lanes wide: near and far planes chosen
//! by the sign of the precomputed inverse direction, NaN (`0 * inf`) dropped by a
//! `select(x > acc, x, acc)` maximum, the exit padded by `1 + 2 gamma(3)` (Ize 2013).

use core::mem::MaybeUninit;

use kinetrace_engine::{Ray, TraversalStats};

use crate::build_binned::MAX_DEPTH;
use crate::traverse::{EXIT_PAD, back_slack, cull_bound};
use crate::tri4::BlockTest;
use crate::wide::{EMPTY_CHILD, LEAF_BIT, WIDTH, WideBvh, WideNode, child_bits, leaf_ref};

/// Entries a traversal stack may need: each level pushes at most `WIDTH - 1`.
const STACK: usize = (WIDTH - 1) * MAX_DEPTH;

/// A traversal stack that is not initialised. PERF: one walk per ray, so zeroing 1.5 KB of
/// stack per walk was a `memset` per ray and level (measured in e0fde41).
struct Stack<T: Copy> {
    entries: [MaybeUninit<T>; STACK],
}

impl<T: Copy> Stack<T> {
    #[inline(always)]
    fn new() -> Self {
        Self {
            entries: [const { MaybeUninit::uninit() }; STACK],
        }
    }

    /// Writes `x` at `*sp` and moves `sp` up.
    #[inline(always)]
    fn push(&mut self, sp: &mut usize, x: T) {
        self.entries[*sp] = MaybeUninit::new(x);
        *sp += 1;
    }

    /// Moves `sp` down (it is above 0) and reads the entry there.
    #[inline(always)]
    #[expect(
        unsafe_code,
        reason = "an uninitialised traversal stack, read below its top"
    )]
    fn pop(&mut self, sp: &mut usize) -> T {
        *sp -= 1;
        // SAFETY: every index below `sp` was written by `push` before `sp` passed it, and
        // `sp` only moves by `push` and `pop`, so entry `*sp` is initialised.
        unsafe { self.entries[*sp].assume_init() }
    }
}

/// The slab test's per-ray constants for a node's [`WIDTH`] boxes at once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WideSlab {
    origin: [f32; 3],
    inv_dir: [f32; 3],
    /// `inv_dir * (1 + 2 gamma(3))`: the exit distances' padding folded into the reciprocal,
    /// which bounds the rounding of `(b - o) * inv` just as well (four roundings, Ize 2013).
    inv_dir_far: [f32; 3],
    /// For each axis, the index in `WideNode::bounds` of the entry plane, then the exit.
    near: [usize; 3],
    far: [usize; 3],
    tnear: f32,
}

impl WideSlab {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let inv = ray.dir.recip();
        let near: [usize; 3] = core::array::from_fn(|a| 2 * a + usize::from(inv[a] < 0.0));
        Self {
            origin: ray.origin.to_array(),
            inv_dir: inv.to_array(),
            inv_dir_far: core::array::from_fn(|a| inv[a] * EXIT_PAD),
            near,
            far: near.map(|n| n ^ 1),
            tnear: ray.tnear,
        }
    }

    /// The constants of ray `i` of a packet, from the packet's own (the same values as
    /// [`WideSlab::new`] of that ray).
    ///
    /// PERF: not through a [`Ray`] rebuilt on the stack, read back by wider loads than the
    /// stores that made it (a store-forwarding stall per ray; measured in d6d1a2f).
    #[inline(always)]
    pub fn from_lane(p: &crate::packet::Packet, i: usize) -> Self {
        let inv: [f32; 3] = core::array::from_fn(|a| p.rays.inv[a].0[i]);
        let near: [usize; 3] = core::array::from_fn(|a| 2 * a + usize::from(inv[a] < 0.0));
        Self {
            origin: core::array::from_fn(|a| p.rays.o[a].0[i]),
            inv_dir: inv,
            inv_dir_far: core::array::from_fn(|a| p.inv_far[a].0[i]),
            near,
            far: near.map(|n| n ^ 1),
            tnear: p.rays.tnear.0[i],
        }
    }

    /// Whether the ray's range reaches back behind its origin (its exit slack is not 0).
    #[inline(always)]
    pub fn reaches_back(&self) -> bool {
        self.tnear < 0.0
    }

    /// Entry distances of the node's children and the bits of those entered within `tfar`.
    /// `BACK` adds the exit slack of a ray that reaches back behind its origin: a walk picks
    /// it once per ray ([`WideSlab::reaches_back`]), so rays with `tnear >= 0` pay nothing.
    ///
    /// The lanes are plain loops LLVM vectorises (one 256-bit operation per step at
    /// [`WIDTH`] 8 with AVX2 or AVX-512, two 128-bit ones with SSE2 or NEON). A maximum
    /// written `if x > acc { x } else { acc }` keeps `acc` where `x` is NaN (`0 * inf`, an
    /// axis-parallel ray on a box plane) and is one `maxps` on x86;
    /// `tests::edge::axis_parallel_rays_in_box_planes_and_edges_are_not_lost` pins the NaN
    /// case.
    #[inline(always)]
    pub fn enter<const BACK: bool>(&self, n: &WideNode, tfar: f32) -> ([f32; WIDTH], u32) {
        let b = &n.bounds;
        let mut tmin = [self.tnear; WIDTH];
        let mut tmax = [tfar; WIDTH];
        for a in 0..3 {
            let (near, far) = (&b[self.near[a]], &b[self.far[a]]);
            let (o, inv, invf) = (self.origin[a], self.inv_dir[a], self.inv_dir_far[a]);
            for l in 0..WIDTH {
                let tn = (near[l] - o) * inv;
                let tf = (far[l] - o) * invf;
                tmin[l] = if tn > tmin[l] { tn } else { tmin[l] };
                tmax[l] = if tf < tmax[l] { tf } else { tmax[l] };
            }
        }
        let slack = if BACK { back_slack(self.tnear) } else { 0.0 };
        let mut inside = [false; WIDTH];
        for l in 0..WIDTH {
            let hi = if BACK { tmax[l] + slack } else { tmax[l] };
            inside[l] = tmin[l] <= hi;
        }
        (tmin, child_bits(&inside))
    }
}

/// A closest hit in a [`WideBvh`]: `(t, u, v, input triangle index)`.
pub(crate) type WideHit = (f32, f32, f32, u32);

/// The children a ray entered at one node, nearest first.
///
/// PERF: distances and references in separate arrays, sorted by moving single 4-byte
/// elements: 8-byte swaps (of `(f32, u32)` pairs, or LLVM's merge of a pairwise `f32` `swap`)
/// stalled store-to-load forwarding at every inner node; filled in place, not returned by
/// value (measured in 0d3fb83).
struct Entered {
    dist: [f32; WIDTH],
    child: [u32; WIDTH],
    n: usize,
}

impl Entered {
    /// The children of `node` whose bit is set in `bits` (at least one), sorted.
    #[inline(always)]
    fn gather(&mut self, node: &WideNode, tmin: &[f32; WIDTH], bits: u32) {
        self.n = 0;
        for (i, (&ti, &ci)) in tmin.iter().zip(&node.child).enumerate() {
            // An empty slot's box (+inf to -inf) lets no finite ray in; a ray made NaN
            // (by a transform that overflows) may pass it, and must not walk into it.
            if bits & (1 << i) != 0 && ci != EMPTY_CHILD {
                self.dist[self.n] = ti;
                self.child[self.n] = ci;
                self.n += 1;
            }
        }
        // Insertion sort that moves single elements (no pairwise swaps, which LLVM merges
        // into 8-byte loads of just-stored 4-byte values).
        for i in 1..self.n {
            let (d, c) = (self.dist[i], self.child[i]);
            let mut j = i;
            while j > 0 && self.dist[j - 1] > d {
                self.dist[j] = self.dist[j - 1];
                self.child[j] = self.child[j - 1];
                j -= 1;
            }
            self.dist[j] = d;
            self.child[j] = c;
        }
    }
}

impl WideBvh {
    /// The closest hit of `ray` in the subtree of the child reference `start`, with the
    /// ray's constants already made (`slab` and `test` of `ray`, whose `tfar` may have
    /// changed since), counting into `c`.
    #[inline(always)]
    pub(crate) fn closest_with<T: BlockTest>(
        &self,
        start: u32,
        ray: &Ray,
        slab: &WideSlab,
        test: &T,
        stats: &mut TraversalStats,
    ) -> Option<WideHit> {
        let mut best: Option<WideHit> = None;
        let mut tris = 0u64;
        walk_closest_wide(
            &self.nodes,
            start,
            slab,
            ray,
            stats,
            #[inline(always)]
            |leaf, tfar| {
                let (block, count) = leaf_ref(leaf);
                let b = &self.blocks[block];
                tris += u64::from(count);
                if let Some((t, u, v, lane)) = test.intersect(b, count, *tfar) {
                    *tfar = t;
                    best = Some((t, u, v, b.ids[lane]));
                }
            },
        );
        stats.ray_tri_tests += tris;
        best
    }

    /// Whether anything lies on `ray` with `tnear < t <= ray.tfar` in the subtree of the
    /// child reference `start`, with the ray's constants already made, counting into `c`.
    #[inline(always)]
    pub(crate) fn occluded_with<T: BlockTest>(
        &self,
        start: u32,
        ray: &Ray,
        slab: &WideSlab,
        test: &T,
        stats: &mut TraversalStats,
    ) -> bool {
        let mut tris = 0u64;
        let found = walk_any_wide(
            &self.nodes,
            start,
            slab,
            ray,
            stats,
            #[inline(always)]
            |leaf| {
                let (block, count) = leaf_ref(leaf);
                tris += u64::from(count);
                test.occluded(&self.blocks[block], count, ray.tfar)
            },
        );
        stats.ray_tri_tests += tris;
        found
    }
}

/// Walks wide `nodes` front to back for the closest hit, from the child reference `start`
/// (a node index or a leaf reference; 0 is the root: a packet hands a subtree to the one ray
/// that entered it), with `slab` the constants of `ray`: `leaf(reference, tfar)` tests a
/// leaf and lowers `tfar` when it finds a closer hit. Nodes visited and box tests are
/// counted into `c` once at the end.
#[inline(always)]
pub(crate) fn walk_closest_wide(
    nodes: &[WideNode],
    start: u32,
    slab: &WideSlab,
    ray: &Ray,
    stats: &mut TraversalStats,
    leaf: impl FnMut(u32, &mut f32),
) {
    if slab.reaches_back() {
        walk_closest_n::<true>(nodes, start, slab, ray, stats, leaf);
    } else {
        walk_closest_n::<false>(nodes, start, slab, ray, stats, leaf);
    }
}

/// [`walk_closest_wide`] with the slab test's `BACK` chosen.
#[inline(always)]
fn walk_closest_n<const BACK: bool>(
    nodes: &[WideNode],
    start: u32,
    slab: &WideSlab,
    ray: &Ray,
    stats: &mut TraversalStats,
    mut leaf: impl FnMut(u32, &mut f32),
) {
    if nodes.is_empty() {
        return;
    }
    let (mut visited, mut boxes) = (0u64, 0u64);
    let mut tfar = ray.tfar;
    let mut cull = cull_bound(tfar);
    let mut stack = Stack::<(u32, f32)>::new();
    let mut entered = Entered {
        dist: [0.0; WIDTH],
        child: [0; WIDTH],
        n: 0,
    };
    let mut sp = 0usize;
    let mut cur = start;
    loop {
        visited += 1;
        if cur & LEAF_BIT == 0 {
            let node = &nodes[cur as usize];
            let (tmin, bits) = slab.enter::<BACK>(node, cull);
            boxes += WIDTH as u64;
            if bits != 0 {
                entered.gather(node, &tmin, bits);
                for k in (1..entered.n).rev() {
                    stack.push(&mut sp, (entered.child[k], entered.dist[k]));
                }
                cur = entered.child[0];
                continue;
            }
        } else {
            leaf(cur, &mut tfar);
            cull = cull_bound(tfar);
        }
        // Pop the next entry that a closer hit has not ruled out.
        loop {
            if sp == 0 {
                stats.nodes_visited += visited;
                stats.ray_box_tests += boxes;
                return;
            }
            let (r, d) = stack.pop(&mut sp);
            if d <= cull {
                cur = r;
                break;
            }
        }
    }
}

/// Walks wide `nodes` from the child reference `start` (with `slab` the constants of `ray`)
/// until `leaf(reference)` reports a hit; returns whether one did.
#[inline(always)]
pub(crate) fn walk_any_wide(
    nodes: &[WideNode],
    start: u32,
    slab: &WideSlab,
    ray: &Ray,
    stats: &mut TraversalStats,
    leaf: impl FnMut(u32) -> bool,
) -> bool {
    if slab.reaches_back() {
        walk_any_n::<true>(nodes, start, slab, ray, stats, leaf)
    } else {
        walk_any_n::<false>(nodes, start, slab, ray, stats, leaf)
    }
}

/// [`walk_any_wide`] with the slab test's `BACK` chosen.
#[inline(always)]
fn walk_any_n<const BACK: bool>(
    nodes: &[WideNode],
    start: u32,
    slab: &WideSlab,
    ray: &Ray,
    stats: &mut TraversalStats,
    mut leaf: impl FnMut(u32) -> bool,
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    let (mut visited, mut boxes) = (0u64, 0u64);
    let mut stack = Stack::<u32>::new();
    let mut entered = Entered {
        dist: [0.0; WIDTH],
        child: [0; WIDTH],
        n: 0,
    };
    let mut sp = 0usize;
    let mut cur = start;
    let cull = cull_bound(ray.tfar);
    let found = loop {
        visited += 1;
        if cur & LEAF_BIT == 0 {
            let node = &nodes[cur as usize];
            let (tmin, bits) = slab.enter::<BACK>(node, cull);
            boxes += WIDTH as u64;
            // PERF: nearest first for any-hit too: faster shadow rays than visiting the
            // children in lane order (measured in 0d3fb83).
            if bits != 0 {
                entered.gather(node, &tmin, bits);
                for k in (1..entered.n).rev() {
                    stack.push(&mut sp, entered.child[k]);
                }
                cur = entered.child[0];
                continue;
            }
        } else if leaf(cur) {
            break true;
        }
        if sp == 0 {
            break false;
        }
        cur = stack.pop(&mut sp);
    };
    stats.nodes_visited += visited;
    stats.ray_box_tests += boxes;
    found
}
