//! "Perfect splits" (Havran 2000; Wald and Havran 2006, section 4.4): the box of the part of
//! a triangle inside a cell, by Sutherland–Hodgman clipping of the triangle against the
//! cell's six planes.

use glam::Vec3;
use kinetrace_engine::{Aabb, Triangle};

/// Most vertices a triangle clipped by six planes has.
const MAX_VERTS: usize = 9;

/// The box of `tri ∩ cell`, padded outward by a few ulps of the triangle's coordinates (the
/// clipped corners are rounded) and cut to `cell`; empty when the triangle misses the cell.
/// Points on a plane count as inside, so a triangle touching the cell keeps a (flat) box.
pub(crate) fn clipped_bounds(tri: &Triangle, cell: &Aabb) -> Aabb {
    let tb = Aabb::from_points(*tri);
    if tb.min.cmpge(cell.min).all() && tb.max.cmple(cell.max).all() {
        return tb;
    }
    let mut poly = [Vec3::ZERO; MAX_VERTS];
    let mut n = 3;
    poly[..3].copy_from_slice(tri);
    for axis in 0..3 {
        for (plane, keep_above) in [(cell.min[axis], true), (cell.max[axis], false)] {
            n = clip_plane(&mut poly, n, axis, plane, keep_above);
            if n == 0 {
                return Aabb::EMPTY;
            }
        }
    }
    let b = Aabb::from_points(poly[..n].iter().copied());
    let scale = tb.min.abs().max(tb.max.abs()).max_element();
    let pad = Vec3::splat(8.0 * f32::EPSILON * scale);
    let out = Aabb::new((b.min - pad).max(cell.min), (b.max + pad).min(cell.max));
    if out.is_empty() { Aabb::EMPTY } else { out }
}

/// The polygon `poly[..n]` clipped to one side of the plane `p[axis] = plane`; returns the
/// new vertex count.
fn clip_plane(
    poly: &mut [Vec3; MAX_VERTS],
    n: usize,
    axis: usize,
    plane: f32,
    above: bool,
) -> usize {
    let inside = |p: &Vec3| {
        if above {
            p[axis] >= plane
        } else {
            p[axis] <= plane
        }
    };
    let src = *poly;
    let mut m = 0;
    for i in 0..n {
        let (a, b) = (src[i], src[(i + 1) % n]);
        let (ia, ib) = (inside(&a), inside(&b));
        if ia {
            poly[m] = a;
            m += 1;
        }
        if ia != ib && m < MAX_VERTS {
            let s = (plane - a[axis]) / (b[axis] - a[axis]);
            let mut q = a + s * (b - a);
            q[axis] = plane;
            poly[m] = q;
            m += 1;
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_triangle_crossing_a_cell_gets_the_box_of_its_part_inside() {
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0),
        ];
        let cell = Aabb::new(Vec3::new(2.0, -1.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        let b = clipped_bounds(&tri, &cell);
        assert!(
            (b.min.x - 2.0).abs() < 1e-5 && (b.max.x - 4.0).abs() < 1e-5,
            "{b:?}"
        );
        assert!(
            (b.max.y - 2.0).abs() < 1e-5,
            "the part right of x = 2 is below y = 2: {b:?}"
        );
        let away = Aabb::new(Vec3::new(3.0, 3.0, -1.0), Vec3::new(5.0, 5.0, 1.0));
        assert!(clipped_bounds(&tri, &away).is_empty());
    }

    #[test]
    fn touching_the_cell_keeps_a_flat_box() {
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let cell = Aabb::new(Vec3::new(1.0, -1.0, -1.0), Vec3::new(2.0, 1.0, 1.0));
        let b = clipped_bounds(&tri, &cell);
        assert!(
            !b.is_empty() && b.min.x == 1.0 && b.max.x < 1.0 + 1e-5,
            "{b:?}"
        );
    }
}
