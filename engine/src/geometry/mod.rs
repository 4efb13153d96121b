//! Rays, hits, axis-aligned boxes and ray–triangle tests: the vocabulary shared by every
//! acceleration structure, so that shading never needs to know which structure found a hit.

mod aabb;
mod packet;
mod ray;
mod triangle;

pub use aabb::Aabb;
pub use packet::{PACKET_RAYS, RayPacket};
pub use ray::{Hit, Ray};
pub use triangle::{
    Triangle, WatertightRay, intersect_f64, intersect_moller_trumbore, intersect_watertight,
};
