//! Rays and hit records.

use bevy_ecs::entity::Entity;
use glam::{Affine3A, Vec3};

/// A ray `origin + t * dir` for `t` in `[tnear, tfar]`.
///
/// `dir` need not be unit length: a ray moved into object space keeps the un-normalised
/// direction so that `t` means the same distance in both spaces (Wald et al. 2003).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Start point.
    pub origin: Vec3,
    /// Direction (not necessarily normalised).
    pub dir: Vec3,
    /// Smallest accepted `t`.
    pub tnear: f32,
    /// Largest accepted `t`.
    pub tfar: f32,
}

impl Ray {
    /// A ray over `[tnear, tfar]`.
    pub const fn new(origin: Vec3, dir: Vec3, tnear: f32, tfar: f32) -> Self {
        Self {
            origin,
            dir,
            tnear,
            tfar,
        }
    }

    /// A ray over `[0, +inf)`.
    pub const fn infinite(origin: Vec3, dir: Vec3) -> Self {
        Self::new(origin, dir, 0.0, f32::INFINITY)
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.dir
    }

    /// This ray in the space `to_from_from` maps into: the origin as a point, the direction
    /// as a vector, not renormalised, `tnear` and `tfar` unchanged.
    #[inline]
    pub fn transformed(&self, to_from_from: &Affine3A) -> Ray {
        Ray {
            origin: to_from_from.transform_point3(self.origin),
            dir: to_from_from.transform_vector3(self.dir),
            tnear: self.tnear,
            tfar: self.tfar,
        }
    }
}

/// The closest (or any) intersection a structure found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f32,
    /// Triangle index within the object's mesh.
    pub prim: u32,
    /// The entity whose mesh was hit (`Entity::PLACEHOLDER` for structures over bare
    /// triangle soups).
    pub entity: Entity,
}

impl Hit {
    /// A hit on triangle `prim` of a soup, with no entity.
    pub const fn soup(t: f32, u: f32, v: f32, prim: u32) -> Self {
        Self {
            t,
            u,
            v,
            prim,
            entity: Entity::PLACEHOLDER,
        }
    }
}
