//! Ray queries for the game: [`RayCast`], a system parameter that traces rays through the
//! structures the update stage keeps (the same ones the frame is traced through), so that a
//! hit is on the meshes as they are drawn this frame, skinned and morphing ones posed.
//!
//! A system that runs after `Stage::Update` (in `PostUpdate`, `.after(Stage::Update)`) sees
//! this frame's geometry; one in `Update` sees the last frame's.
//!
//! ```
//! use bevy_ecs::prelude::*;
//! use kinetrace_engine::Ray;
//! use kinetrace_trace::{RayCast, RayFilter};
//!
//! fn line_of_sight(cast: RayCast, guard: Query<(Entity, &bevy_transform::components::GlobalTransform)>) {
//!     for (entity, at) in &guard {
//!         let ray = Ray::new(at.translation(), glam::Vec3::NEG_Z, 0.0, 50.0);
//!         if let Some(hit) = cast.closest(&ray, &RayFilter::Except(vec![entity])) {
//!             println!("{entity} sees {} at {}", hit.entity, hit.point);
//!         }
//!     }
//! }
//! # let mut world = World::new();
//! # world.init_resource::<kinetrace_engine::SceneAccel>();
//! # let mut system = IntoSystem::into_system(line_of_sight);
//! # system.initialize(&mut world);
//! # system.run((), &mut world).unwrap();
//! ```

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_transform::components::GlobalTransform;
use glam::Vec3;
use kinetrace_engine::{Hit, PosedVertices, Ray, SceneAccel, TraceMesh, TraversalStats};

/// A closest hit, with what a game wants of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// The entity whose mesh was hit.
    pub entity: Entity,
    /// Ray parameter: `point = origin + t * dir`.
    pub t: f32,
    /// World-space hit point.
    pub point: Vec3,
    /// World-space unit normal of the triangle as drawn this frame, facing the ray's origin.
    pub normal: Vec3,
    /// Triangle index in the entity's mesh.
    pub triangle: u32,
    /// Barycentric weights of the triangle's second and third vertices.
    pub barycentrics: (f32, f32),
}

/// Which entities a query may hit.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum RayFilter {
    /// Every mesh.
    #[default]
    All,
    /// Only these.
    Only(Vec<Entity>),
    /// All but these (the caster itself, say).
    Except(Vec<Entity>),
}

impl RayFilter {
    /// True when a hit on `entity` counts.
    pub fn admits(&self, entity: Entity) -> bool {
        match self {
            Self::All => true,
            Self::Only(e) => e.contains(&entity),
            Self::Except(e) => !e.contains(&entity),
        }
    }
}

/// Hits that a filter passes over before the query gives up on a ray (each costs one more
/// traversal from the rejected hit on).
const MAX_SKIPS: usize = 64;

/// Closest-hit and any-hit queries against this frame's structures (see the module).
#[derive(SystemParam)]
pub struct RayCast<'w, 's> {
    accel: Res<'w, SceneAccel>,
    meshes: Query<
        'w,
        's,
        (
            &'static TraceMesh,
            Option<&'static PosedVertices>,
            &'static GlobalTransform,
        ),
    >,
}

impl RayCast<'_, '_> {
    /// The closest hit along `ray` (within `tnear < t <= tfar`) on an entity `filter` admits.
    /// Hits on other entities are stepped over; a hit at exactly the same `t` as a rejected
    /// one is stepped over with it.
    pub fn closest(&self, ray: &Ray, filter: &RayFilter) -> Option<RayHit> {
        let accel = self.accel.0.as_deref()?;
        let mut stats = TraversalStats::default();
        let mut r = *ray;
        for _ in 0..MAX_SKIPS {
            let hit = accel.intersect(&r, &mut stats)?;
            if filter.admits(hit.entity) {
                return self.describe(ray, &hit);
            }
            r.tnear = hit.t;
        }
        None
    }

    /// True when something `filter` admits lies along `ray` within its interval.
    pub fn any(&self, ray: &Ray, filter: &RayFilter) -> bool {
        let Some(accel) = self.accel.0.as_deref() else {
            return false;
        };
        let mut stats = TraversalStats::default();
        match filter {
            RayFilter::All => accel.occluded(ray, &mut stats),
            _ => self.closest(ray, filter).is_some(),
        }
    }

    /// [`RayCast::closest`] for each ray.
    pub fn closest_many(&self, rays: &[Ray], filter: &RayFilter) -> Vec<Option<RayHit>> {
        let Some(accel) = self.accel.0.as_deref() else {
            return vec![None; rays.len()];
        };
        let mut hits = vec![None; rays.len()];
        let mut stats = TraversalStats::default();
        accel.intersect_each(rays, &mut hits, &mut stats);
        rays.iter()
            .zip(hits)
            .map(|(ray, hit)| match hit {
                Some(h) if filter.admits(h.entity) => self.describe(ray, &h),
                Some(_) => self.closest(ray, filter),
                None => None,
            })
            .collect()
    }

    /// [`RayCast::any`] for each ray.
    pub fn any_many(&self, rays: &[Ray], filter: &RayFilter) -> Vec<bool> {
        rays.iter().map(|r| self.any(r, filter)).collect()
    }

    /// The hit's point and the normal of its triangle as drawn (posed vertices when the
    /// entity deforms, placed by its `GlobalTransform`).
    fn describe(&self, ray: &Ray, hit: &Hit) -> Option<RayHit> {
        let (mesh, posed, placed) = self.meshes.get(hit.entity).ok()?;
        let m = &mesh.0;
        let posed = PosedVertices::of(posed, m);
        let corners = m.indices.get(hit.prim as usize)?.map(|k| {
            let p = posed.map_or(m.positions[k as usize], |p| p.positions[k as usize]);
            placed.affine().transform_point3(p)
        });
        let mut normal = (corners[1] - corners[0])
            .cross(corners[2] - corners[0])
            .normalize_or_zero();
        if normal.dot(ray.dir) > 0.0 {
            normal = -normal;
        }
        Some(RayHit {
            entity: hit.entity,
            t: hit.t,
            point: ray.at(hit.t),
            normal,
            triangle: hit.prim,
            barycentrics: (hit.u, hit.v),
        })
    }
}
