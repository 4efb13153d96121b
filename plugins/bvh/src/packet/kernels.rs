//! The BVH's per-chunk kernels: one box, or one triangle of a [`Tri4`] block, against sixteen rays, written as loops over
//! the lanes that LLVM vectorises (AVX-512: one register per value; AVX2: two; SSE2 or
//! NEON: four). Each lane performs exactly the operations, in the same order, of the
//! single-ray tests ([`crate::traverse_wide::WideSlab`], [`crate::tri4`]), so packet and
//! single-ray traversal agree bit for bit on every box and triangle they test. (Rust never
//! fuses a multiply and an add on its own, so enabling FMA changes no result.)

use kinetrace_engine::lanes::{record_hits, watertight_chunk};

use super::{LANES, Packet};
use crate::traverse::CULL_PAD;
use crate::tri4::Tri4;

/// The rays of chunk `c` set in `active` that enter the box `b` (`[min x, max x, min y,
/// max y, min z, max z]`) within their `(tnear, tfar]`: the slab test of
/// [`crate::traverse_wide::WideSlab::enter`], NaN (`0 * inf`) dropped.
#[inline(always)]
pub(crate) fn box_chunk(p: &Packet, c: usize, b: &[f32; 6], active: u16) -> u16 {
    slab_chunk(
        p,
        c,
        active,
        #[inline(always)]
        |a, neg| {
            if neg {
                (b[2 * a + 1], b[2 * a])
            } else {
                (b[2 * a], b[2 * a + 1])
            }
        },
    )
}

/// [`box_chunk`] for rays whose directions share their signs on every axis (a frustum's
/// [`super::frustum::Frustum::octant`]): `b` is the box's planes as each ray meets them,
/// `[entry x, exit x, entry y, exit y, entry z, exit z]`, so no lane picks its planes by the
/// sign of its direction. The same operations on the same planes as [`box_chunk`], so the
/// same rays enter.
///
/// PERF: the per-lane picks cost a compare and two blends per axis, a large share of a box
/// test's vector instructions (measured in 696e424).
#[inline(always)]
pub(crate) fn box_chunk_octant(p: &Packet, c: usize, b: &[f32; 6], active: u16) -> u16 {
    slab_chunk(
        p,
        c,
        active,
        #[inline(always)]
        |a, _| (b[2 * a], b[2 * a + 1]),
    )
}

/// The slab test of chunk `c`'s rays set in `active`, with `planes(axis, negative)` the
/// entry and exit planes on `axis` of a lane whose inverse direction there is negative or
/// not.
#[inline(always)]
fn slab_chunk(
    p: &Packet,
    c: usize,
    active: u16,
    planes: impl Fn(usize, bool) -> (f32, f32),
) -> u16 {
    let o = [
        p.rays.o[0].chunk(c),
        p.rays.o[1].chunk(c),
        p.rays.o[2].chunk(c),
    ];
    let inv = [
        p.rays.inv[0].chunk(c),
        p.rays.inv[1].chunk(c),
        p.rays.inv[2].chunk(c),
    ];
    let invf = [
        p.inv_far[0].chunk(c),
        p.inv_far[1].chunk(c),
        p.inv_far[2].chunk(c),
    ];
    let tnear = p.rays.tnear.chunk(c);
    let tfar = p.rays.tfar.chunk(c);
    let mut enter = [false; LANES];
    for l in 0..LANES {
        let mut tmin = tnear[l];
        let mut tmax = tfar[l] * CULL_PAD;
        for a in 0..3 {
            let (near, far) = planes(a, inv[a][l] < 0.0);
            let tn = (near - o[a][l]) * inv[a][l];
            let tf = (far - o[a][l]) * invf[a][l];
            tmin = if tn > tmin { tn } else { tmin };
            tmax = if tf < tmax { tf } else { tmax };
        }
        enter[l] = tmin <= tmax;
    }
    bits(&enter) & active
}

pub(crate) use kinetrace_engine::lanes::bits;

