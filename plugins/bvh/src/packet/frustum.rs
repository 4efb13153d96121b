//! The packet's frustum as interval bounds (Wald, Boulos and Shirley 2007, section 4.2;
//! Boulos et al. 2006, "Geometric and arithmetic culling methods for entire ray packets"):
//! per axis, the range of the rays' origins and of their (padded) inverse directions. With
//! interval arithmetic, one SIMD pass over a node's four children gives, for each child, a
//! lower bound of every ray's entry distance and an upper bound of every ray's exit
//! distance; where the first exceeds the second, no ray of the packet enters the child.
//!
//! The bounds are exact for the rounded arithmetic the rays use: `fl(b - o)` falls as `o`
//! grows and `fl(x * y)` is monotonic in each factor, so the products of the intervals' ends
//! bound every ray's rounded slab distances. A `NaN` end (`0 * inf`, an origin on a plane of
//! an axis-parallel ray, which the slab test ignores) lifts the bound on that axis. An axis
//! on which the rays' directions have both signs gives no bound. So the frustum never culls
//! a child that a ray of the packet would enter.

use glam::Vec4;

use super::kernels::bits;
use super::{LANES, Packet};
use crate::wide::Bvh4Node;

/// Interval bounds of a packet's rays (the rays of a mask).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frustum {
    /// Per axis: index in `Bvh4Node::bounds` of the entry plane, or `None` when the rays'
    /// directions have both signs on that axis.
    near: [Option<usize>; 3],
    /// Per axis: origins `[lo, hi]`.
    o: [[Vec4; 2]; 3],
    /// Per axis: inverse directions `[lo, hi]`.
    inv: [[Vec4; 2]; 3],
    /// Per axis: padded inverse directions `[lo, hi]`.
    inv_far: [[Vec4; 2]; 3],
    /// The smallest `tnear` and the largest `tfar` of the rays.
    tnear: Vec4,
    tfar: Vec4,
}

impl Frustum {
    /// The bounds of every lane of `p`'s chunks in use: its rays and the padding lanes,
    /// which copy the first ray's origin and direction ([`Packet::finish`]).
    ///
    /// PERF: plain minima and maxima over whole chunks (no mask) vectorise to one min and one
    /// max per value and chunk; the masked version was 17 % of primary-ray time on bunny.
    #[inline(always)]
    pub fn of(p: &Packet) -> Self {
        let mut lo = [[f32::INFINITY; LANES]; 11];
        let mut hi = [[f32::NEG_INFINITY; LANES]; 11];
        let mut neg = [0u32; 3];
        for c in 0..p.chunks {
            let vals = [
                p.o[0].chunk(c),
                p.inv[0].chunk(c),
                p.inv_far[0].chunk(c),
                p.o[1].chunk(c),
                p.inv[1].chunk(c),
                p.inv_far[1].chunk(c),
                p.o[2].chunk(c),
                p.inv[2].chunk(c),
                p.inv_far[2].chunk(c),
                p.tnear.chunk(c),
                p.tfar.chunk(c),
            ];
            for j in 0..11 {
                for l in 0..LANES {
                    let x = vals[j][l];
                    lo[j][l] = if x < lo[j][l] { x } else { lo[j][l] };
                    hi[j][l] = if x > hi[j][l] { x } else { hi[j][l] };
                }
            }
            for (a, n) in neg.iter_mut().enumerate() {
                let inv = p.inv[a].chunk(c);
                let below: [bool; LANES] = core::array::from_fn(|l| inv[l] < 0.0);
                *n += bits(&below).count_ones();
            }
        }
        let lanes = (p.chunks * LANES) as u32;
        let reduce_lo = |v: &[f32; LANES]| v.iter().fold(f32::INFINITY, |m, &x| m.min(x));
        let reduce_hi = |v: &[f32; LANES]| v.iter().fold(f32::NEG_INFINITY, |m, &x| m.max(x));
        let pair = |a: usize, j: usize| {
            [
                Vec4::splat(reduce_lo(&lo[3 * a + j])),
                Vec4::splat(reduce_hi(&hi[3 * a + j])),
            ]
        };
        Self {
            near: core::array::from_fn(|a| match neg[a] {
                0 => Some(2 * a),
                n if n == lanes => Some(2 * a + 1),
                _ => None,
            }),
            o: core::array::from_fn(|a| pair(a, 0)),
            inv: core::array::from_fn(|a| pair(a, 1)),
            inv_far: core::array::from_fn(|a| pair(a, 2)),
            tnear: Vec4::splat(reduce_lo(&lo[9])),
            // Closest-hit walks lower `tfar` as they go; the initial bound stays valid.
            tfar: Vec4::splat(reduce_hi(&hi[10])),
        }
    }

    /// For each of `node`'s four children, a lower bound of the rays' entry distances, and
    /// the bits of the children some ray may enter.
    #[inline(always)]
    pub fn test(&self, node: &Bvh4Node) -> (Vec4, u32) {
        let mut tmin = self.tnear;
        let mut tmax = self.tfar;
        for a in 0..3 {
            let Some(near) = self.near[a] else { continue };
            let [olo, ohi] = self.o[a];
            // Distances to the plane: `b - o` over the origins' range.
            let dn = [node.bounds[near] - ohi, node.bounds[near] - olo];
            let df = [node.bounds[near ^ 1] - ohi, node.bounds[near ^ 1] - olo];
            tmin = tmin.max(lower(dn, self.inv[a]));
            tmax = tmax.min(upper(df, self.inv_far[a]));
        }
        (tmin, tmin.cmple(tmax).bitmask())
    }
}

/// The smallest of the four products of two intervals' ends; `-inf` if one is NaN.
#[inline(always)]
fn lower([d0, d1]: [Vec4; 2], [i0, i1]: [Vec4; 2]) -> Vec4 {
    let p = [d0 * i0, d0 * i1, d1 * i0, d1 * i1];
    let mut m = Vec4::INFINITY;
    for x in p {
        m = m.min(Vec4::select(x.cmpeq(x), x, Vec4::NEG_INFINITY));
    }
    m
}

/// The largest of the four products of two intervals' ends; `+inf` if one is NaN.
#[inline(always)]
fn upper([d0, d1]: [Vec4; 2], [i0, i1]: [Vec4; 2]) -> Vec4 {
    let p = [d0 * i0, d0 * i1, d1 * i0, d1 * i1];
    let mut m = Vec4::NEG_INFINITY;
    for x in p {
        m = m.max(Vec4::select(x.cmpeq(x), x, Vec4::INFINITY));
    }
    m
}
