//! The contract every acceleration structure meets, and the brute-force reference that every
//! structure is tested against.

mod brute_force;
mod choice;
mod objects;

pub use brute_force::BruteForce;
pub use choice::{AccelKind, AccelMode, AccelSettings, RebuildHistory, Structure};
pub use objects::{ObjectBuilder, ObjectStructurePlugin, TopLevelBuilder};

use std::sync::Arc;

use bevy_ecs::component::Component;
use bevy_ecs::resource::Resource;

use crate::geometry::{Aabb, Hit, PACKET_RAYS, Ray, RayPacket};

/// A broken invariant a structure's `validate()` found (every structure's, one type): which
/// structure, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{structure}: {problem}")]
pub struct ValidationError {
    /// The structure checked ("BVH", "top level", "grid", "kd-tree").
    pub structure: &'static str,
    /// What is wrong, with the node, cell or triangle concerned.
    pub problem: String,
}

impl ValidationError {
    /// `problem` found in `structure`.
    pub fn new(structure: &'static str, problem: impl std::fmt::Display) -> Self {
        Self {
            structure,
            problem: problem.to_string(),
        }
    }
}

/// What one traversal did, counted into a local and added once per ray (pbrt-v4's
/// `bvhNodesVisited`), so the counters stay on in release builds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalStats {
    /// Rays traced.
    pub rays: u64,
    /// Inner or leaf nodes popped and tested.
    pub nodes_visited: u64,
    /// Ray–box slab tests.
    pub ray_box_tests: u64,
    /// Ray–triangle tests.
    pub ray_tri_tests: u64,
    /// Top-level instances entered (the ray moved into object space).
    pub instances_entered: u64,
}

impl TraversalStats {
    /// Runs one ray's traversal `f` with counters in a local (so they stay in registers),
    /// then adds them, with the ray itself, into `self` once.
    #[inline(always)]
    pub fn count_ray<R>(&mut self, f: impl FnOnce(&mut TraversalStats) -> R) -> R {
        let mut local = TraversalStats {
            rays: 1,
            ..TraversalStats::default()
        };
        let r = f(&mut local);
        self.add(&local);
        r
    }

    /// Adds the counts of a traversal made on behalf of rays already counted (a ray handed
    /// on to an instance's structure): everything but `rays`.
    pub fn add_inner(&mut self, other: &TraversalStats) {
        self.add(&TraversalStats { rays: 0, ..*other });
    }

    /// Adds another set of counts into this one.
    pub fn add(&mut self, other: &TraversalStats) {
        self.rays += other.rays;
        self.nodes_visited += other.nodes_visited;
        self.ray_box_tests += other.ray_box_tests;
        self.ray_tri_tests += other.ray_tri_tests;
        self.instances_entered += other.instances_entered;
    }
}

/// Size and quality of a structure, for `FrameStats` and `kinetrace info`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AccelStats {
    /// Nodes (inner and leaf) of all levels.
    pub nodes: usize,
    /// Primitives referenced by leaves (triangles, or instances for a top level).
    pub primitives: usize,
    /// Bytes held by nodes and primitive arrays.
    pub bytes: usize,
    /// SAH cost of the tree (lower is better), where the structure defines one.
    pub sah_cost: f32,
}

/// An acceleration structure that rays can be traced through.
///
/// `intersect` returns the closest hit with `tnear < t <= tfar`; `occluded` answers whether
/// any such hit exists and may stop at the first one. Both add what they did to `stats`.
pub trait Intersector: Send + Sync {
    /// Closest hit.
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit>;

    /// Any hit.
    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool;

    /// Closest hits for many rays, each traced alone (no packets): what a caller that wants
    /// single-ray traversal batches; the default calls [`Intersector::intersect`] per ray.
    fn intersect_each(&self, rays: &[Ray], hits: &mut [Option<Hit>], stats: &mut TraversalStats) {
        for (ray, hit) in rays.iter().zip(hits.iter_mut()) {
            *hit = self.intersect(ray, stats);
        }
    }

