//! Binned SAH construction (Wald 2007, "On fast construction of SAH-based bounding volume
//! hierarchies"): at every node the primitive centroids are binned along all three axes, the
//! bin boundaries are scored with the surface area heuristic (Goldsmith and Salmon 1987;
//! MacDonald and Booth 1990), and the primitive references are partitioned in place. There is
//! no presort and no allocation per node: the references and the node slots are split into
//! disjoint sub-slices, so subtrees above [`BvhSettings::parallel_threshold`] are built with
//! `rayon::join` and the largest nodes bin their primitives in parallel chunks.
//!
//! Each subtree of `n` primitives owns exactly `2 (n - 1)` node slots (what a tree of
//! one-primitive leaves would use); slots left over by larger leaves are squeezed out by one
//! depth-first pass at the end, which also lays the nodes out in their final order.

use glam::Vec3A;
use rayon::prelude::*;

use crate::node::{BvhNode, NodePair, PAD_NODE};
use crate::quality::sah_ratio;
use crate::settings::BvhSettings;
use kinetrace_engine::Aabb;

/// Most bins per axis any preset may ask for.
pub const MAX_BINS: usize = 32;

/// Deepest tree the builder makes: traversal stacks hold this many entries.
pub const MAX_DEPTH: usize = 64;

/// Chunk size of parallel binning.
const BIN_CHUNK: usize = 16 * 1024;

/// A box with SIMD-friendly corners: the builder's working type.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bounds {
    pub min: Vec3A,
    pub max: Vec3A,
}

impl Bounds {
    pub const EMPTY: Self = Self {
        min: Vec3A::INFINITY,
        max: Vec3A::NEG_INFINITY,
    };

