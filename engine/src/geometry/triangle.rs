//! Ray–triangle tests: the watertight test of Woop, Benthin and Wald (2013, "Watertight
//! Ray/Triangle Intersection", JCGT 2(1)) as the default, and Möller–Trumbore (1997) as the
//! fast, non-watertight alternative. Both are two-sided (no back-face culling) and accept
//! `tnear < t <= tfar`, as Embree does.

use glam::{DVec3, Vec3};

/// A triangle by its three corners.
pub type Triangle = [Vec3; 3];

/// The per-ray constants of the watertight test: the axis permutation that makes the ray's
/// largest direction component `z`, and the shear that maps the ray onto `+z`.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    origin: Vec3,
    k: [usize; 3],
    shear: Vec3,
    tnear: f32,
    /// Largest accepted `t`: traversal lowers it as closer hits are found.
    pub tfar: f32,
}

impl WatertightRay {
    /// The constants for `origin + t * dir`, `t` in `(tnear, tfar]`.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3, tnear: f32, tfar: f32) -> Self {
        let a = dir.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        // Keep the winding: swapping x and y when the major component is negative.
        if dir[kz] < 0.0 {
            core::mem::swap(&mut kx, &mut ky);
        }
        let shear = Vec3::new(dir[kx] / dir[kz], dir[ky] / dir[kz], 1.0 / dir[kz]);
        Self {
            origin,
            k: [kx, ky, kz],
            shear,
            tnear,
            tfar,
        }
    }

    /// The ray's start point.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// The axis permutation `[kx, ky, kz]`: `kz` is the direction's largest component.
    pub fn axes(&self) -> [usize; 3] {
        self.k
    }

    /// The shear `(dx / dz, dy / dz, 1 / dz)` in permuted axes.
    pub fn shear(&self) -> Vec3 {
        self.shear
    }
}

/// The watertight test. Returns `(t, u, v)` with `u`, `v` the barycentric weights of `v1` and
/// `v2`. A ray through a shared edge or vertex hits at least one of the triangles that share
/// it; edge functions that are exactly zero are recomputed in f64, as the paper prescribes.
#[inline]
pub fn intersect_watertight(ray: &WatertightRay, tri: &Triangle) -> Option<(f32, f32, f32)> {
    let [kx, ky, kz] = ray.k;
    let s = ray.shear;
    let a = tri[0] - ray.origin;
    let b = tri[1] - ray.origin;
    let c = tri[2] - ray.origin;
    let ax = a[kx] - s.x * a[kz];
    let ay = a[ky] - s.y * a[kz];
    let bx = b[kx] - s.x * b[kz];
    let by = b[ky] - s.y * b[kz];
    let cx = c[kx] - s.x * c[kz];
    let cy = c[ky] - s.y * c[kz];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        let (ax, ay, bx, by, cx, cy) = (
            f64::from(ax),
            f64::from(ay),
            f64::from(bx),
            f64::from(by),
            f64::from(cx),
            f64::from(cy),
        );
        u = (cx * by - cy * bx) as f32;
        v = (ax * cy - ay * cx) as f32;
        w = (bx * ay - by * ax) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let t_scaled = u * (s.z * a[kz]) + v * (s.z * b[kz]) + w * (s.z * c[kz]);
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > ray.tnear && t <= ray.tfar) {
        return None;
    }
    Some((t, v * inv_det, w * inv_det))
}

/// Möller–Trumbore in f32: fewer operations, but a ray through a shared edge can slip
/// between the two triangles. Returns `(t, u, v)` as [`intersect_watertight`] does.
#[inline]
pub fn intersect_moller_trumbore(
    origin: Vec3,
    dir: Vec3,
    tnear: f32,
    tfar: f32,
    tri: &Triangle,
) -> Option<(f32, f32, f32)> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv_det = 1.0 / det;
    let s = origin - tri[0];
    let u = s.dot(p) * inv_det;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv_det;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv_det;
    (t > tnear && t <= tfar).then_some((t, u, v))
}

/// The exact ray parameter of the plane hit and the barycentrics in f64: the reference that
/// precision tests compare against. `None` when the ray misses or is parallel.
pub fn intersect_f64(origin: DVec3, dir: DVec3, tri: [DVec3; 3]) -> Option<(f64, f64, f64)> {
    let e1 = tri[1] - tri[0];
    let e2 = tri[2] - tri[0];
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return None;
    }
    let s = origin - tri[0];
    let u = s.dot(p) / det;
    let q = s.cross(e1);
    let v = dir.dot(q) / det;
    if u < 0.0 || v < 0.0 || u + v > 1.0 {
        return None;
    }
    Some((e2.dot(q) / det, u, v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Triangle {
        [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ]
    }

    #[test]
    fn both_tests_agree_on_a_simple_hit_from_either_side() {
        for dz in [-1.0f32, 1.0] {
            let o = Vec3::new(0.25, 0.25, -dz * 2.0);
            let d = Vec3::new(0.0, 0.0, dz);
            let w = intersect_watertight(&WatertightRay::new(o, d, 0.0, f32::INFINITY), &tri())
                .unwrap();
            let m = intersect_moller_trumbore(o, d, 0.0, f32::INFINITY, &tri()).unwrap();
            assert!((w.0 - 2.0).abs() < 1e-6 && (m.0 - 2.0).abs() < 1e-6);
            assert!(
                (w.1 - 0.25).abs() < 1e-6 && (w.2 - 0.25).abs() < 1e-6,
                "{w:?}"
            );
            assert!(
                (m.1 - 0.25).abs() < 1e-6 && (m.2 - 0.25).abs() < 1e-6,
                "{m:?}"
            );
        }
    }

    #[test]
    fn range_is_open_at_tnear_and_closed_at_tfar() {
        let o = Vec3::new(0.25, 0.25, -2.0);
        let d = Vec3::Z;
        assert!(intersect_watertight(&WatertightRay::new(o, d, 2.0, 5.0), &tri()).is_none());
        assert!(intersect_watertight(&WatertightRay::new(o, d, 0.0, 2.0), &tri()).is_some());
        assert!(intersect_watertight(&WatertightRay::new(o, d, 0.0, 1.999), &tri()).is_none());
    }

    #[test]
    fn degenerate_triangles_never_hit() {
        let o = Vec3::new(0.0, 0.0, -1.0);
        let flat = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        let point = [Vec3::ZERO; 3];
        let nan = [Vec3::splat(f32::NAN), Vec3::X, Vec3::Y];
        for t in [flat, point, nan] {
            assert!(
                intersect_watertight(&WatertightRay::new(o, Vec3::Z, 0.0, f32::INFINITY), &t)
                    .is_none()
            );
            assert!(intersect_moller_trumbore(o, Vec3::Z, 0.0, f32::INFINITY, &t).is_none());
        }
    }

    #[test]
    fn shared_edge_is_hit_by_one_of_the_two_triangles() {
        let quad = [
            [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
            ],
            [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 1.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
        ];
        for i in 1..1000 {
            let s = i as f32 / 1000.0;
            let r = WatertightRay::new(
                Vec3::new(s, s, -1.0),
                Vec3::new(0.3, 0.3, 1.0),
                0.0,
                f32::INFINITY,
            );
            let r = WatertightRay::new(
                Vec3::new(s - 0.3, s - 0.3, -1.0),
                Vec3::new(0.3, 0.3, 1.0),
                r.tnear,
                r.tfar,
            );
            assert!(
                quad.iter().any(|t| intersect_watertight(&r, t).is_some()),
                "slipped through at {s}"
            );
        }
    }
}
