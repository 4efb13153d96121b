//! The per-chunk kernels: one box or one triangle against sixteen rays, written as loops over
//! the lanes that LLVM vectorises (AVX-512: one register per value; AVX2: two; SSE2 or
//! NEON: four). Each lane performs exactly the operations, in the same order, of the
//! single-ray tests ([`crate::traverse_wide::WideSlab`], [`crate::tri4`]), so packet and
//! single-ray traversal agree bit for bit on every box and triangle they test. (Rust never
//! fuses a multiply and an add on its own, so enabling FMA changes no result.)

use super::{LANES, Packet};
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
    let o = [p.o[0].chunk(c), p.o[1].chunk(c), p.o[2].chunk(c)];
    let inv = [p.inv[0].chunk(c), p.inv[1].chunk(c), p.inv[2].chunk(c)];
    let invf = [
        p.inv_far[0].chunk(c),
        p.inv_far[1].chunk(c),
        p.inv_far[2].chunk(c),
    ];
    let tnear = p.tnear.chunk(c);
    let tfar = p.tfar.chunk(c);
    let mut enter = [false; LANES];
    for l in 0..LANES {
        let mut tmin = tnear[l];
        let mut tmax = tfar[l];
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

/// The lanes set in `m` as bits ([`kinetrace_engine::simd::lane_bits`]).
pub(crate) use kinetrace_engine::simd::lane_bits as bits;

/// Triangle `lane` of block `tri` (input index `id`) against the rays of chunk `c` set in
/// `active`, with the watertight test (Woop, Benthin and Wald 2013) as
/// [`crate::tri4::WatertightRay4`] computes it; the rays that hit within `(tnear, tfar]` are
/// recorded ([`record`]) and returned.
///
/// PERF: when the chunk's rays share one axis permutation (the usual case for a tile), the
/// corners are permuted once for all lanes instead of by a select per lane and coordinate;
/// lanes whose edge functions are exactly zero are redone by [`watertight_lane`], which
/// falls back to f64 as the single-ray test does, so the vector loop stores nothing extra.
#[inline(always)]
pub(crate) fn watertight_chunk<const ANY: bool>(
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
    let tri_c = [corner(0), corner(1), corner(2)];
    let (hit, zero) = match p.axes[c] {
        MIXED_AXES => {
            let k = [*p.k[0].chunk(c), *p.k[1].chunk(c), *p.k[2].chunk(c)];
            watertight_lanes::<ANY>(p, c, active, id, move |l, q| {
                // Selects between scalars (indexing by a lane's axis became gathers).
                let [x, y, z] = tri_c[q];
                let pick = |axis: u32| {
                    let xy = if axis == 0 { x } else { y };
                    if axis == 2 { z } else { xy }
                };
                [pick(k[0][l]), pick(k[1][l]), pick(k[2][l])]
            })
        }
        code => {
            // The six permutations, each with its corner offsets known at compile time.
            macro_rules! perm {
                ($($kx:literal $ky:literal $kz:literal),*) => {
                    match unpack_axes(code) {
                        $([$kx, $ky, $kz] => {
                            // Loaded once, before the lane loop: inside it LLVM made each
                            // corner coordinate a 16-lane gather.
                            let v = &tri.v;
                            let corners: [[f32; 3]; 3] = core::array::from_fn(|q| {
                                [v[3 * q + $kx][lane], v[3 * q + $ky][lane], v[3 * q + $kz][lane]]
                            });
                            watertight_lanes::<ANY>(p, c, active, id, move |_, q| corners[q])
                        })*
                        _ => unreachable!("a permutation of the three axes"),
                    }
                };
            }
            perm!(1 2 0, 2 1 0, 2 0 1, 0 2 1, 0 1 2, 1 0 2)
        }
    };
    let mut hit = hit;
    let mut zero = zero & active;
    while zero != 0 {
        let l = zero.trailing_zeros() as usize;
        zero &= zero - 1;
        let i = c * LANES + l;
        let (h, t, u, v) = watertight_lane(p, i, &tri_c);
        if h {
            record::<ANY>(p, i, t, u, v, id);
            hit |= 1 << l;
        }
    }
    hit
}

/// Records a hit of ray `i` on triangle `id`: its closest so far (`t`, `u`, `v`), or, for
/// any-hit walks, its occlusion (`tfar = -inf`).
#[inline(always)]
fn record<const ANY: bool>(p: &mut Packet, i: usize, t: f32, u: f32, v: f32, id: u32) {
    if ANY {
        p.tfar.0[i] = f32::NEG_INFINITY;
    } else {
        p.tfar.0[i] = t;
        p.u.0[i] = u;
        p.v.0[i] = v;
    }
    p.prim.0[i] = id;
}

/// `axes` code of a chunk whose rays do not share one permutation.
pub(crate) const MIXED_AXES: u8 = u8::MAX;

/// The permutation packed as `kx | ky << 2 | kz << 4`.
#[inline(always)]
pub(crate) fn pack_axes(kx: u32, ky: u32, kz: u32) -> u8 {
    (kx | (ky << 2) | (kz << 4)) as u8
}

#[inline(always)]
fn unpack_axes(code: u8) -> [usize; 3] {
    let c = usize::from(code);
    [c & 3, (c >> 2) & 3, (c >> 4) & 3]
}

/// The vector part of [`watertight_chunk`]: `corner(l, q)` is corner `q` on lane `l`'s
/// permuted axes. Records the hits of the lanes of `active` whose edge functions are all
/// non-zero; returns those hits and the lanes with a zero edge function.
///
/// PERF: the hits are recorded here, not returned: returned as arrays, `t`, `u` and `v` were
/// split into scalars and stored lane by lane behind a branch each (measured in 9169eae).
#[inline(always)]
fn watertight_lanes<const ANY: bool>(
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
    // Pass 1: the edge functions. Most tests end here: no lane inside the triangle.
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
    // Pass 2: distance and barycentrics, as the single-ray test computes them, recorded
    // where they hit.
    let tnear = *p.tnear.chunk(c);
    let (tfar, bu, bv, prim) = (
        p.tfar.chunk_mut(c),
        p.u.chunk_mut(c),
        p.v.chunk_mut(c),
        p.prim.chunk_mut(c),
    );
    // PERF: each lane's result is blended in by the hit mask (`record_hits`): a select on
    // the lanes' flags as `[bool; 16]` stayed scalar (measured in 56757b2).
    let (mut ok, mut t, mut hu, mut hv) = (
        [false; LANES],
        [0.0f32; LANES],
        [0.0f32; LANES],
        [0.0f32; LANES],
    );
    for l in 0..LANES {
        let (u, v, w) = (edge[0][l], edge[1][l], edge[2][l]);
        let sz = s[2][l];
        let det = u + v + w;
        let t_scaled = u * (sz * z[0][l]) + v * (sz * z[1][l]) + w * (sz * z[2][l]);
        let inv_det = 1.0 / det;
        let tl = t_scaled * inv_det;
        ok[l] = det != 0.0 && det.abs() < f32::INFINITY && tl > tnear[l] && tl <= tfar[l];
        t[l] = tl;
        hu[l] = v * inv_det;
        hv[l] = w * inv_det;
    }
    let hit = live & bits(&ok);
    record_hits::<ANY>(hit, (tfar, bu, bv, prim), (&t, &hu, &hv, &[id; LANES]));
    (hit, zero)
}

/// The lanes of a chunk whose `prim` holds a triangle (a hit so far, or an occlusion).
#[inline(always)]
pub(crate) fn found(prim: &[u32; LANES]) -> u16 {
    !bits(&core::array::from_fn(|l| prim[l] == u32::MAX))
}

/// Writes the hits `hit` of a chunk: `tfar` becomes the hit distance (`-inf` for `ANY`, so
/// the ray enters nothing more), `u`, `v` the barycentrics (closest hits only), `prim` the
/// triangle (`ids`, per lane).
#[inline(always)]
pub(crate) fn record_hits<const ANY: bool>(
    hit: u16,
    (tfar, bu, bv, prim): (
        &mut [f32; LANES],
        &mut [f32; LANES],
        &mut [f32; LANES],
        &mut [u32; LANES],
    ),
    (t, u, v, ids): (&[f32; LANES], &[f32; LANES], &[f32; LANES], &[u32; LANES]),
) {
    use super::walk::blend;
    if ANY {
        *tfar = blend(hit, &[f32::NEG_INFINITY; LANES], tfar);
    } else {
        *tfar = blend(hit, t, tfar);
        *bu = blend(hit, u, bu);
        *bv = blend(hit, v, bv);
    }
    *prim = blend(hit, ids, prim);
}

/// Ray `i` of `p` against the triangle `tri` with the watertight test, one lane's worth,
/// the zero edge functions recomputed in f64 (the rare lanes of [`watertight_chunk`]).
#[inline(never)]
#[cold]
fn watertight_lane(p: &Packet, i: usize, tri: &[[f32; 3]; 3]) -> (bool, f32, f32, f32) {
    let k = [p.k[0].0[i], p.k[1].0[i], p.k[2].0[i]].map(|a| a as usize);
    let ok = [p.ok[0].0[i], p.ok[1].0[i], p.ok[2].0[i]];
    let [sx, sy, sz] = [p.shear[0].0[i], p.shear[1].0[i], p.shear[2].0[i]];
    let rel = |v: &[f32; 3]| (v[k[0]] - ok[0], v[k[1]] - ok[1], v[k[2]] - ok[2]);
    let (ra, rb, rc) = (rel(&tri[0]), rel(&tri[1]), rel(&tri[2]));
    let (ax, ay) = (ra.0 - sx * ra.2, ra.1 - sy * ra.2);
    let (bx, by) = (rb.0 - sx * rb.2, rb.1 - sy * rb.2);
    let (cx, cy) = (rc.0 - sx * rc.2, rc.1 - sy * rc.2);
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        let [ax, ay, bx, by, cx, cy] = [ax, ay, bx, by, cx, cy].map(f64::from);
        u = (cx * by - cy * bx) as f32;
        v = (ax * cy - ay * cx) as f32;
        w = (bx * ay - by * ax) as f32;
    }
    let neg = u < 0.0 || v < 0.0 || w < 0.0;
    let pos = u > 0.0 || v > 0.0 || w > 0.0;
    let det = u + v + w;
    let t_scaled = u * (sz * ra.2) + v * (sz * rb.2) + w * (sz * rc.2);
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    let hit = !(neg && pos)
        && det != 0.0
        && det.abs() < f32::INFINITY
        && t > p.tnear.0[i]
        && t <= p.tfar.0[i];
    (hit, t, v * inv_det, w * inv_det)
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
    let o = [*p.o[0].chunk(c), *p.o[1].chunk(c), *p.o[2].chunk(c)];
    let d = [*p.d[0].chunk(c), *p.d[1].chunk(c), *p.d[2].chunk(c)];
    let tnear = *p.tnear.chunk(c);
    let (tfar, bu, bv, prim) = (
        p.tfar.chunk_mut(c),
        p.u.chunk_mut(c),
        p.v.chunk_mut(c),
        p.prim.chunk_mut(c),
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
