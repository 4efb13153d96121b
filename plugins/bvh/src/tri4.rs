//! Four triangles tested against one ray at once, in SoA form (Embree's `Triangle4v`,
//! `embree/embree:kernels/geometry/triangle.h`): one leaf of the binary tree (at most four
//! triangles) becomes one [`Tri4`] block. Both tests repeat, lane by lane, the exact
//! operations of the engine's scalar tests (watertight: Woop, Benthin and Wald 2013;
//! Möller–Trumbore 1997), so a block reports bit for bit what those report triangle by
//! triangle, including the watertight test's f64 fallback for edge functions that are zero.

use glam::{BVec4A, Vec3, Vec4};
use kinetrace_engine::geometry::WatertightRay;
use kinetrace_engine::{Ray, Triangle};

/// Up to four triangles, coordinates by lane: `v[3 * corner + axis]` holds corner `corner`'s
/// `axis` coordinate of the four triangles. 160 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Tri4 {
    /// Corner coordinates, SoA.
    pub v: [Vec4; 9],
    /// Input index of each lane's triangle (`u32::MAX` in unused lanes).
    pub ids: [u32; 4],
}

const _: () = assert!(core::mem::size_of::<Tri4>() == 160);

impl Tri4 {
    /// A block of `tris` (at most four) with their input indices; unused lanes repeat the
    /// first triangle and are masked by the block's count at traversal.
    pub fn new(tris: &[Triangle], ids: &[u32]) -> Self {
        debug_assert!(!tris.is_empty() && tris.len() <= 4 && tris.len() == ids.len());
        let mut v = [[0.0f32; 4]; 9];
        let mut out_ids = [u32::MAX; 4];
        for lane in 0..4 {
            let k = if lane < tris.len() { lane } else { 0 };
            let t = tris[k];
            for (corner, p) in t.iter().enumerate() {
                let p = p.to_array();
                v[3 * corner][lane] = p[0];
                v[3 * corner + 1][lane] = p[1];
                v[3 * corner + 2][lane] = p[2];
            }
            if lane < tris.len() {
                out_ids[lane] = ids[lane];
            }
        }
        Self {
            v: v.map(Vec4::from_array),
            ids: out_ids,
        }
    }

    /// Triangle `lane`'s corners.
    pub fn triangle(&self, lane: usize) -> Triangle {
        core::array::from_fn(|c| {
            Vec3::new(
                self.v[3 * c][lane],
                self.v[3 * c + 1][lane],
                self.v[3 * c + 2][lane],
            )
        })
    }
}

/// Lanes `0..count` set.
#[inline(always)]
pub(crate) fn lane_mask(count: u32) -> BVec4A {
    let l = Vec4::new(0.0, 1.0, 2.0, 3.0);
    l.cmplt(Vec4::splat(count as f32))
}

/// The lane with the smallest `t` among `valid` (the highest such lane on ties, as a scalar
/// loop that accepts `t <= tfar` would pick).
#[inline(always)]
fn closest_lane(t: Vec4, valid: BVec4A) -> Option<usize> {
    let bits = valid.bitmask();
    if bits == 0 {
        return None;
    }
    let t = Vec4::select(valid, t, Vec4::INFINITY);
    let m = Vec4::splat(t.min_element());
    let at_min = t.cmpeq(m) & valid;
    Some(31 - at_min.bitmask().leading_zeros() as usize)
}

/// A hit in a block: `(t, u, v, lane)`.
pub(crate) type LaneHit = (f32, f32, f32, usize);

/// A leaf-block triangle test with its per-ray constants: the watertight and the
/// Möller–Trumbore tests, four lanes at a time.
pub(crate) trait BlockTest: Copy {
    /// The constants of `ray`.
    fn new(ray: &Ray) -> Self;

    /// The constants of ray `i` of a packet, from the packet's own (the values of `new`).
    fn from_lane(p: &crate::packet::Packet, i: usize) -> Self;

