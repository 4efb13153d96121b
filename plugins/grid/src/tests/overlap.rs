//! The triangle–box test against a clipping reference: the triangle clipped by the box's six
//! planes in f64 (Sutherland–Hodgman) is non-empty exactly when they overlap. Cases within
//! a small margin of touching are decided by the box shrunk and grown by that margin.

use glam::{DVec3, Vec3};

use super::util::Rng;
use crate::tri_box_overlap;

/// Whether the triangle, clipped to the box `[lo, hi]`, keeps any point.
fn clip_reference(tri: &[Vec3; 3], lo: DVec3, hi: DVec3) -> bool {
    let mut poly: Vec<DVec3> = tri.iter().map(|p| p.as_dvec3()).collect();
    for a in 0..3 {
        for (bound, keep_below) in [(lo[a], false), (hi[a], true)] {
            let inside = |p: &DVec3| {
                if keep_below {
                    p[a] <= bound
                } else {
                    p[a] >= bound
                }
            };
            let mut out = Vec::new();
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                if inside(&p) {
                    out.push(p);
                }
                if inside(&p) != inside(&q) {
                    let s = (bound - p[a]) / (q[a] - p[a]);
                    let mut x = p + s * (q - p);
                    x[a] = bound;
                    out.push(x);
                }
            }
            poly = out;
            if poly.is_empty() {
                return false;
            }
        }
    }
    true
}

#[test]
fn overlap_matches_clipping_reference() {
    let mut rng = Rng(3);
    let (mut yes, mut no) = (0, 0);
    for i in 0..200_000 {
        let c = rng.cube() * 2.0;
        let half = Vec3::new(rng.f32(), rng.f32(), rng.f32()) * 0.8 + Vec3::splat(0.05);
        let scale = if i % 3 == 0 { 0.3 } else { 2.0 };
        let a = rng.cube() * 2.0;
        let mut tri = [a, a + rng.cube() * scale, a + rng.cube() * scale];
        if i % 7 == 0 {
            tri[2] = tri[1]; // a segment
        }
        if i % 11 == 0 {
            tri[1] = tri[0] + 0.5 * (tri[2] - tri[0]); // collinear
        }
        let got = tri_box_overlap(c, half, &tri);
        let (cd, hd) = (c.as_dvec3(), half.as_dvec3());
        let m = 1e-4;
        let inner = clip_reference(&tri, cd - hd + m, cd + hd - m);
        let outer = clip_reference(&tri, cd - hd - m, cd + hd + m);
        if inner {
            assert!(
                got,
                "case {i}: {tri:?} overlaps box {c} +- {half}, test says no"
            );
            yes += 1;
        }
        if !outer {
            assert!(
                !got,
                "case {i}: {tri:?} misses box {c} +- {half}, test says yes"
            );
            no += 1;
        }
    }
    assert!(
        yes > 5_000 && no > 50_000,
        "both outcomes exercised: {yes} / {no}"
    );
}

#[test]
fn overlap_rejects_triangles_only_the_bounding_box_test_accepts() {
    // A diagonal triangle whose bounding box covers the box's corner region but which
    // passes beside it: the nine edge axes separate them.
    let tri = [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    assert!(!tri_box_overlap(Vec3::splat(0.1), Vec3::splat(0.1), &tri));
    assert!(!tri_box_overlap(Vec3::splat(0.9), Vec3::splat(0.1), &tri));
    assert!(tri_box_overlap(
        Vec3::splat(1.0 / 3.0),
        Vec3::splat(0.05),
        &tri
    ));
}
