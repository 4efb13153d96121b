//! Single-ray traversal of the 4-wide format ([`Bvh4`]): one SIMD slab test for a node's four
//! children (glam `Vec4`, SSE on x86-64), the hit children visited nearest first (sorted by
//! entry distance, as Embree's `BVHNIntersector1` does), a far child skipped when a closer
//! hit was found since it was pushed, and four triangles tested at once per leaf ([`Tri4`](crate::tri4::Tri4)).
//!
//! The slab test is [`crate::traverse`]'s, four lanes wide: near and far planes chosen by the
//! sign of the precomputed inverse direction, NaN (`0 * inf`) dropped by a
//! `select(x > acc, x, acc)` maximum, the exit padded by `1 + 2 gamma(3)` (Ize 2013).

use core::mem::MaybeUninit;

use glam::{BVec4A, Vec4};
use kinetrace_engine::{Ray, TraversalStats};

use crate::build_binned::MAX_DEPTH;
use crate::traverse::{EXIT_PAD, back_slack};
use crate::tri4::BlockTest;
use crate::wide::{Bvh4, Bvh4Node, LEAF_BIT, leaf_ref};

/// Entries a traversal stack may need: each level pushes at most three.
const STACK: usize = 3 * MAX_DEPTH;

/// A traversal stack that is not initialised: one walk per ray, so zeroing 1.5 KB of stack
/// per walk cost 11 % of single-ray time (a `memset` per ray and level).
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

/// The slab test's per-ray constants for four boxes at once.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SlabRay4 {
    origin: [Vec4; 3],
    inv_dir: [Vec4; 3],
    /// `inv_dir * (1 + 2 gamma(3))`: the exit distances' padding folded into the reciprocal,
    /// which bounds the rounding of `(b - o) * inv` just as well (four roundings, Ize 2013).
    inv_dir_far: [Vec4; 3],
    /// For each axis, the index in `Bvh4Node::bounds` of the entry plane, then the exit.
    near: [usize; 3],
    far: [usize; 3],
    tnear: Vec4,
}

impl SlabRay4 {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let inv = ray.dir.recip();
        let near: [usize; 3] = core::array::from_fn(|a| 2 * a + usize::from(inv[a] < 0.0));
        Self {
            origin: core::array::from_fn(|a| Vec4::splat(ray.origin[a])),
            inv_dir: core::array::from_fn(|a| Vec4::splat(inv[a])),
            inv_dir_far: core::array::from_fn(|a| Vec4::splat(inv[a] * EXIT_PAD)),
            near,
            far: near.map(|n| n ^ 1),
            tnear: Vec4::splat(ray.tnear),
        }
    }

    /// The constants of ray `i` of a packet, from the packet's own (the same values as
    /// [`SlabRay4::new`] of that ray).
    ///
    /// PERF: a packet's lone ray was rebuilt as a [`Ray`] on the stack and read back by
    /// wider loads than the stores that made it (a store-forwarding stall per ray).
    #[inline(always)]
    pub fn from_lane(p: &crate::packet::Packet, i: usize) -> Self {
        let inv: [f32; 3] = core::array::from_fn(|a| p.inv[a].0[i]);
        let near: [usize; 3] = core::array::from_fn(|a| 2 * a + usize::from(inv[a] < 0.0));
        Self {
            origin: core::array::from_fn(|a| Vec4::splat(p.o[a].0[i])),
            inv_dir: core::array::from_fn(|a| Vec4::splat(inv[a])),
            inv_dir_far: core::array::from_fn(|a| Vec4::splat(p.inv_far[a].0[i])),
            near,
            far: near.map(|n| n ^ 1),
            tnear: Vec4::splat(p.tnear.0[i]),
        }
    }

    /// Whether the ray's range reaches back behind its origin (its exit slack is not 0).
    #[inline(always)]
    pub fn reaches_back(&self) -> bool {
        self.tnear.x < 0.0
    }

    /// Entry distances of the four children and the mask of those entered within `tfar`.
    /// `BACK` adds the exit slack of a ray that reaches back behind its origin: a walk picks
    /// it once per ray ([`SlabRay4::reaches_back`]), so rays with `tnear >= 0` pay nothing.
    #[inline(always)]
    pub fn enter<const BACK: bool>(&self, n: &Bvh4Node, tfar: f32) -> (Vec4, BVec4A) {
        let b = &n.bounds;
        let mut tmin = self.tnear;
        let mut tmax = Vec4::splat(tfar);
        for a in 0..3 {
            let tn = (b[self.near[a]] - self.origin[a]) * self.inv_dir[a];
            let tf = (b[self.far[a]] - self.origin[a]) * self.inv_dir_far[a];
            tmin = max_keep(tn, tmin);
            tmax = min_keep(tf, tmax);
        }
        let tmax = if BACK {
            tmax + Vec4::splat(back_slack(self.tnear.x))
        } else {
            tmax
        };
        (tmin, tmin.cmple(tmax))
    }
}