    #[inline]
    pub fn union(self, o: Self) -> Self {
        Self {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    #[inline]
    pub fn grow(self, p: Vec3A) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// Half the surface area; callers only ask for non-empty boxes.
    #[inline]
    pub fn half_area(self) -> f32 {
        let e = self.max - self.min;
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    /// Half area that is 0 for empty boxes (whose extent is negative).
    #[inline]
    fn safe_half_area(self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    /// A node's box.
    #[inline(always)]
    pub fn of_node(n: &BvhNode) -> Self {
        Self {
            min: n.min_a(),
            max: n.max_a(),
        }
    }

    pub fn to_aabb(self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }

    /// The box of `p`'s corners; a primitive with a non-finite corner gets the point box at
    /// the origin, so that it never poisons a node box with NaN (it can never be hit either).
    #[inline]
    pub fn of_points(p: &[glam::Vec3]) -> Self {
        let b = p.iter().fold(Self::EMPTY, |b, &q| b.grow(q.into()));
        if b.min.is_finite() && b.max.is_finite() {
            b
        } else {
            Self {
                min: Vec3A::ZERO,
                max: Vec3A::ZERO,
            }
        }
    }
}

/// What the recursive build produces: the nodes in their holey slots (each subtree of `n`
/// primitives owns `2 (n - 1)` slots, not all used), the SAH ratio per slot, how many inner
/// nodes there are, and the primitive order (leaf `i`'s primitives are
/// `order[left_first..left_first + prim_count]`).
pub(crate) struct Holey {
    pub slots: Vec<BvhNode>,
    pub ratios: Vec<f32>,
    pub inner: u32,
    pub order: Vec<u32>,
}

impl Holey {
    /// The nodes in their final depth-first layout, and their ratios.
    pub fn compact(&self) -> (Vec<NodePair>, Vec<f32>) {
        if self.slots.is_empty() {
            return (Vec::new(), Vec::new());
        }
        compact(&self.slots, &self.ratios, 1 + self.inner)
    }
}

/// How the SAH counts a leaf's primitives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum LeafCost {
    /// In blocks of four (triangles, tested four at a time).
    Blocks,
    /// One by one (instances, each a transform and a traversal of its own).
    Each,
}

/// Builds a BVH over primitive boxes.
pub(crate) fn build(mut prims: Vec<Bounds>, settings: &BvhSettings, leaves: LeafCost) -> Holey {
    let n = prims.len();
    if n == 0 {
        return Holey {
            slots: Vec::new(),
            ratios: Vec::new(),
            inner: 0,
            order: Vec::new(),
        };
    }
    assert!(
        n < (u32::MAX / 2) as usize,
        "too many primitives for u32 node indices"
    );
    let mut ids: Vec<u32> = (0..n as u32).collect();
    let (bounds, cbounds) = root_bounds(&prims, settings);
    // Slot 0 the root, slot 1 padding, then the root's 2 (n - 1) slots.
    let mut slots = vec![BvhNode::default(); 2 * n];
    let mut slot_ratios = vec![0.0f32; 2 * n];
    let (root, rest) = slots.split_at_mut(2);
    let (root_ratio, rest_ratios) = slot_ratios.split_at_mut(2);
    let task = Task {
        prims: &mut prims,
        ids: &mut ids,
        first: 0,
        bounds,
        cbounds,
        depth: 0,
    };
    let region = Region {
        nodes: rest,
        ratios: rest_ratios,
        first: 2,
    };
    let ctx = Ctx::new(settings, leaves);
    let inner = build_node(&ctx, task, &mut root[0], &mut root_ratio[0], region);
    Holey {
        slots,
        ratios: slot_ratios,
        inner,
        order: ids,
    }
}

/// The box of all primitives and the box of their doubled centroids.
fn root_bounds(prims: &[Bounds], settings: &BvhSettings) -> (Bounds, Bounds) {
    let fold = |(b, c): (Bounds, Bounds), p: &Bounds| (b.union(*p), c.grow(p.min + p.max));
    let merge =
        |(b0, c0): (Bounds, Bounds), (b1, c1): (Bounds, Bounds)| (b0.union(b1), c0.union(c1));
    let empty = (Bounds::EMPTY, Bounds::EMPTY);
    if prims.len() >= settings.parallel_binning_threshold as usize {
        prims
            .par_chunks(BIN_CHUNK)
            .map(|c| c.iter().fold(empty, fold))
            .reduce(|| empty, merge)
    } else {
        prims.iter().fold(empty, fold)
    }
}

/// Settings turned into the numbers the inner loop wants.
struct Ctx {
    bins: usize,
    max_leaf: usize,
    traversal: f32,
    intersection: f32,
    parallel: usize,
    parallel_binning: usize,
    block_shift: u32,
}

impl Ctx {
    fn new(s: &BvhSettings, leaves: LeafCost) -> Self {
        Self {
            bins: (s.bins as usize).clamp(2, MAX_BINS),
            max_leaf: (s.max_leaf_size as usize).clamp(1, 4),
            traversal: s.traversal_cost,
            intersection: s.intersection_cost,
            parallel: (s.parallel_threshold as usize).max(2),
            parallel_binning: (s.parallel_binning_threshold as usize).max(BIN_CHUNK),
            block_shift: match leaves {
                LeafCost::Blocks => LEAF_BLOCK_SHIFT,
                LeafCost::Each => 0,
            },
        }
    }
}

/// The primitives of one node: a sub-slice of the references, starting at index `first`.
struct Task<'a> {
    prims: &'a mut [Bounds],
    ids: &'a mut [u32],
    first: u32,
    bounds: Bounds,
    /// Box of the doubled centroids `min + max`.
    cbounds: Bounds,
    depth: usize,
}

/// The node slots a subtree may use for its descendants, starting at index `first`.
struct Region<'a> {
    nodes: &'a mut [BvhNode],
    ratios: &'a mut [f32],
    first: u32,
}

/// Builds the subtree of `task` into `node` (its own slot) and `region` (its descendants);
/// returns how many inner nodes it made.
fn build_node(
    ctx: &Ctx,
    task: Task<'_>,
    node: &mut BvhNode,
    ratio: &mut f32,
    region: Region<'_>,
) -> u32 {
    let n = task.prims.len();
    let aabb = task.bounds.to_aabb();
    let Some(split) = choose_split(ctx, &task) else {
        *node = BvhNode::leaf(aabb, task.first, n as u32);
        *ratio = leaf_ratio(aabb.half_area(), task.prims.iter().copied());
        return 0;
    };
    let (left, right) = apply_split(task, split);
    // The monitor recomputes this from the node boxes after a refit (`quality::measure`),
    // with the same half areas, so an unchanged tree measures exactly as it was built.
    *ratio = sah_ratio(
        aabb.half_area(),
        left.bounds.to_aabb().half_area(),
        right.bounds.to_aabb().half_area(),
    );
    *node = BvhNode::inner(aabb, region.first);

    let nl = left.prims.len();
    let (pair, rest) = region.nodes.split_at_mut(2);
    let (pair_ratio, rest_ratio) = region.ratios.split_at_mut(2);
    let (lnodes, rnodes) = rest.split_at_mut(2 * (nl - 1));
    let (lratios, rratios) = rest_ratio.split_at_mut(2 * (nl - 1));
    let lregion = Region {
        nodes: lnodes,
        ratios: lratios,
        first: region.first + 2,
    };
    let rregion = Region {
        nodes: rnodes,
        ratios: rratios,
        first: region.first + 2 + 2 * (nl as u32 - 1),
    };
    let (lnode, rnode) = pair.split_at_mut(1);
    let (lratio, rratio) = pair_ratio.split_at_mut(1);
    let parallel = n >= ctx.parallel;
    let build_left = || build_node(ctx, left, &mut lnode[0], &mut lratio[0], lregion);
    let build_right = || build_node(ctx, right, &mut rnode[0], &mut rratio[0], rregion);
    let (a, b) = if parallel {
        rayon::join(build_left, build_right)
    } else {
        (build_left(), build_right())
    };
    1 + a + b
}

/// A leaf's ratio `SA(leaf) / (sum of SA(primitive))`, the inner nodes' ratio with the
/// primitives in the place of the children (1 when they have no area): how tightly the
/// primitives fill their leaf. A restructure compares it with the build's to tell whether
/// the leaf's primitives drifted apart.
pub(crate) fn leaf_ratio(leaf_half_area: f32, prims: impl IntoIterator<Item = Bounds>) -> f32 {
    let sum = prims.into_iter().fold(0.0f32, |s, p| s + p.half_area());
    sah_ratio(leaf_half_area, sum, 0.0)
}

/// How a node is split.
#[derive(Clone, Copy, Debug)]
enum Split {
    /// Primitives whose centroid bin on `axis` is below `bin` go left.
    Binned {
        axis: usize,
        bin: usize,
        origin: f32,
        scale: f32,
        bins: usize,
        left: Bounds,
        right: Bounds,
    },
    /// The first half of the index range goes left.
    Middle,
}

/// The SAH's choice for a node, or `None` for a leaf.
fn choose_split(ctx: &Ctx, task: &Task<'_>) -> Option<Split> {
    let n = task.prims.len();
    if n == 1 || (n <= ctx.max_leaf && n <= 1 << ctx.block_shift && one_block_stays(ctx, task)) {
        return None;
    }
    let log2n = usize::BITS - (n - 1).leading_zeros();
    if task.depth + log2n as usize + 1 >= MAX_DEPTH {
        // Median splits from here on keep the tree within the traversal stack.
        return Some(Split::Middle);
    }
    let extent = task.cbounds.max - task.cbounds.min;
    if extent.max_element() <= 0.0 || !extent.is_finite() {
        return (n > ctx.max_leaf).then_some(Split::Middle);
    }
    let nbins = ctx.bins.min(4 + n / 4);
    // An axis whose centroids coincide, or whose extent is so small that the scale
    // overflows, is not binned (all of its primitives fall into bin 0).
    let scale = Vec3A::splat(nbins as f32 * (1.0 - 1e-6)) / extent;
    let scale = Vec3A::select(
        extent.cmpgt(Vec3A::ZERO) & scale.is_finite_mask(),
        scale,
        Vec3A::ZERO,
    );
    let (axis, bin, cost, left, right) =
        match bin_and_score(ctx, task.prims, task.cbounds.min, scale, nbins) {
            Some(best) => best,
            None => return (n > ctx.max_leaf).then_some(Split::Middle),
        };
    let split_cost =
        ctx.traversal + ctx.intersection * cost / task.bounds.half_area().max(f32::MIN_POSITIVE);
    let leaf_cost = ctx.intersection * blocks(n as u32, ctx.block_shift);
    if n <= ctx.max_leaf && leaf_cost <= split_cost {
        return None;
    }
    Some(Split::Binned {
        axis,
        bin,
        origin: task.cbounds.min[axis],
        scale: scale[axis],
        bins: nbins,
        left,
        right,
    })
}

/// Whether a node of at most one leaf block is a leaf whatever split binning would find.
///
/// As a leaf it costs `C_i`. A split costs `C_t + C_i (A_L + A_R) / A`, and one child holds
/// the primitive with the largest box, the other at least the one with the smallest, so
/// `A_L + A_R >= a_max + a_min`: when `C_t + C_i (a_max + a_min) / A >= C_i` no split pays.
/// That holds for the leaves of a dense mesh (neighbouring triangles fill their leaf's box),
/// so only sparse leaves are binned. PERF: skipping the binning shortens the build; sparse
/// leaves (explode.glb's fragments, tiny triangles in a box far larger) need it, as leaves
/// of four they cost many more triangle tests per ray (measured in 0d3fb83 and a658dcc).
#[inline]
fn one_block_stays(ctx: &Ctx, task: &Task<'_>) -> bool {
    let (lo, hi) = task
        .prims
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(lo, hi), p| {
            let a = p.half_area();
            (lo.min(a), hi.max(a))
        });
    let whole = task.bounds.half_area();
    ctx.traversal * whole + ctx.intersection * (lo + hi) >= ctx.intersection * whole
}