    /// Any-hit answers for many rays, each traced alone; the default calls
    /// [`Intersector::occluded`] per ray.
    fn occluded_each(&self, rays: &[Ray], occluded: &mut [bool], stats: &mut TraversalStats) {
        for (ray, occ) in rays.iter().zip(occluded.iter_mut()) {
            *occ = self.occluded(ray, stats);
        }
    }

    /// Closest hits of a packet of coherent rays (a screen tile's), into `hits[..rays.len()]`:
    /// a structure may trace them together; the hits are those of [`Intersector::intersect`].
    /// The default traces them one by one.
    fn intersect_packet(
        &self,
        rays: &RayPacket,
        hits: &mut [Option<Hit>],
        stats: &mut TraversalStats,
    ) {
        for (i, hit) in hits[..rays.len()].iter_mut().enumerate() {
            *hit = self.intersect(&rays.ray(i), stats);
        }
    }

    /// Any-hit answers of a packet of coherent rays, into `occluded[..rays.len()]`; the
    /// default traces them one by one.
    fn occluded_packet(&self, rays: &RayPacket, occluded: &mut [bool], stats: &mut TraversalStats) {
        for (i, occ) in occluded[..rays.len()].iter_mut().enumerate() {
            *occ = self.occluded(&rays.ray(i), stats);
        }
    }

    /// Closest hits for many coherent rays: [`Intersector::intersect_packet`] on packets of
    /// up to [`PACKET_RAYS`] of them, in order.
    fn intersect_many(&self, rays: &[Ray], hits: &mut [Option<Hit>], stats: &mut TraversalStats) {
        let mut packet = RayPacket::boxed();
        for (rs, hs) in rays.chunks(PACKET_RAYS).zip(hits.chunks_mut(PACKET_RAYS)) {
            packet.clear();
            rs.iter().for_each(|r| packet.push(r));
            self.intersect_packet(&packet, hs, stats);
        }
    }

    /// Any-hit answers for many coherent rays, as packets (see
    /// [`Intersector::intersect_many`]).
    fn occluded_many(&self, rays: &[Ray], occluded: &mut [bool], stats: &mut TraversalStats) {
        let mut packet = RayPacket::boxed();
        for (rs, os) in rays
            .chunks(PACKET_RAYS)
            .zip(occluded.chunks_mut(PACKET_RAYS))
        {
            packet.clear();
            rs.iter().for_each(|r| packet.push(r));
            self.occluded_packet(&packet, os, stats);
        }
    }

    /// World-space bounds of everything the structure holds.
    fn bounds(&self) -> Aabb;

    /// Size and quality.
    fn stats(&self) -> AccelStats;
}

/// The structure the trace stage shoots rays into, published by whichever accel plugin
/// updated it this frame. `None` until the first update; an empty scene publishes an empty
/// structure, not `None`.
#[derive(Resource, Default, Clone)]
pub struct SceneAccel(pub Option<Arc<dyn Intersector>>);

/// An entity's own object-space structure, built by a plugin other than the BVH's (a uniform
/// grid, a kd-tree). The BVH plugin's top level places it by the entity's `GlobalTransform`
/// exactly as it places an object-space BVH, sends it the rays (single or as packets, moved
/// into object space) that reach it, and names the entity in its hits; an entity carrying
/// one gets no BVH of its own.
#[derive(Component, Clone)]
pub struct ObjectAccel {
    /// The structure, in the entity's object space (`Hit::prim` indexes the mesh's
    /// triangles).
    pub accel: Arc<dyn Intersector>,
    /// What it is, for bench rows and `kinetrace info` ("grid", "kdtree").
    pub kind: &'static str,
}

impl core::fmt::Debug for ObjectAccel {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ObjectAccel")
            .field("kind", &self.kind)
            .field("bounds", &self.accel.bounds())
            .field("stats", &self.accel.stats())
            .finish()
    }
}
