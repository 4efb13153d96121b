//! Scene and ray generators and checks shared by the tests: the engine's toolkit
//! (`kinetrace_engine::testing`, re-exported) and what only a BVH needs (its presets, the
//! Möller–Trumbore reference, indexed soups, a camera).

use glam::Vec3;
use kinetrace_engine::geometry::intersect_moller_trumbore;
pub use kinetrace_engine::testing::{
    Rng, arb_rays_for, arb_triangles, check_closest, close, corners, icosphere, runner,
    watertight_t,
};
use kinetrace_engine::{Hit, Ray, Triangle};

use crate::{BvhSettings, TriangleTest};

/// Every preset with both leaf tests.
pub fn all_settings() -> Vec<BvhSettings> {
    let mut out = Vec::new();
    for s in [
        BvhSettings::fast(),
        BvhSettings::medium(),
        BvhSettings::high(),
    ] {
        for t in [TriangleTest::Watertight, TriangleTest::MollerTrumbore] {
            out.push(s.with_triangle_test(t));
        }
    }
    // Tiny parallel thresholds, so that the parallel paths run on small inputs too.
    let mut par = BvhSettings::medium();
    par.parallel_threshold = 2;
    par.parallel_binning_threshold = 0;
    out.push(par);
    out
}

/// Brute-force closest hit with Möller–Trumbore, the reference for BVHs built for it.
pub fn brute_moller_trumbore(tris: &[Triangle], ray: &Ray) -> Option<Hit> {
    let mut tfar = ray.tfar;
    let mut best = None;
    for (i, t) in tris.iter().enumerate() {
        if let Some((th, u, v)) = intersect_moller_trumbore(ray.origin, ray.dir, ray.tnear, tfar, t)
        {
            tfar = th;
            best = Some(Hit::soup(th, u, v, i as u32));
        }
    }
    best
}

/// The `t` at which Möller–Trumbore has `ray` meet `tri` within the ray's range.
pub fn moller_trumbore_t(ray: &Ray, tri: &Triangle) -> Option<f32> {
    intersect_moller_trumbore(ray.origin, ray.dir, ray.tnear, ray.tfar, tri).map(|h| h.0)
}

/// The triangle test a BVH built for `test` runs, as the `t_on` of [`check_closest`].
pub fn t_on(test: TriangleTest) -> fn(&Ray, &Triangle) -> Option<f32> {
    match test {
        TriangleTest::Watertight => watertight_t,
        TriangleTest::MollerTrumbore => moller_trumbore_t,
    }
}

/// A soup as indexed vertices and faces (three vertices a triangle, in order), for the
/// indexed update.
pub fn indexed_soup(tris: &[Triangle]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v = tris.iter().flatten().copied().collect();
    let f = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    (v, f)
}

/// True when `hit` is one of Möller–Trumbore's false positives: on a (nearly) collinear
/// triangle the determinant is rounding noise rather than zero, and the "hit" lies off the
/// triangle, outside its box. Brute force reports such hits wherever they fall; a BVH only
/// where the ray also enters the triangle's box, so the comparison skips these rays.
pub fn off_triangle(tris: &[Triangle], ray: &Ray, hit: Option<Hit>) -> bool {
    hit.is_some_and(|h| {
        let b = kinetrace_engine::Aabb::from_points(tris[h.prim as usize]);
        let pad = 1e-3 * (1.0 + b.diagonal());
        let p = ray.at(h.t);
        !(p.cmpge(b.min - pad).all() && p.cmple(b.max + pad).all())
    })
}

/// A pinhole camera's `w x h` tile from `eye` towards `target`, `fov` radians across:
/// unnormalised directions `forward + x right + y up`.
pub fn camera(eye: Vec3, target: Vec3, fov: f32, w: usize, h: usize) -> Vec<Ray> {
    let f = (target - eye).normalize();
    let right = f
        .cross(if f.y.abs() < 0.9 { Vec3::Y } else { Vec3::X })
        .normalize();
    let up = right.cross(f);
    let half = (0.5 * fov).tan();
    let s = |k: usize, n: usize| ((k as f32 + 0.5) / n as f32 * 2.0 - 1.0) * half;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| Ray::infinite(eye, f + s(x, w) * right + s(y, h) * up)))
        .collect()
}