/// One centroid bin: the box of its primitives.
#[derive(Clone, Copy)]
struct Bin {
    bounds: Bounds,
}

/// Centroid bins along the three axes, and the sweep's right-hand areas. Reused across
/// nodes (one per thread), because clearing and copying 3.5 KiB per node would cost more
/// than binning a small node.
#[derive(Clone, Copy)]
struct Bins {
    bins: [[Bin; MAX_BINS]; 3],
    /// A second set for every other primitive, merged into `bins` after binning.
    shadow: [[Bounds; MAX_BINS]; 3],
    counts: [[u32; MAX_BINS]; 3],
    r_area: [f32; MAX_BINS],
    r_count: [u32; MAX_BINS],
}

impl Bins {
    const EMPTY: Self = Self {
        bins: [[Bin {
            bounds: Bounds::EMPTY,
        }; MAX_BINS]; 3],
        shadow: [[Bounds::EMPTY; MAX_BINS]; 3],
        counts: [[0; MAX_BINS]; 3],
        r_area: [0.0; MAX_BINS],
        r_count: [0; MAX_BINS],
    };

    /// Clears the first `nbins` bins of every axis.
    fn clear(&mut self, nbins: usize) {
        for a in 0..3 {
            self.bins[a][..nbins].fill(Bin {
                bounds: Bounds::EMPTY,
            });
            self.shadow[a][..nbins].fill(Bounds::EMPTY);
            self.counts[a][..nbins].fill(0);
        }
    }

