//! One triangle against sixteen rays with the watertight test of Woop, Benthin and Wald
//! 2013, written as a loop over the lanes that LLVM vectorises. Each lane performs exactly
//! the operations of the engine's `intersect_watertight`, in the same order (Rust never
//! fuses a multiply and an add on its own), so a lane's hit is bit for bit the single ray's;
//! lanes with an edge function of exactly zero are redone by the engine's test itself (its
//! f64 fallback).

use glam::Vec3;
use kinetrace_engine::Triangle;
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};

use super::{LANES, Packet};

/// The lanes set in `m` as bits ([`kinetrace_engine::simd::lane_bits`]).
pub(crate) use kinetrace_engine::simd::lane_bits as bits;

/// `v[axis]` by selects (indexing by a lane's axis becomes a gather).
#[inline(always)]
fn pick(v: [f32; 3], axis: u32) -> f32 {
    let xy = if axis == 0 { v[0] } else { v[1] };
    if axis == 2 { v[2] } else { xy }
}

/// Triangle `tri` (soup index `id`) against the rays of chunk `c` set in `active`: records
/// the hits within `(tnear, best]` (closest-hit walks: `best`, `u`, `v`, `prim`) and returns
/// them.
#[inline(always)]
pub(crate) fn tri_chunk<const ANY: bool>(
    p: &mut Packet,
    c: usize,
    tri: &Triangle,
    id: u32,
    active: u16,
) -> u16 {
    let corner = tri.map(|q| q.to_array());
    let k = [*p.k[0].chunk(c), *p.k[1].chunk(c), *p.k[2].chunk(c)];
    let ok = [*p.ok[0].chunk(c), *p.ok[1].chunk(c), *p.ok[2].chunk(c)];
    let s = [
        *p.shear[0].chunk(c),
        *p.shear[1].chunk(c),
        *p.shear[2].chunk(c),
    ];
    let tnear = *p.tnear.chunk(c);
    let mut hit = [false; LANES];
    let mut zero = [false; LANES];
    let mut on = [false; LANES];
    for (l, x) in on.iter_mut().enumerate() {
        *x = active & (1 << l) != 0;
    }
    {
        let (best, bu, bv, prim) = (
            p.best.chunk_mut(c),
            p.u.chunk_mut(c),
            p.v.chunk_mut(c),
            p.prim.chunk_mut(c),
        );
        for l in 0..LANES {
            let rel = |q: usize| {
                (
                    pick(corner[q], k[0][l]) - ok[0][l],
                    pick(corner[q], k[1][l]) - ok[1][l],
                    pick(corner[q], k[2][l]) - ok[2][l],
                )
            };
            let (a, b, cc) = (rel(0), rel(1), rel(2));
            let (sx, sy, sz) = (s[0][l], s[1][l], s[2][l]);
            let (ax, ay) = (a.0 - sx * a.2, a.1 - sy * a.2);
            let (bx, by) = (b.0 - sx * b.2, b.1 - sy * b.2);
            let (cx, cy) = (cc.0 - sx * cc.2, cc.1 - sy * cc.2);
            let u = cx * by - cy * bx;
            let v = ax * cy - ay * cx;
            let w = bx * ay - by * ax;
            let z = u == 0.0 || v == 0.0 || w == 0.0;
            let outside = (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0);
            let det = u + v + w;
            let t_scaled = u * (sz * a.2) + v * (sz * b.2) + w * (sz * cc.2);
            let inv_det = 1.0 / det;
            let t = t_scaled * inv_det;
            let h = on[l]
                && !z
                && !outside
                && det != 0.0
                && det.abs() < f32::INFINITY
                && t > tnear[l]
                && t <= best[l];
            zero[l] = z;
            hit[l] = h;
            if !ANY {
                best[l] = if h { t } else { best[l] };
                bu[l] = if h { v * inv_det } else { bu[l] };
                bv[l] = if h { w * inv_det } else { bv[l] };
                prim[l] = if h { id } else { prim[l] };
            }
        }
    }
    let mut out = bits(&hit);
    let mut redo = bits(&zero) & active;
    while redo != 0 {
        let l = redo.trailing_zeros() as usize;
        redo &= redo - 1;
        if exact_lane::<ANY>(p, c * LANES + l, tri, id) {
            out |= 1 << l;
        }
    }
    out
}

/// Ray `i` against `tri` with the engine's test (lanes whose edge functions are zero).
#[cold]
#[inline(never)]
fn exact_lane<const ANY: bool>(p: &mut Packet, i: usize, tri: &Triangle, id: u32) -> bool {
    let v = |l: &[super::Lanes<f32>; 3]| Vec3::new(l[0].0[i], l[1].0[i], l[2].0[i]);
    let wr = WatertightRay::new(v(&p.o), v(&p.d), p.tnear.0[i], p.best.0[i]);
    let Some((t, u, w)) = intersect_watertight(&wr, tri) else {
        return false;
    };
    if !ANY {
        p.best.0[i] = t;
        p.u.0[i] = u;
        p.v.0[i] = w;
        p.prim.0[i] = id;
    }
    true
}
