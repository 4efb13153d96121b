//! Triangle–box overlap by the separating axis theorem (Akenine-Möller 2001, "Fast 3D
//! triangle-box overlap testing"): a triangle and an axis-aligned box are disjoint exactly
//! when one of 13 axes separates them: the three box normals, the triangle's normal, and
//! the nine cross products of a box axis with a triangle edge.
//!
//! The build calls it with boxes padded by a small margin, so it errs on the side of
//! listing a triangle in a cell it only touches: traversal needs every cell a hit point can
//! lie in, never fewer.

use glam::Vec3;

/// Whether `tri` overlaps the box of centre `center` and half-size `half` (closed: touching
/// counts). Degenerate triangles (collinear or a point) overlap every box their segment
/// or point meets, as the 13 tests give.
#[inline]
pub fn tri_box_overlap(center: Vec3, half: Vec3, tri: &[Vec3; 3]) -> bool {
    let v = [tri[0] - center, tri[1] - center, tri[2] - center];
    // The box normals: the triangle's own box against this one.
    for a in 0..3 {
        let lo = v[0][a].min(v[1][a]).min(v[2][a]);
        let hi = v[0][a].max(v[1][a]).max(v[2][a]);
        if lo > half[a] || hi < -half[a] {
            return false;
        }
    }
    edge_axes_overlap(half, &v) && plane_overlap(half, &v)
}

/// The nine edge-cross-box-axis tests, with the triangle already relative to the box centre
/// (the box normals are tested by the caller or implied by its cell range).
#[inline(always)]
pub(crate) fn edge_axes_overlap(half: Vec3, v: &[Vec3; 3]) -> bool {
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    for edge in e {
        // axis = unit_a x edge, for a = x, y, z; written out so that each projection is
        // two products.
        let axes = [
            Vec3::new(0.0, -edge.z, edge.y),
            Vec3::new(edge.z, 0.0, -edge.x),
            Vec3::new(-edge.y, edge.x, 0.0),
        ];
        for axis in axes {
            let p0 = axis.dot(v[0]);
            let p1 = axis.dot(v[1]);
            let p2 = axis.dot(v[2]);
            let r = half.dot(axis.abs());
            let lo = p0.min(p1).min(p2);
            let hi = p0.max(p1).max(p2);
            if lo > r || hi < -r {
                return false;
            }
        }
    }
    true
}

/// The triangle's plane against the box: the box's projection on the normal must reach the
/// plane. The normal of a sliver (two nearly parallel edges) is mostly rounding, so the test
/// accepts within a bound on that rounding: it may keep a box it could have rejected, never
/// the other way round.
#[inline(always)]
pub(crate) fn plane_overlap(half: Vec3, v: &[Vec3; 3]) -> bool {
    let (e1, e2) = (v[1] - v[0], v[2] - v[0]);
    let n = e1.cross(e2);
    let d = n.dot(v[0]);
    let r = half.dot(n.abs());
    let scale = e1.abs().max_element() * e2.abs().max_element();
    let tol = 32.0 * f32::EPSILON * scale * (v[0].abs().max_element() + half.max_element());
    d.abs() <= r + tol
}

/// The separating-axis test of one triangle set up once for many boxes of one size (the
/// cells it may touch): per axis, the triangle's projected interval and the box's projected
/// radius, so that each box costs a dot product per axis with its centre.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TriSat {
    axes: [Vec3; 10],
    lo: [f32; 10],
    hi: [f32; 10],
    r: [f32; 10],
}

impl TriSat {
    /// The test of `tri` against boxes of half-size `half`: the nine edge axes and the
    /// normal (with the rounding bound of [`plane_overlap`]); the box normals are left to
    /// the caller's cell range.
    #[inline(always)]
    pub fn new(tri: &[Vec3; 3], half: Vec3) -> Self {
        let e = [tri[1] - tri[0], tri[2] - tri[1], tri[0] - tri[2]];
        let mut axes = [Vec3::ZERO; 10];
        for (k, edge) in e.iter().enumerate() {
            axes[3 * k] = Vec3::new(0.0, -edge.z, edge.y);
            axes[3 * k + 1] = Vec3::new(edge.z, 0.0, -edge.x);
            axes[3 * k + 2] = Vec3::new(-edge.y, edge.x, 0.0);
        }
        let (e1, e2) = (tri[1] - tri[0], tri[2] - tri[0]);
        axes[9] = e1.cross(e2);
        let mut lo = [0.0; 10];
        let mut hi = [0.0; 10];
        let mut r = [0.0; 10];
        let big = tri[0]
            .abs()
            .max(tri[1].abs())
            .max(tri[2].abs())
            .max_element()
            + half.max_element();
        for k in 0..10 {
            let a = axes[k];
            let p = [a.dot(tri[0]), a.dot(tri[1]), a.dot(tri[2])];
            lo[k] = p[0].min(p[1]).min(p[2]);
            hi[k] = p[0].max(p[1]).max(p[2]);
            // The rounding of projecting far from the origin (the per-box form subtracts two
            // large dot products where the centred form subtracted small ones).
            let tol = 32.0 * f32::EPSILON * a.abs().max_element() * big;
            let tol = if k == 9 {
                tol + 32.0 * f32::EPSILON * e1.abs().max_element() * e2.abs().max_element() * big
            } else {
                tol
            };
            r[k] = half.dot(a.abs()) + tol;
        }
        Self { axes, lo, hi, r }
    }

    /// Whether the box of centre `c` overlaps the triangle (on the ten axes).
    #[inline(always)]
    pub fn overlaps(&self, c: Vec3) -> bool {
        let mut sep = false;
        for k in 0..10 {
            let ac = self.axes[k].dot(c);
            sep |= self.lo[k] - ac > self.r[k] || self.hi[k] - ac < -self.r[k];
        }
        !sep
    }
}