    fn merge(&mut self, o: &Bins, nbins: usize) {
        for a in 0..3 {
            for i in 0..nbins {
                self.bins[a][i].bounds = self.bins[a][i].bounds.union(o.bins[a][i].bounds);
                self.counts[a][i] += o.counts[a][i];
            }
        }
    }

    /// Adds `prims` to the (cleared) bins.
    fn add(&mut self, prims: &[Bounds], origin: Vec3A, scale: Vec3A, nbins: usize) {
        let last = Vec3A::splat(bin_clamp(nbins));
        // Two primitives per step (as Embree's `BinInfo::bin` does), the second into a shadow
        // set merged at the end, so that a run of primitives falling into the same bin does
        // not serialise on the latency of updating one bin.
        let mut pairs = prims.chunks_exact(2);
        for pair in &mut pairs {
            let (p, q) = (pair[0], pair[1]);
            let i = bin_lanes(p.min + p.max, origin, scale, last);
            let j = bin_lanes(q.min + q.max, origin, scale, last);
            for a in 0..3 {
                let b = &mut self.bins[a][i[a]].bounds;
                *b = b.union(p);
                self.counts[a][i[a]] += 1;
                let s = &mut self.shadow[a][j[a]];
                *s = s.union(q);
                self.counts[a][j[a]] += 1;
            }
        }
        for p in pairs.remainder() {
            let i = bin_lanes(p.min + p.max, origin, scale, last);
            for (a, &k) in i.iter().enumerate() {
                let b = &mut self.bins[a][k].bounds;
                *b = b.union(*p);
                self.counts[a][k] += 1;
            }
        }
        if prims.len() >= 2 {
            for a in 0..3 {
                for k in 0..nbins {
                    let b = &mut self.bins[a][k].bounds;
                    *b = b.union(self.shadow[a][k]);
                }
            }
        }
    }

