//! The packet's frustum as interval bounds (Wald, Boulos and Shirley 2007, section 4.2;
//! Boulos et al. 2006, "Geometric and arithmetic culling methods for entire ray packets"):
//! per axis, the range of the rays' origins and of their (padded) inverse directions. With
//! interval arithmetic, one SIMD pass over a node's children gives, for each child, a
//! lower bound of every ray's entry distance and an upper bound of every ray's exit
//! distance; where the first exceeds the second, no ray of the packet enters the child.
//!
//! The bounds are exact for the rounded arithmetic the rays use: `fl(b - o)` falls as `o`
//! grows and `fl(x * y)` is monotonic in each factor, so the products of the intervals' ends
//! bound every ray's rounded slab distances. A `NaN` end (`0 * inf`, an origin on a plane of
//! an axis-parallel ray, which the slab test ignores) lifts the bound on that axis. An axis
//! on which the rays' directions have both signs gives no bound. So the frustum never culls
//! a child that a ray of the packet would enter.

use super::{LANES, Packet};
use crate::traverse::CULL_PAD;
use crate::traverse::EXIT_PAD;
use crate::wide::{WIDTH, WideNode, child_bits};

/// Interval bounds of a packet's rays (the rays of a mask).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frustum {
    /// Per axis: index in `WideNode::bounds` of the entry plane, or `None` when the rays'
    /// directions have both signs on that axis.
    near: [Option<usize>; 3],
    /// Per axis: origins `[lo, hi]`.
    o: [[f32; 2]; 3],
    /// Per axis: inverse directions `[lo, hi]`.
    inv: [[f32; 2]; 3],
    /// Per axis: padded inverse directions `[lo, hi]`.
    inv_far: [[f32; 2]; 3],
    /// Per axis: the origin end that bounds the distance to the entry plane from below
    /// (`hi` where the rays' directions are positive, `lo` where negative), then the one that
    /// bounds the distance to the exit plane from above.
    o_near: [f32; 3],
    o_far: [f32; 3],
    /// The smallest `tnear` and the largest `tfar` of the rays.
    tnear: f32,
    tfar: f32,
    /// Whether every inverse direction (plain and padded) is finite and non-zero, so that no
    /// product of a distance and an inverse direction is NaN (`0 * inf` needs an infinite
    /// or zero factor; a box plane may be infinite, an empty child's): [`Frustum::test`]
    /// then skips the NaN selects.
    finite: bool,
}

impl Frustum {
    /// The bounds of every lane of `p`'s chunks in use: its rays and the padding lanes,
    /// which copy the first ray's origin and direction ([`Packet::finish`]).
    ///
    /// PERF: plain minima and maxima over whole chunks (no lane mask) vectorise to one min
    /// and one max per value and chunk; a masked version was costly (measured in 3435988).
    #[inline(always)]
    pub fn of(p: &Packet) -> Self {
        Self::of_chunks(p, &[u16::MAX; super::CHUNKS])
    }