/// `max(x, acc)` lane by lane, keeping `acc` where `x` is NaN.
///
/// PERF: on x86 this is one `maxps`, which returns its second operand when either is NaN
/// (glam's `Vec4::max(self, rhs)` is `_mm_max_ps(self, rhs)`); the portable `select` costs a
/// compare and a blend (three instructions on SSE2), about 8 % of shadow-ray throughput.
/// `tests::edge::axis_parallel_rays_in_box_planes_and_edges_are_not_lost` pins the NaN case.
#[inline(always)]
fn max_keep(x: Vec4, acc: Vec4) -> Vec4 {
    #[cfg(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    ))]
    {
        x.max(acc)
    }
    #[cfg(not(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    )))]
    {
        Vec4::select(x.cmpgt(acc), x, acc)
    }
}

/// `min(x, acc)` lane by lane, keeping `acc` where `x` is NaN (see [`max_keep`]).
#[inline(always)]
fn min_keep(x: Vec4, acc: Vec4) -> Vec4 {
    #[cfg(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    ))]
    {
        x.min(acc)
    }
    #[cfg(not(all(
        any(target_arch = "x86", target_arch = "x86_64"),
        target_feature = "sse2"
    )))]
    {
        Vec4::select(x.cmplt(acc), x, acc)
    }
}

/// A closest hit in a [`Bvh4`]: `(t, u, v, input triangle index)`.
pub(crate) type WideHit = (f32, f32, f32, u32);

/// The children a ray entered at one node, nearest first.
///
/// PERF (dragon, one thread): distances and references live in separate arrays and the sort
/// moves single 4-byte elements. An array of `(f32, u32)` pairs written half by half and then
/// swapped as 8-byte words stalled store-to-load forwarding on every inner node; so did a
/// pairwise `swap` of adjacent `f32`s (LLVM merges it into one 8-byte load): fixing both gave
/// 13 % more primary rays per second. Returning the entries by value cost 30 %.
struct Entered {
    dist: [f32; 4],
    child: [u32; 4],
    n: usize,
}