    /// The cheapest bin boundary over all axes: `(axis, bin, A_L N_L + A_R N_R)`.
    fn best(&mut self, nbins: usize, shift: u32) -> Option<(usize, usize, f32)> {
        let mut best: Option<(usize, usize, f32)> = None;
        for axis in 0..3 {
            let (b, c) = (&self.bins[axis], &self.counts[axis]);
            let mut acc = Bounds::EMPTY;
            let mut cnt = 0;
            for i in (1..nbins).rev() {
                acc = acc.union(b[i].bounds);
                cnt += c[i];
                self.r_area[i] = acc.safe_half_area();
                self.r_count[i] = cnt;
            }
            let mut acc = Bounds::EMPTY;
            let mut cnt = 0;
            for i in 1..nbins {
                acc = acc.union(b[i - 1].bounds);
                cnt += c[i - 1];
                if cnt == 0 || self.r_count[i] == 0 {
                    continue;
                }
                let cost = acc.half_area() * blocks(cnt, shift)
                    + self.r_area[i] * blocks(self.r_count[i], shift);
                if best.is_none_or(|(_, _, b)| cost < b) {
                    best = Some((axis, i, cost));
                }
            }
        }
        best
    }

    /// The boxes of the two sides of boundary `bin` on `axis`.
    fn sides(&self, axis: usize, bin: usize, nbins: usize) -> (Bounds, Bounds) {
        let b = &self.bins[axis];
        let fold = |s: &[Bin]| s.iter().fold(Bounds::EMPTY, |a, x| a.union(x.bounds));
        (fold(&b[..bin]), fold(&b[bin..nbins]))
    }
}

/// `floor(f)` (up to ties at exact integers, which round to even) for `0 <= f <= 63`: adding
/// `1.5 * 2^23` to `f - 0.5` leaves the integer in the low mantissa bits. PERF: replaces
/// Rust's saturating `as` casts in the two hottest loops; binning and partitioning both use
/// it, so they always agree on a primitive's bin.
#[inline(always)]
fn round_small(f: f32) -> usize {
    (((f - 0.5) + 12_582_912.0).to_bits() & 0x3f) as usize
}

/// The largest scaled centroid coordinate binned: `nbins - 0.5`, which [`round_small`]
/// maps to the last bin, so that every bin spans one unit (ties aside).
#[inline(always)]
fn bin_clamp(nbins: usize) -> f32 {
    nbins as f32 - 0.5
}

/// Bin indices of a doubled centroid on the three axes (the same arithmetic as
/// [`bin_on_axis`], lane by lane).
#[inline(always)]
fn bin_lanes(c: Vec3A, origin: Vec3A, scale: Vec3A, last: Vec3A) -> [usize; 3] {
    let f = ((c - origin) * scale).max(Vec3A::ZERO).min(last);
    [round_small(f.x), round_small(f.y), round_small(f.z)]
}

