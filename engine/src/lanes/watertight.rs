//! One triangle against the sixteen rays of a chunk with the watertight test of Woop, Benthin
//! and Wald 2013. Each lane performs exactly the operations of
//! [`crate::geometry::intersect_watertight`], in the same order (Rust never fuses a multiply
//! and an add on its own, so enabling FMA changes no result); a lane whose edge functions
//! include an exact zero is redone by that very function, which falls back to f64.

use glam::Vec3;

use super::{LANES, RayLanes, bits, blend};
use crate::geometry::{WatertightRay, intersect_watertight};

/// `axes` code of a chunk whose rays do not share one permutation.
pub const MIXED_AXES: u8 = u8::MAX;

/// The permutation packed as `kx | ky << 2 | kz << 4`.
#[inline(always)]
pub fn pack_axes(kx: u32, ky: u32, kz: u32) -> u8 {
    (kx | (ky << 2) | (kz << 4)) as u8
}

/// The permutation of a [`pack_axes`] code.
#[inline(always)]
pub fn unpack_axes(code: u8) -> [usize; 3] {
    let c = usize::from(code);
    [c & 3, (c >> 2) & 3, (c >> 4) & 3]
}

/// The triangle with corners `tri` (index `id`) against the rays of chunk `c` set in
/// `active`: records the hits within `(tnear, tfar]` ([`record_hits`]: the closest so far,
/// or the occlusion for `ANY`) and returns them.
///
/// PERF: when the chunk's rays share one axis permutation (the usual case for a tile), the
/// corners are permuted once for all lanes instead of by a select per lane and coordinate;
/// lanes whose edge functions are exactly zero are redone one by one ([`exact_lane`]), so
/// the vector loop stores nothing extra.
#[inline(always)]
pub fn watertight_chunk<const ANY: bool>(
    r: &mut RayLanes,
    c: usize,
    tri: &[[f32; 3]; 3],
    active: u16,
    id: u32,
) -> u16 {
    let (mut hit, zero) = match r.axes[c] {
        MIXED_AXES => {
            let k = [*r.k[0].chunk(c), *r.k[1].chunk(c), *r.k[2].chunk(c)];
            lanes::<ANY>(r, c, active, id, move |l, q| {
                // Selects between scalars (indexing by a lane's axis became gathers).
                let [x, y, z] = tri[q];
                let pick = |axis: u32| {
                    let xy = if axis == 0 { x } else { y };
                    if axis == 2 { z } else { xy }
                };
                [pick(k[0][l]), pick(k[1][l]), pick(k[2][l])]
            })
        }
        code => {
            // The six permutations, each with its corner offsets known at compile time: the
            // corners are permuted before the lane loop (inside it LLVM made each corner
            // coordinate a 16-lane gather).
            macro_rules! perm {
                ($($kx:literal $ky:literal $kz:literal),*) => {
                    match unpack_axes(code) {
                        $([$kx, $ky, $kz] => {
                            let corners: [[f32; 3]; 3] =
                                core::array::from_fn(|q| [tri[q][$kx], tri[q][$ky], tri[q][$kz]]);
                            lanes::<ANY>(r, c, active, id, move |_, q| corners[q])
                        })*
                        _ => unreachable!("a permutation of the three axes"),
                    }
                };
            }
            perm!(1 2 0, 2 1 0, 2 0 1, 0 2 1, 0 1 2, 1 0 2)
        }
    };
    let mut zero = zero & active;
    while zero != 0 {
        let l = zero.trailing_zeros() as usize;
        zero &= zero - 1;
        if exact_lane::<ANY>(r, c * LANES + l, tri, id) {
            hit |= 1 << l;
        }
    }
    hit
}

