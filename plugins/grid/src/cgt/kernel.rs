//! One triangle against the sixteen rays of a chunk with the watertight test (Woop, Benthin
//! and Wald 2013), written as loops over the lanes that LLVM vectorises. Each lane performs
//! the operations of [`kinetrace_engine::geometry::intersect_watertight`] in the same order,
//! so a packet's hits equal its rays' single-ray hits bit for bit; a lane with an edge
//! function of exactly zero is redone by that very function (which falls back to f64).

use kinetrace_engine::Triangle;
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};

use super::{LANES, Packet};

/// `axes` code of a chunk whose rays do not share one permutation.
pub(crate) const MIXED: u8 = u8::MAX;

/// The permutation packed as `kx | ky << 2 | kz << 4`.
#[inline(always)]
pub(crate) fn pack_axes(k: [usize; 3]) -> u8 {
    (k[0] | (k[1] << 2) | (k[2] << 4)) as u8
}

#[inline(always)]
fn unpack_axes(code: u8) -> [usize; 3] {
    let c = usize::from(code);
    [c & 3, (c >> 2) & 3, (c >> 4) & 3]
}

/// The lanes set in `m` as bits ([`kinetrace_engine::simd::lane_bits`]).
pub(crate) use kinetrace_engine::simd::lane_bits as bits;

/// Triangle `tri` (index `id`) against the rays of chunk `c` set in `active`: records the
/// hits within `(tnear, tfar]` (closest so far, or occlusion for `ANY`) and returns them.
#[inline(always)]
pub(crate) fn test_chunk<const ANY: bool>(
    p: &mut Packet,
    c: usize,
    tri: &Triangle,
    active: u16,
    id: u32,
) -> u16 {
    let corners: [[f32; 3]; 3] = tri.map(|v| v.to_array());
    let (mut hit, zero) = if p.axes[c] == MIXED {
        let k = [*p.k[0].chunk(c), *p.k[1].chunk(c), *p.k[2].chunk(c)];
        lanes::<ANY>(p, c, active, id, move |l, q| {
            let [x, y, z] = corners[q];
            let pick = |axis: u32| {
                let xy = if axis == 0 { x } else { y };
                if axis == 2 { z } else { xy }
            };
            [pick(k[0][l]), pick(k[1][l]), pick(k[2][l])]
        })
    } else {
        let [kx, ky, kz] = unpack_axes(p.axes[c]);
        let permuted = corners.map(|v| [v[kx], v[ky], v[kz]]);
        lanes::<ANY>(p, c, active, id, move |_, q| permuted[q])
    };
    let mut zero = zero & active;
    while zero != 0 {
        let l = zero.trailing_zeros() as usize;
        zero &= zero - 1;
        if exact_lane::<ANY>(p, c * LANES + l, tri, id) {
            hit |= 1 << l;
        }
    }
    hit
}

/// Ray `i` against `tri` by the single-ray test itself (the rare lanes with a zero edge
/// function); records a hit.
#[cold]
#[inline(never)]
fn exact_lane<const ANY: bool>(p: &mut Packet, i: usize, tri: &Triangle, id: u32) -> bool {
    let v = |l: &[super::Lanes<f32>; 3]| glam::Vec3::new(l[0].0[i], l[1].0[i], l[2].0[i]);
    let wr = WatertightRay::new(v(&p.o), v(&p.d), p.tnear.0[i], p.tfar.0[i]);
    let Some((t, u, bv)) = intersect_watertight(&wr, tri) else {
        return false;
    };
    if ANY {
        p.tfar.0[i] = f32::NEG_INFINITY;
    } else {
        p.tfar.0[i] = t;
        p.u.0[i] = u;
        p.v.0[i] = bv;
    }
    p.prim.0[i] = id;
    true
}

/// The vector part: `corner(l, q)` is corner `q` on lane `l`'s permuted axes. Records the
/// hits of the lanes of `active` whose edge functions are all non-zero; returns those hits
/// and the lanes with a zero edge function.
#[inline(always)]
fn lanes<const ANY: bool>(
    p: &mut Packet,
    c: usize,
    active: u16,
    id: u32,
    corner: impl Fn(usize, usize) -> [f32; 3],
) -> (u16, u16) {
    let ok = [*p.ok[0].chunk(c), *p.ok[1].chunk(c), *p.ok[2].chunk(c)];
    let s = [
        *p.shear[0].chunk(c),
        *p.shear[1].chunk(c),
        *p.shear[2].chunk(c),
    ];
    let mut edge = [[0.0f32; LANES]; 3];
    let mut z = [[0.0f32; LANES]; 3];
    let mut inside = [false; LANES];
    let mut zero = [false; LANES];
    for l in 0..LANES {
        let rel = |q: usize| {
            let v = corner(l, q);
            (v[0] - ok[0][l], v[1] - ok[1][l], v[2] - ok[2][l])
        };
        let (ra, rb, rc) = (rel(0), rel(1), rel(2));
        let (sx, sy) = (s[0][l], s[1][l]);
        let (ax, ay) = (ra.0 - sx * ra.2, ra.1 - sy * ra.2);
        let (bx, by) = (rb.0 - sx * rb.2, rb.1 - sy * rb.2);
        let (cx, cy) = (rc.0 - sx * rc.2, rc.1 - sy * rc.2);
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        zero[l] = u == 0.0 || v == 0.0 || w == 0.0;
        let neg = u < 0.0 || v < 0.0 || w < 0.0;
        let pos = u > 0.0 || v > 0.0 || w > 0.0;
        inside[l] = !(neg && pos);
        edge[0][l] = u;
        edge[1][l] = v;
        edge[2][l] = w;
        z[0][l] = ra.2;
        z[1][l] = rb.2;
        z[2][l] = rc.2;
    }
    let (inside, zero) = (bits(&inside), bits(&zero));
    let live = inside & active & !zero;
    if live == 0 {
        return (0, zero);
    }
    let on: [bool; LANES] = core::array::from_fn(|l| live & (1 << l) != 0);
    let tnear = *p.tnear.chunk(c);
    let (tfar, bu, bv, prim) = (
        p.tfar.chunk_mut(c),
        p.u.chunk_mut(c),
        p.v.chunk_mut(c),
        p.prim.chunk_mut(c),
    );
    let mut hit = [false; LANES];
    for l in 0..LANES {
        let (u, v, w) = (edge[0][l], edge[1][l], edge[2][l]);
        let sz = s[2][l];
        let det = u + v + w;
        let t_scaled = u * (sz * z[0][l]) + v * (sz * z[1][l]) + w * (sz * z[2][l]);
        let inv_det = 1.0 / det;
        let t = t_scaled * inv_det;
        let h = on[l] && det != 0.0 && det.abs() < f32::INFINITY && t > tnear[l] && t <= tfar[l];
        hit[l] = h;
        if ANY {
            tfar[l] = if h { f32::NEG_INFINITY } else { tfar[l] };
        } else {
            tfar[l] = if h { t } else { tfar[l] };
            bu[l] = if h { v * inv_det } else { bu[l] };
            bv[l] = if h { w * inv_det } else { bv[l] };
        }
        prim[l] = if h { id } else { prim[l] };
    }
    (bits(&hit), zero)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_round_trip() {
        for k in [
            [1, 2, 0],
            [2, 1, 0],
            [2, 0, 1],
            [0, 2, 1],
            [0, 1, 2],
            [1, 0, 2],
        ] {
            assert_eq!(unpack_axes(pack_axes(k)), k);
        }
    }
}
