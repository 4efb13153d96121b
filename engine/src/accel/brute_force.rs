//! The reference: every ray against every triangle, with the watertight test. Slow on
//! purpose and simple enough to trust.

use glam::{Affine3A, DVec3};

use super::{AccelStats, Intersector, TraversalStats};
use crate::geometry::{Aabb, Hit, Ray, Triangle, WatertightRay, intersect_watertight};

/// Brute-force intersection over a world-space triangle soup.
#[derive(Clone, Debug, Default)]
pub struct BruteForce {
    triangles: Vec<Triangle>,
    bounds: Aabb,
}

impl BruteForce {
    /// The reference over `triangles`, in the order given (`Hit::prim` indexes it).
    pub fn new(triangles: &[Triangle]) -> Self {
        let bounds = Aabb::from_points(triangles.iter().flatten().copied());
        Self {
            triangles: triangles.to_vec(),
            bounds,
        }
    }

    /// The triangles of `mesh` placed by `world_from_object`, appended as a soup.
    pub fn push_transformed(&mut self, triangles: &[Triangle], world_from_object: &Affine3A) {
        for t in triangles {
            let w = t.map(|p| world_from_object.transform_point3(p));
            self.bounds = self.bounds.union(Aabb::from_points(w));
            self.triangles.push(w);
        }
    }

    /// The triangles held.
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// Closest hit computed in f64 on the plane of each triangle (the inside test in f64
    /// too): the reference for precision tests. Returns `(t, prim)`.
    pub fn intersect_f64(&self, ray: &Ray) -> Option<(f64, u32)> {
        let o = ray.origin.as_dvec3();
        let d = ray.dir.as_dvec3();
        let mut best: Option<(f64, u32)> = None;
        for (i, t) in self.triangles.iter().enumerate() {
            let tri: [DVec3; 3] = t.map(|p| p.as_dvec3());
            if let Some((t, _, _)) = crate::geometry::intersect_f64(o, d, tri)
                && t > f64::from(ray.tnear)
                && t <= f64::from(ray.tfar)
                && best.is_none_or(|(bt, _)| t < bt)
            {
                best = Some((t, i as u32));
            }
        }
        best
    }
}

impl Intersector for BruteForce {
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        let mut wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
        let mut best = None;
        for (i, tri) in self.triangles.iter().enumerate() {
            if let Some((t, u, v)) = intersect_watertight(&wr, tri) {
                wr.tfar = t;
                best = Some(Hit::soup(t, u, v, i as u32));
            }
        }
        stats.rays += 1;
        stats.ray_tri_tests += self.triangles.len() as u64;
        best
    }

    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        let wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
        stats.rays += 1;
        for (i, tri) in self.triangles.iter().enumerate() {
            if intersect_watertight(&wr, tri).is_some() {
                stats.ray_tri_tests += i as u64 + 1;
                return true;
            }
        }
        stats.ray_tri_tests += self.triangles.len() as u64;
        false
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn stats(&self) -> AccelStats {
        AccelStats {
            nodes: 0,
            primitives: self.triangles.len(),
            bytes: self.triangles.len() * size_of::<Triangle>(),
            sah_cost: self.triangles.len() as f32,
        }
    }
}