    /// The four lanes' `t`, `u`, `v` and which of the first `count` hit within
    /// `(tnear, tfar]`.
    fn test(&self, b: &Tri4, count: u32, tfar: f32) -> (Vec4, Vec4, Vec4, BVec4A);

    /// The closest hit among the block's first `count` lanes with `tnear < t <= tfar`.
    #[inline(always)]
    fn intersect(&self, b: &Tri4, count: u32, tfar: f32) -> Option<LaneHit> {
        let (t, u, v, valid) = self.test(b, count, tfar);
        let lane = closest_lane(t, valid)?;
        Some((t[lane], u[lane], v[lane], lane))
    }

    /// Whether any of the block's first `count` lanes is hit with `tnear < t <= tfar`.
    #[inline(always)]
    fn occluded(&self, b: &Tri4, count: u32, tfar: f32) -> bool {
        self.test(b, count, tfar).3.any()
    }
}

/// The watertight test's per-ray constants, as `WatertightRay` holds them.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WatertightRay4 {
    k: [usize; 3],
    origin_k: [Vec4; 3],
    shear: [Vec4; 3],
    tnear: Vec4,
}

impl BlockTest for WatertightRay4 {
    /// The constants of `ray` (the same choice of axes and shear as the engine's).
    #[inline]
    fn new(ray: &Ray) -> Self {
        let w = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
        let [kx, ky, kz] = w.axes();
        let s = w.shear();
        let o = ray.origin;
        Self {
            k: [kx, ky, kz],
            origin_k: [Vec4::splat(o[kx]), Vec4::splat(o[ky]), Vec4::splat(o[kz])],
            shear: [Vec4::splat(s.x), Vec4::splat(s.y), Vec4::splat(s.z)],
            tnear: Vec4::splat(ray.tnear),
        }
    }

    #[inline(always)]
    fn from_lane(p: &crate::packet::Packet, i: usize) -> Self {
        Self {
            k: core::array::from_fn(|a| p.rays.k[a].0[i] as usize),
            origin_k: core::array::from_fn(|a| Vec4::splat(p.rays.ok[a].0[i])),
            shear: core::array::from_fn(|a| Vec4::splat(p.rays.shear[a].0[i])),
            tnear: Vec4::splat(p.rays.tnear.0[i]),
        }
    }

    /// The four lanes' `t`, `u`, `v` and which of the first `count` hit within
    /// `(tnear, tfar]`.
    #[inline(always)]
    fn test(&self, b: &Tri4, count: u32, tfar: f32) -> (Vec4, Vec4, Vec4, BVec4A) {
        let [kx, ky, kz] = self.k;
        let [ox, oy, oz] = self.origin_k;
        let [sx, sy, sz] = self.shear;
        // Corner c relative to the origin, on the permuted axes.
        let rel = |c: usize| {
            (
                b.v[3 * c + kx] - ox,
                b.v[3 * c + ky] - oy,
                b.v[3 * c + kz] - oz,
            )
        };
        let (a, bb, c) = (rel(0), rel(1), rel(2));
        let (ax, ay) = (a.0 - sx * a.2, a.1 - sy * a.2);
        let (bx, by) = (bb.0 - sx * bb.2, bb.1 - sy * bb.2);
        let (cx, cy) = (c.0 - sx * c.2, c.1 - sy * c.2);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        let live = lane_mask(count);
        let zero = (u.cmpeq(Vec4::ZERO) | v.cmpeq(Vec4::ZERO) | w.cmpeq(Vec4::ZERO)) & live;
        if zero.any() {
            let p = [ax, ay, bx, by, cx, cy];
            for lane in 0..4 {
                if zero.bitmask() & (1 << lane) != 0 {
                    let [u64_, v64, w64] = edges_f64(p.map(|q| f64::from(q[lane])));
                    u[lane] = u64_;
                    v[lane] = v64;
                    w[lane] = w64;
                }
            }
        }
        let z = Vec4::ZERO;
        let neg = u.cmplt(z) | v.cmplt(z) | w.cmplt(z);
        let pos = u.cmpgt(z) | v.cmpgt(z) | w.cmpgt(z);
        let det = u + v + w;
        let mut valid = live & !(neg & pos) & det.cmpne(z) & det.abs().cmplt(Vec4::INFINITY);
        let t_scaled = u * (sz * a.2) + v * (sz * bb.2) + w * (sz * c.2);
        let inv_det = Vec4::ONE / det;
        let t = t_scaled * inv_det;
        valid &= t.cmpgt(self.tnear) & t.cmple(Vec4::splat(tfar));
        (t, v * inv_det, w * inv_det, valid)
    }
}