/// Triangle `lane` of block `tri` (input index `id`) against the rays of chunk `c` set in
/// `active`, with the engine's watertight kernel ([`watertight_chunk`], Woop, Benthin and
/// Wald 2013, as [`crate::tri4::WatertightRay4`] computes it); the rays that hit within
/// `(tnear, tfar]` are recorded and returned.
#[inline(always)]
pub(crate) fn watertight_tri4<const ANY: bool>(
    p: &mut Packet,
    c: usize,
    tri: &Tri4,
    lane: usize,
    active: u16,
    id: u32,
) -> u16 {
    let corner = |q: usize| {
        [
            tri.v[3 * q][lane],
            tri.v[3 * q + 1][lane],
            tri.v[3 * q + 2][lane],
        ]
    };
    watertight_chunk::<ANY>(
        &mut p.rays,
        c,
        &[corner(0), corner(1), corner(2)],
        active,
        id,
    )
}

/// Triangle `lane` of block `tri` (input index `id`) against the rays of chunk `c` set in
/// `active`, with Möller–Trumbore as [`crate::tri4::MollerTrumbore4`] computes it; records
/// and returns the hits, as [`watertight_chunk`].
#[inline(always)]
pub(crate) fn moller_trumbore_chunk<const ANY: bool>(
    p: &mut Packet,
    c: usize,
    tri: &Tri4,
    lane: usize,
    active: u16,
    id: u32,
) -> u16 {
    let o = [
        *p.rays.o[0].chunk(c),
        *p.rays.o[1].chunk(c),
        *p.rays.o[2].chunk(c),
    ];
    let d = [
        *p.rays.d[0].chunk(c),
        *p.rays.d[1].chunk(c),
        *p.rays.d[2].chunk(c),
    ];
    let tnear = *p.rays.tnear.chunk(c);
    let (tfar, bu, bv, prim) = (
        p.rays.tfar.chunk_mut(c),
        p.rays.u.chunk_mut(c),
        p.rays.v.chunk_mut(c),
        p.rays.prim.chunk_mut(c),
    );
    let v = |i: usize| tri.v[i][lane];
    let v0 = [v(0), v(1), v(2)];
    let e1 = [v(3) - v0[0], v(4) - v0[1], v(5) - v0[2]];
    let e2 = [v(6) - v0[0], v(7) - v0[1], v(8) - v0[2]];
    let (mut ok, mut t, mut hu, mut hv) = (
        [false; LANES],
        [0.0f32; LANES],
        [0.0f32; LANES],
        [0.0f32; LANES],
    );
    for l in 0..LANES {
        let dir = [d[0][l], d[1][l], d[2][l]];
        let cross = |a: [f32; 3], r: [f32; 3]| {
            [
                a[1] * r[2] - r[1] * a[2],
                a[2] * r[0] - r[2] * a[0],
                a[0] * r[1] - r[0] * a[1],
            ]
        };
        let dot = |a: [f32; 3], r: [f32; 3]| a[0] * r[0] + a[1] * r[1] + a[2] * r[2];
        let pv = cross(dir, e2);
        let det = dot(e1, pv);
        let inv_det = 1.0 / det;
        let s = [o[0][l] - v0[0], o[1][l] - v0[1], o[2][l] - v0[2]];
        let u = dot(s, pv) * inv_det;
        let q = cross(s, e1);
        let vv = dot(dir, q) * inv_det;
        let tl = dot(e2, q) * inv_det;
        ok[l] = det != 0.0
            && det.abs() < f32::INFINITY
            && (0.0..=1.0).contains(&u)
            && !(vv < 0.0 || u + vv > 1.0)
            && tl > tnear[l]
            && tl <= tfar[l];
        t[l] = tl;
        hu[l] = u;
        hv[l] = vv;
    }
    let hit = active & bits(&ok);
    record_hits::<ANY>(hit, (tfar, bu, bv, prim), (&t, &hu, &hv, &[id; LANES]));
    hit
}
