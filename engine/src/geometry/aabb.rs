//! Axis-aligned bounding boxes.

use glam::{Affine3A, Vec3};

/// An axis-aligned box. The empty box has `min = +inf`, `max = -inf`, so that growing it by
/// any point gives that point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Vec3,
    /// Largest corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The box that contains nothing.
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::INFINITY,
        max: Vec3::NEG_INFINITY,
    };

    /// The box from two corners.
    pub const fn new(min: Vec3, max: Vec3) -> Self {
        Self { min, max }
    }

    /// The smallest box around `points`.
    pub fn from_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        points.into_iter().fold(Self::EMPTY, |b, p| b.grow(p))
    }

    /// This box grown to contain `p`.
    #[inline]
    #[must_use]
    pub fn grow(self, p: Vec3) -> Self {
        Self {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box containing both.
    #[inline]
    #[must_use]
    pub fn union(self, other: Aabb) -> Self {
        Self {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    /// True when the box contains no point.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// `max - min`, zero for the empty box.
    #[inline]
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// The centre.
    #[inline]
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Length of the diagonal, zero for the empty box.
    pub fn diagonal(&self) -> f32 {
        self.extent().length()
    }

    /// Surface area, zero for the empty box.
    #[inline]
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Half the surface area: what SAH comparisons need.
    #[inline]
    pub fn half_area(&self) -> f32 {
        let e = self.extent();
        e.x * e.y + e.y * e.z + e.z * e.x
    }

    /// True when `p` lies inside or on the boundary.
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// The box around this box's eight corners after `m`.
    pub fn transformed(&self, m: &Affine3A) -> Aabb {
        if self.is_empty() {
            return Aabb::EMPTY;
        }
        // Arvo's method: each output axis is the sum of the per-column extremes.
        let mut out_min = m.translation;
        let mut out_max = m.translation;
        let cols = [m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis];
        for (i, col) in cols.iter().enumerate() {
            let a = *col * self.min[i];
            let b = *col * self.max[i];
            out_min += a.min(b);
            out_max += a.max(b);
        }
        Aabb {
            min: out_min.into(),
            max: out_max.into(),
        }
    }

    /// Slab test: the entry and exit `t` of `origin + t * dir` with the box, given
    /// `inv_dir = 1 / dir`, clipped to `[tnear, tfar]`; `None` when it misses.
    #[inline]
    pub fn intersect_ray(
        &self,
        origin: Vec3,
        inv_dir: Vec3,
        tnear: f32,
        tfar: f32,
    ) -> Option<(f32, f32)> {
        let t0 = (self.min - origin) * inv_dir;
        let t1 = (self.max - origin) * inv_dir;
        let tmin = t0.min(t1).max_element().max(tnear);
        let tmax = t0.max(t1).min_element().min(tfar);
        (tmin <= tmax).then_some((tmin, tmax))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_box_grows_to_point_and_has_no_area() {
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.surface_area(), 0.0);
        let b = Aabb::EMPTY.grow(Vec3::ONE);
        assert_eq!(b, Aabb::new(Vec3::ONE, Vec3::ONE));
    }

    #[test]
    fn transformed_box_contains_transformed_corners() {
        let b = Aabb::new(Vec3::new(-1.0, 0.0, 2.0), Vec3::new(3.0, 1.0, 5.0));
        let m = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 0.5, 1.0),
            glam::Quat::from_rotation_y(0.7) * glam::Quat::from_rotation_x(0.3),
            Vec3::new(10.0, -4.0, 1.0),
        );
        let t = b.transformed(&m);
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 { b.min.x } else { b.max.x },
                if i & 2 == 0 { b.min.y } else { b.max.y },
                if i & 4 == 0 { b.min.z } else { b.max.z },
            );
            let p = m.transform_point3(c);
            assert!(
                t.grow(p).extent().distance(t.extent()) < 1e-4,
                "corner {p} outside {t:?}"
            );
        }
    }

    #[test]
    fn slab_test_handles_axis_parallel_rays() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let dir = Vec3::new(1.0, 0.0, 0.0);
        let hit = b.intersect_ray(Vec3::new(-1.0, 0.5, 0.5), dir.recip(), 0.0, f32::INFINITY);
        assert_eq!(hit, Some((1.0, 2.0)));
        let miss = b.intersect_ray(Vec3::new(-1.0, 1.5, 0.5), dir.recip(), 0.0, f32::INFINITY);
        assert_eq!(miss, None);
    }
}