impl Entered {
    /// The children of `node` whose bit is set in `bits` (at least one), sorted.
    #[inline(always)]
    fn gather(&mut self, node: &Bvh4Node, tmin: Vec4, bits: u32) {
        let t = tmin.to_array();
        self.n = 0;
        for (i, (&ti, &ci)) in t.iter().zip(&node.child).enumerate() {
            if bits & (1 << i) != 0 {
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

impl Bvh4 {
    /// The closest hit of `ray` in the subtree of the child reference `start`, with the
    /// ray's constants already made (`slab` and `test` of `ray`, whose `tfar` may have
    /// changed since), counting into `c`.
    #[inline(always)]
    pub(crate) fn closest_with<T: BlockTest>(
        &self,
        start: u32,
        ray: &Ray,
        slab: &SlabRay4,
        test: &T,
        c: &mut TraversalStats,
    ) -> Option<WideHit> {
        let mut best: Option<WideHit> = None;
        let mut tris = 0u64;
        walk_closest4_slab(
            &self.nodes,
            start,
            slab,
            ray,
            c,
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
        c.ray_tri_tests += tris;
        best
    }

    /// Whether anything lies on `ray` with `tnear < t <= ray.tfar` in the subtree of the
    /// child reference `start`, with the ray's constants already made, counting into `c`.
    #[inline(always)]
    pub(crate) fn occluded_with<T: BlockTest>(
        &self,
        start: u32,
        ray: &Ray,
        slab: &SlabRay4,
        test: &T,
        c: &mut TraversalStats,
    ) -> bool {
        let mut tris = 0u64;
        let found = walk_any4_slab(
            &self.nodes,
            start,
            slab,
            ray,
            c,
            #[inline(always)]
            |leaf| {
                let (block, count) = leaf_ref(leaf);
                tris += u64::from(count);
                test.occluded(&self.blocks[block], count, ray.tfar)
            },
        );
        c.ray_tri_tests += tris;
        found
    }
}

/// Walks 4-wide `nodes` front to back for the closest hit, from the child reference `start`
/// (a node index or a leaf reference; 0 is the root: a packet hands a subtree to the one ray
/// that entered it), with `slab` the constants of `ray`: `leaf(reference, tfar)` tests a
/// leaf and lowers `tfar` when it finds a closer hit. Nodes visited and box tests are
/// counted into `c` once at the end.
#[inline(always)]
pub(crate) fn walk_closest4_slab(
    nodes: &[Bvh4Node],
    start: u32,
    slab: &SlabRay4,
    ray: &Ray,
    c: &mut TraversalStats,
    leaf: impl FnMut(u32, &mut f32),
) {
    if slab.reaches_back() {
        walk_closest4::<true>(nodes, start, slab, ray, c, leaf);
    } else {
        walk_closest4::<false>(nodes, start, slab, ray, c, leaf);
    }
}

/// [`walk_closest4_slab`] with the slab test's `BACK` chosen.
#[inline(always)]
fn walk_closest4<const BACK: bool>(
    nodes: &[Bvh4Node],
    start: u32,
    slab: &SlabRay4,
    ray: &Ray,
    c: &mut TraversalStats,
    mut leaf: impl FnMut(u32, &mut f32),
) {
    if nodes.is_empty() {
        return;
    }
    let (mut visited, mut boxes) = (0u64, 0u64);
    let mut tfar = ray.tfar;
    let mut stack = Stack::<(u32, f32)>::new();
    let mut entered = Entered {
        dist: [0.0; 4],
        child: [0; 4],
        n: 0,
    };
    let mut sp = 0usize;
    let mut cur = start;
    loop {
        visited += 1;
        if cur & LEAF_BIT == 0 {
            let node = &nodes[cur as usize];
            let (tmin, mask) = slab.enter::<BACK>(node, tfar);
            boxes += 4;
            let bits = mask.bitmask();
            if bits != 0 {
                entered.gather(node, tmin, bits);
                for k in (1..entered.n).rev() {
                    stack.push(&mut sp, (entered.child[k], entered.dist[k]));
                }
                cur = entered.child[0];
                continue;
            }
        } else {
            leaf(cur, &mut tfar);
        }
        // Pop the next entry that a closer hit has not ruled out.
        loop {
            if sp == 0 {
                c.nodes_visited += visited;
                c.ray_box_tests += boxes;
                return;
            }
            let (r, d) = stack.pop(&mut sp);
            if d <= tfar {
                cur = r;
                break;
            }
        }
    }
}

/// Walks 4-wide `nodes` from the child reference `start` (with `slab` the constants of `ray`)
/// until `leaf(reference)` reports a hit; returns whether one did.
#[inline(always)]
pub(crate) fn walk_any4_slab(
    nodes: &[Bvh4Node],
    start: u32,
    slab: &SlabRay4,
    ray: &Ray,
    c: &mut TraversalStats,
    leaf: impl FnMut(u32) -> bool,
) -> bool {
    if slab.reaches_back() {
        walk_any4::<true>(nodes, start, slab, ray, c, leaf)
    } else {
        walk_any4::<false>(nodes, start, slab, ray, c, leaf)
    }
}

/// [`walk_any4_slab`] with the slab test's `BACK` chosen.
#[inline(always)]
fn walk_any4<const BACK: bool>(
    nodes: &[Bvh4Node],
    start: u32,
    slab: &SlabRay4,
    ray: &Ray,
    c: &mut TraversalStats,
    mut leaf: impl FnMut(u32) -> bool,
) -> bool {
    if nodes.is_empty() {
        return false;
    }
    let (mut visited, mut boxes) = (0u64, 0u64);
    let mut stack = Stack::<u32>::new();
    let mut entered = Entered {
        dist: [0.0; 4],
        child: [0; 4],
        n: 0,
    };
    let mut sp = 0usize;
    let mut cur = start;
    let found = loop {
        visited += 1;
        if cur & LEAF_BIT == 0 {
            let node = &nodes[cur as usize];
            let (tmin, mask) = slab.enter::<BACK>(node, ray.tfar);
            boxes += 4;
            // PERF: nearest first for any-hit too: 20 % more shadow rays per second on
            // dragon than visiting the children in lane order.
            let bits = mask.bitmask();
            if bits != 0 {
                entered.gather(node, tmin, bits);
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
    c.nodes_visited += visited;
    c.ray_box_tests += boxes;
    found
}