/// The vector part of [`watertight_chunk`]: `corner(l, q)` is corner `q` on lane `l`'s
/// permuted axes. Records the hits of the lanes of `active` whose edge functions are all
/// non-zero; returns those hits and the lanes with a zero edge function.
///
/// PERF: the hits are recorded here, not returned: returned as arrays, `t`, `u` and `v` were
/// split into scalars and stored lane by lane behind a branch each (measured in 9169eae).
#[inline(always)]
fn lanes<const ANY: bool>(
    r: &mut RayLanes,
    c: usize,
    active: u16,
    id: u32,
    corner: impl Fn(usize, usize) -> [f32; 3],
) -> (u16, u16) {
    let ok = [*r.ok[0].chunk(c), *r.ok[1].chunk(c), *r.ok[2].chunk(c)];
    let s = [
        *r.shear[0].chunk(c),
        *r.shear[1].chunk(c),
        *r.shear[2].chunk(c),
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
    let tnear = *r.tnear.chunk(c);
    let (tfar, bu, bv, prim) = (
        r.tfar.chunk_mut(c),
        r.u.chunk_mut(c),
        r.v.chunk_mut(c),
        r.prim.chunk_mut(c),
    );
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

/// Ray `i` against `tri` with the single-ray test itself (the rare lanes whose edge
/// functions include an exact zero, which it recomputes in f64); records a hit.
#[cold]
#[inline(never)]
fn exact_lane<const ANY: bool>(r: &mut RayLanes, i: usize, tri: &[[f32; 3]; 3], id: u32) -> bool {
    let v = |l: &[super::Lanes<f32>; 3]| Vec3::new(l[0].0[i], l[1].0[i], l[2].0[i]);
    let wr = WatertightRay::new(v(&r.o), v(&r.d), r.tnear.0[i], r.tfar.0[i]);
    let Some((t, u, w)) = intersect_watertight(&wr, &tri.map(Vec3::from_array)) else {
        return false;
    };
    if ANY {
        r.tfar.0[i] = f32::NEG_INFINITY;
    } else {
        r.tfar.0[i] = t;
        r.u.0[i] = u;
        r.v.0[i] = w;
    }
    r.prim.0[i] = id;
    true
}

/// The lanes of a chunk whose `prim` holds a triangle (a hit so far, or an occlusion).
#[inline(always)]
pub fn found(prim: &[u32; LANES]) -> u16 {
    !bits(&core::array::from_fn(|l| prim[l] == u32::MAX))
}

/// Writes the hits `hit` of a chunk: `tfar` becomes the hit distance (`-inf` for `ANY`, so
/// the ray enters nothing more), `u`, `v` the barycentrics (closest hits only), `prim` the
/// triangle (`ids`, per lane).
#[inline(always)]
pub fn record_hits<const ANY: bool>(
    hit: u16,
    (tfar, bu, bv, prim): (
        &mut [f32; LANES],
        &mut [f32; LANES],
        &mut [f32; LANES],
        &mut [u32; LANES],
    ),
    (t, u, v, ids): (&[f32; LANES], &[f32; LANES], &[f32; LANES], &[u32; LANES]),
) {
    if ANY {
        *tfar = blend(hit, &[f32::NEG_INFINITY; LANES], tfar);
    } else {
        *tfar = blend(hit, t, tfar);
        *bu = blend(hit, u, bu);
        *bv = blend(hit, v, bv);
    }
    *prim = blend(hit, ids, prim);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Triangle;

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
            let code = pack_axes(k[0] as u32, k[1] as u32, k[2] as u32);
            assert_ne!(code, MIXED_AXES);
            assert_eq!(unpack_axes(code), k);
        }
    }

    /// Every lane's hit, closest-hit and any-hit, is the single-ray test's, bit for bit, for
    /// rays sharing a permutation and rays that do not, and rays through a shared edge and
    /// corner (the f64 lanes).
    #[test]
    fn each_lane_is_the_single_ray_test() {
        let mut state = 11u32;
        let mut rng = move || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            (state >> 8) as f32 / (1u32 << 24) as f32
        };
        let tri: Triangle = [
            Vec3::new(-1.0, -1.0, 3.0),
            Vec3::new(1.0, -1.0, 3.5),
            Vec3::new(0.0, 1.0, 2.5),
        ];
        let corners = tri.map(|v| v.to_array());
        for mixed in [false, true] {
            let mut r = RayLanes::new();
            let n = 48;
            for i in 0..n {
                let o = Vec3::new(rng() - 0.5, rng() - 0.5, -rng());
                let mut target = Vec3::new(2.4 * rng() - 1.2, 2.4 * rng() - 1.2, 3.0);
                if i % 7 == 0 {
                    target = tri[i % 3]; // through a corner
                } else if i % 7 == 1 {
                    target = 0.5 * (tri[0] + tri[1]); // through an edge
                }
                let mut d = target - o;
                if mixed && i % 2 == 1 {
                    d = Vec3::new(d.z, d.x, d.y); // another major axis
                }
                r.set_ray(i, o, d, 0.0, if i % 5 == 0 { 0.9 } else { f32::INFINITY });
            }
            r.finish(n);
            assert_eq!(r.axes[0] == MIXED_AXES, mixed);
            let before = r.clone();
            let mut any = r.clone();
            let mut got = 0u32;
            let mut want = 0u32;
            for c in 0..r.chunks {
                let active = r.all()[c] & 0xFFF7; // lane 3 left out of every chunk
                let h = watertight_chunk::<false>(&mut r, c, &corners, active, 5);
                let ha = watertight_chunk::<true>(&mut any, c, &corners, active, 5);
                assert_eq!(h, ha);
                got += h.count_ones();
                for l in 0..LANES {
                    let i = c * LANES + l;
                    let ray = before.ray(i);
                    let wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
                    let single = intersect_watertight(&wr, &tri).filter(|_| active & (1 << l) != 0);
                    assert_eq!(h & (1 << l) != 0, single.is_some(), "ray {i}");
                    if let Some((t, u, v)) = single {
                        want += 1;
                        assert_eq!(r.tfar.0[i].to_bits(), t.to_bits());
                        assert_eq!(
                            (r.u.0[i].to_bits(), r.v.0[i].to_bits()),
                            (u.to_bits(), v.to_bits())
                        );
                        assert_eq!(r.prim.0[i], 5);
                        assert_eq!(any.tfar.0[i], f32::NEG_INFINITY);
                    } else {
                        assert_eq!(r.tfar.0[i].to_bits(), before.tfar.0[i].to_bits());
                        assert_eq!(r.prim.0[i], u32::MAX);
                    }
                }
            }
            assert_eq!(got, want);
            assert!(got >= 6, "the rays hit the triangle ({got}, mixed {mixed})");
        }
    }
}