    /// [`Frustum::of`] over the chunks in use that hold a ray of `m` only (all their lanes).
    #[inline(always)]
    pub fn of_chunks(p: &Packet, m: &super::Mask) -> Self {
        // Per value, per-lane running bounds over the chunks, then reduced across lanes:
        // origins and inverse directions by axis, `tnear`, `tfar`.
        //
        // PERF: value by value, so that one value's bounds stay in registers; all eight
        // values' bounds at once (sixteen arrays of sixteen lanes) spilled to the stack with
        // AVX2 (measured in 0ee5af3).
        let min = |a: f32, b: f32| if b < a { b } else { a };
        let max = |a: f32, b: f32| if b > a { b } else { a };
        let r = [
            range(p, m, &p.rays.o[0]),
            range(p, m, &p.rays.o[1]),
            range(p, m, &p.rays.o[2]),
            range(p, m, &p.rays.inv[0]),
            range(p, m, &p.rays.inv[1]),
            range(p, m, &p.rays.inv[2]),
        ];
        // Only the bounds used are reduced: both ends of the origins and inverse directions,
        // the smallest `tnear`, the largest `tfar`.
        let mut lo_r = [0.0f32; 8];
        let mut hi_r = [0.0f32; 8];
        for j in 0..6 {
            lo_r[j] = reduce(r[j].0, min);
            hi_r[j] = reduce(r[j].1, max);
        }
        lo_r[6] = reduce(range(p, m, &p.rays.tnear).0, min);
        hi_r[7] = reduce(range(p, m, &p.rays.tfar).1, max);
        let (lo, hi) = (lo_r, hi_r);
        let range = |j: usize| [lo[j], hi[j]];
        // A ray takes `max` as its entry plane where `inv < 0`, as the slab test does.
        let near = |a: usize| {
            if lo[3 + a] >= 0.0 {
                Some(2 * a)
            } else if hi[3 + a] < 0.0 {
                Some(2 * a + 1)
            } else {
                None
            }
        };
        // `fl(x * EXIT_PAD)` is monotonic in `x`: the padded reciprocals' range is the padded
        // range.
        let padded = |a: usize| [lo[3 + a] * EXIT_PAD, hi[3 + a] * EXIT_PAD];
        // Only the axes the test uses matter: their ranges have one sign, so ends that are
        // finite and non-zero bound values that are too.
        // (Non-short-circuit `&` and `|`: branch-free, where `&&` made a branch per value.)
        let ok = |x: f32| (x.abs() < f32::INFINITY) & (x != 0.0);
        let mut finite = true;
        for a in 0..3 {
            let (l, h) = (lo[3 + a], hi[3 + a]);
            let used = (l >= 0.0) | (h < 0.0);
            finite &= !used | (ok(l) & ok(h) & ok(l * EXIT_PAD) & ok(h * EXIT_PAD));
        }
        let pos = |a: usize| lo[3 + a] >= 0.0;
        let o_near = |a: usize| if pos(a) { hi[a] } else { lo[a] };
        let o_far = |a: usize| if pos(a) { lo[a] } else { hi[a] };
        Self {
            near: [near(0), near(1), near(2)],
            o_near: [o_near(0), o_near(1), o_near(2)],
            o_far: [o_far(0), o_far(1), o_far(2)],
            o: [range(0), range(1), range(2)],
            inv: [range(3), range(4), range(5)],
            inv_far: [padded(0), padded(1), padded(2)],
            finite,
            tnear: lo[6],
            // Closest-hit walks lower `tfar` as they go; the initial bound stays valid. With
            // the rays' culling allowance, as their own box tests take it.
            tfar: hi[7] * CULL_PAD,
        }
    }

    /// The index in `WideNode::bounds` of the plane each ray enters first on each axis, when
    /// the rays' directions share their signs on every axis (the entry plane is the `min`
    /// where `1 / d >= 0`, as the slab test takes it); `None` when they do not.
    #[inline(always)]
    pub fn octant(&self) -> Option<[usize; 3]> {
        match self.near {
            [Some(x), Some(y), Some(z)] => Some([x, y, z]),
            _ => None,
        }
    }