/// Bin index of a doubled centroid coordinate on one axis.
#[inline(always)]
fn bin_on_axis(c: f32, origin: f32, scale: f32, last: f32) -> usize {
    round_small(((c - origin) * scale).max(0.0).min(last))
}

/// Leaves are tested four triangles at a time ([`crate::Tri4`]), so the SAH counts
/// primitives in blocks of `1 << LEAF_BLOCK_SHIFT` (Embree's `logBlockSize`). PERF: fewer
/// nodes, a faster build and faster rays than counting single triangles (measured in 0d3fb83).
const LEAF_BLOCK_SHIFT: u32 = 2;

/// Primitives counted in leaf blocks of `1 << shift`: the SAH cost of `n` primitives when
/// a block is tested as fast as one primitive.
#[inline(always)]
fn blocks(n: u32, shift: u32) -> f32 {
    ((n + (1 << shift) - 1) >> shift) as f32
}

thread_local! {
    static SCRATCH: core::cell::RefCell<Box<Bins>> = core::cell::RefCell::new(Box::new(Bins::EMPTY));
}

/// Bins `prims` and returns the best split as `(axis, bin, cost, left, right)`.
fn bin_and_score(
    ctx: &Ctx,
    prims: &[Bounds],
    origin: Vec3A,
    scale: Vec3A,
    nbins: usize,
) -> Option<(usize, usize, f32, Bounds, Bounds)> {
    if prims.len() >= ctx.parallel_binning {
        // Not through SCRATCH: rayon may run other build tasks on this thread meanwhile.
        let mut bins = prims
            .par_chunks(BIN_CHUNK)
            .map(|c| {
                let mut b = Box::new(Bins::EMPTY);
                b.add(c, origin, scale, nbins);
                b
            })
            .reduce(
                || Box::new(Bins::EMPTY),
                |mut a, b| {
                    a.merge(&b, nbins);
                    a
                },
            );
        let (axis, bin, cost) = bins.best(nbins, ctx.block_shift)?;
        let (l, r) = bins.sides(axis, bin, nbins);
        return Some((axis, bin, cost, l, r));
    }
    SCRATCH.with_borrow_mut(|bins| {
        bins.clear(nbins);
        bins.add(prims, origin, scale, nbins);
        let (axis, bin, cost) = bins.best(nbins, ctx.block_shift)?;
        let (l, r) = bins.sides(axis, bin, nbins);
        Some((axis, bin, cost, l, r))
    })
}

/// Partitions the task's references in place and returns the two children's tasks.
fn apply_split(task: Task<'_>, split: Split) -> (Task<'_>, Task<'_>) {
    let n = task.prims.len();
    let (mid, lb, lc, rb, rc) = match split {
        Split::Binned {
            axis,
            bin,
            origin,
            scale,
            bins,
            left,
            right,
        } => {
            let last = bin_clamp(bins);
            let goes_left =
                |p: &Bounds| bin_on_axis(p.min[axis] + p.max[axis], origin, scale, last) < bin;
            let (mid, lc, rc) = partition(task.prims, task.ids, goes_left);
            (mid, left, lc, right, rc)
        }
        Split::Middle => {
            let mid = n / 2;
            let (l, r) = task.prims.split_at(mid);
            let (lb, lc) = bounds_of(l);
            let (rb, rc) = bounds_of(r);
            (mid, lb, lc, rb, rc)
        }
    };
    debug_assert!(mid > 0 && mid < n, "empty child: {mid} of {n}");
    let (lp, rp) = task.prims.split_at_mut(mid);
    let (li, ri) = task.ids.split_at_mut(mid);
    let depth = task.depth + 1;
    let left = Task {
        prims: lp,
        ids: li,
        first: task.first,
        bounds: lb,
        cbounds: lc,
        depth,
    };
    let right = Task {
        prims: rp,
        ids: ri,
        first: task.first + mid as u32,
        bounds: rb,
        cbounds: rc,
        depth,
    };
    (left, right)
}