/// The edge functions recomputed in f64, as the engine's fallback does.
#[inline(never)]
fn edges_f64([ax, ay, bx, by, cx, cy]: [f64; 6]) -> [f32; 3] {
    [
        (cx * by - cy * bx) as f32,
        (ax * cy - ay * cx) as f32,
        (bx * ay - by * ax) as f32,
    ]
}

/// Möller–Trumbore's per-ray constants.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MollerTrumbore4 {
    origin: [Vec4; 3],
    dir: [Vec4; 3],
    tnear: Vec4,
}

impl BlockTest for MollerTrumbore4 {
    /// The constants of `ray`.
    #[inline]
    fn new(ray: &Ray) -> Self {
        let (o, d) = (ray.origin, ray.dir);
        Self {
            origin: [Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z)],
            dir: [Vec4::splat(d.x), Vec4::splat(d.y), Vec4::splat(d.z)],
            tnear: Vec4::splat(ray.tnear),
        }
    }

    #[inline(always)]
    fn from_lane(p: &crate::packet::Packet, i: usize) -> Self {
        Self {
            origin: core::array::from_fn(|a| Vec4::splat(p.rays.o[a].0[i])),
            dir: core::array::from_fn(|a| Vec4::splat(p.rays.d[a].0[i])),
            tnear: Vec4::splat(p.rays.tnear.0[i]),
        }
    }

    /// The four lanes' `t`, `u`, `v` and which of the first `count` hit within
    /// `(tnear, tfar]`.
    #[inline(always)]
    fn test(&self, b: &Tri4, count: u32, tfar: f32) -> (Vec4, Vec4, Vec4, BVec4A) {
        let v = &b.v;
        let sub = |p: [Vec4; 3], q: [Vec4; 3]| [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
        // The same operation order as glam's scalar `Vec3::cross` and `Vec3::dot`.
        let cross = |a: [Vec4; 3], r: [Vec4; 3]| {
            [
                a[1] * r[2] - r[1] * a[2],
                a[2] * r[0] - r[2] * a[0],
                a[0] * r[1] - r[0] * a[1],
            ]
        };
        let dot = |a: [Vec4; 3], r: [Vec4; 3]| a[0] * r[0] + a[1] * r[1] + a[2] * r[2];
        let v0 = [v[0], v[1], v[2]];
        let e1 = sub([v[3], v[4], v[5]], v0);
        let e2 = sub([v[6], v[7], v[8]], v0);
        let p = cross(self.dir, e2);
        let det = dot(e1, p);
        let z = Vec4::ZERO;
        let mut valid = lane_mask(count) & det.cmpne(z) & det.abs().cmplt(Vec4::INFINITY);
        let inv_det = Vec4::ONE / det;
        let s = sub(self.origin, v0);
        let u = dot(s, p) * inv_det;
        valid &= u.cmpge(z) & u.cmple(Vec4::ONE);
        let q = cross(s, e1);
        let vv = dot(self.dir, q) * inv_det;
        // `!(v < 0 || u + v > 1)`, as the engine writes it (NaN passes here, fails on t).
        valid &= !(vv.cmplt(z) | (u + vv).cmpgt(Vec4::ONE));
        let t = dot(e2, q) * inv_det;
        valid &= t.cmpgt(self.tnear) & t.cmple(Vec4::splat(tfar));
        (t, u, vv, valid)
    }
}