    /// For each of `node`'s children, a lower bound of the rays' entry distances, and the
    /// bits of the children some ray may enter (lane loops, one vector operation per step
    /// at [`WIDTH`] 8 with AVX2 or AVX-512).
    ///
    /// PERF: where no product can be NaN ([`Frustum::finite`]) each bound takes two
    /// products, not four: on an axis the test uses, the directions share a sign, so the
    /// rounded distance `fl(b - o)` is bounded by one end of the origins' range and the
    /// rounded product by that distance times one of the inverse directions' two ends
    /// (`fl(d * i)` is monotonic in each factor; measured in fc9efc8).
    #[inline(always)]
    pub fn test(&self, node: &WideNode) -> ([f32; WIDTH], u32) {
        let mut tmin = [self.tnear; WIDTH];
        let mut tmax = [self.tfar; WIDTH];
        for a in 0..3 {
            let Some(near) = self.near[a] else { continue };
            let (bn, bf) = (&node.bounds[near], &node.bounds[near ^ 1]);
            let [i0, i1] = self.inv[a];
            let [f0, f1] = self.inv_far[a];
            if self.finite {
                let (on, of) = (self.o_near[a], self.o_far[a]);
                for l in 0..WIDTH {
                    let (dn, df) = (bn[l] - on, bf[l] - of);
                    let (p0, p1) = (dn * i0, dn * i1);
                    let (q0, q1) = (df * f0, df * f1);
                    let lo = if p1 < p0 { p1 } else { p0 };
                    let hi = if q1 > q0 { q1 } else { q0 };
                    tmin[l] = if lo > tmin[l] { lo } else { tmin[l] };
                    tmax[l] = if hi < tmax[l] { hi } else { tmax[l] };
                }
            } else {
                let [olo, ohi] = self.o[a];
                for l in 0..WIDTH {
                    // Distances to the plane: `b - o` over the origins' range.
                    let lo = lower([bn[l] - ohi, bn[l] - olo], [i0, i1]);
                    let hi = upper([bf[l] - ohi, bf[l] - olo], [f0, f1]);
                    tmin[l] = if lo > tmin[l] { lo } else { tmin[l] };
                    tmax[l] = if hi < tmax[l] { hi } else { tmax[l] };
                }
            }
        }
        let enter: [bool; WIDTH] = core::array::from_fn(|l| tmin[l] <= tmax[l]);
        (tmin, child_bits(&enter))
    }
}

/// Per lane, the smallest and the largest of `v` over the chunks in use that hold a ray of `m`.
#[inline(always)]
fn range(p: &Packet, m: &super::Mask, v: &super::Lanes<f32>) -> ([f32; LANES], [f32; LANES]) {
    let mut lo = [f32::INFINITY; LANES];
    let mut hi = [f32::NEG_INFINITY; LANES];
    for (c, &mc) in m.iter().enumerate().take(p.rays.chunks) {
        if mc != 0 {
            widen(&mut lo, &mut hi, v.chunk(c));
        }
    }
    (lo, hi)
}

/// `lo` and `hi` widened lane by lane to take in `x`.
#[inline(always)]
fn widen(lo: &mut [f32; LANES], hi: &mut [f32; LANES], x: &[f32; LANES]) {
    for l in 0..LANES {
        lo[l] = if x[l] < lo[l] { x[l] } else { lo[l] };
        hi[l] = if x[l] > hi[l] { x[l] } else { hi[l] };
    }
}

/// `v` folded by `f` pairwise, halving the lanes each step (vectorises to shuffles).
#[inline(always)]
pub(crate) fn reduce(mut v: [f32; LANES], f: impl Fn(f32, f32) -> f32) -> f32 {
    let mut n = LANES / 2;
    while n > 0 {
        for l in 0..n {
            v[l] = f(v[l], v[l + n]);
        }
        n /= 2;
    }
    v[0]
}

/// The smallest of the four products of two intervals' ends; `-inf` if one is NaN.
#[inline(always)]
fn lower([d0, d1]: [f32; 2], [i0, i1]: [f32; 2]) -> f32 {
    let mut m = f32::INFINITY;
    for x in [d0 * i0, d0 * i1, d1 * i0, d1 * i1] {
        let x = if x.is_nan() { f32::NEG_INFINITY } else { x };
        m = if x < m { x } else { m };
    }
    m
}

/// The largest of the four products of two intervals' ends; `+inf` if one is NaN.
#[inline(always)]
fn upper([d0, d1]: [f32; 2], [i0, i1]: [f32; 2]) -> f32 {
    let mut m = f32::NEG_INFINITY;
    for x in [d0 * i0, d0 * i1, d1 * i0, d1 * i1] {
        let x = if x.is_nan() { f32::INFINITY } else { x };
        m = if x > m { x } else { m };
    }
    m
}