/// Box and doubled-centroid box of a slice.
fn bounds_of(prims: &[Bounds]) -> (Bounds, Bounds) {
    prims
        .iter()
        .fold((Bounds::EMPTY, Bounds::EMPTY), |(b, c), p| {
            (b.union(*p), c.grow(p.min + p.max))
        })
}

/// In-place two-way partition of `prims` and `ids`; returns the split index and the two
/// sides' doubled-centroid boxes.
fn partition(
    prims: &mut [Bounds],
    ids: &mut [u32],
    goes_left: impl Fn(&Bounds) -> bool,
) -> (usize, Bounds, Bounds) {
    let (mut lc, mut rc) = (Bounds::EMPTY, Bounds::EMPTY);
    // PERF: branch-free Lomuto: every element is swapped into place unconditionally and
    // the boundary moves by 0 or 1, so the unpredictable left/right choice costs no branch
    // mispredictions, as a two-pointer partition's did (measured in 0d3fb83). `[0, j)` is
    // left and `[j, i]` right after each step.
    let mut j = 0;
    for i in 0..prims.len() {
        let p = prims[i];
        let left = goes_left(&p);
        let c = p.min + p.max;
        let m = glam::BVec3A::splat(left);
        lc.min = Vec3A::select(m, lc.min.min(c), lc.min);
        lc.max = Vec3A::select(m, lc.max.max(c), lc.max);
        rc.min = Vec3A::select(m, rc.min, rc.min.min(c));
        rc.max = Vec3A::select(m, rc.max, rc.max.max(c));
        prims.swap(i, j);
        ids.swap(i, j);
        j += usize::from(left);
    }
    (j, lc, rc)
}

/// Squeezes the holey slot array into its final depth-first layout: root, padding, then each
/// node's child pair followed by the left subtree and the right subtree.
fn compact(slots: &[BvhNode], slot_ratios: &[f32], pairs_needed: u32) -> (Vec<NodePair>, Vec<f32>) {
    let total = 2 * pairs_needed as usize;
    let mut pairs = vec![NodePair::default(); pairs_needed as usize];
    let mut ratios = vec![0.0f32; total];
    let nodes: &mut [BvhNode] = bytemuck::cast_slice_mut(&mut pairs);
    nodes[0] = slots[0];
    ratios[0] = slot_ratios[0];
    nodes[1] = PAD_NODE;
    let mut next = 2u32;
    // (old index, new index) of nodes whose children are still to be placed.
    let mut stack = Vec::with_capacity(MAX_DEPTH * 2);
    stack.push((0u32, 0u32));
    while let Some((old, new)) = stack.pop() {
        let node = slots[old as usize];
        if node.is_leaf() {
            continue;
        }
        let (oc, nc) = (node.left_first, next);
        next += 2;
        nodes[new as usize].left_first = nc;
        for k in 0..2 {
            nodes[(nc + k) as usize] = slots[(oc + k) as usize];
            ratios[(nc + k) as usize] = slot_ratios[(oc + k) as usize];
        }
        stack.push((oc + 1, nc + 1));
        stack.push((oc, nc));
    }
    debug_assert_eq!(next as usize, total);
    (pairs, ratios)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_bin_is_reachable_and_both_binnings_agree() {
        for nbins in 2..=MAX_BINS {
            let (origin, scale) = (Vec3A::splat(-1.0), Vec3A::splat(nbins as f32 / 2.0));
            let last = Vec3A::splat(bin_clamp(nbins));
            let mut seen = vec![false; nbins];
            for k in 0..=4000 {
                let c = -1.0 + 2.0 * k as f32 / 4000.0;
                let lanes = bin_lanes(Vec3A::splat(c), origin, scale, last);
                let one = bin_on_axis(c, -1.0, nbins as f32 / 2.0, bin_clamp(nbins));
                assert!(lanes.iter().all(|&l| l == one), "{nbins} bins, c = {c}");
                seen[one] = true;
            }
            assert!(seen.iter().all(|&s| s), "{nbins} bins: {seen:?}");
        }
    }
}
