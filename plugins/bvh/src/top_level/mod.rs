//! The top level of the two-level structure of Wald, Benthin and Slusallek 2003
//! ("Distributed interactive ray tracing of dynamic scenes"): a small binned-SAH BVH over
//! instance boxes (one instance per leaf, or for an instance under the identity, one subtree
//! of its BVH per leaf: `open.rs`), rebuilt whenever an instance moves, above object-space
//! BVHs that are kept. Rays walk its wide copy, as they do a [`Bvh`]'s (PERF: faster than
//! walking the binary tree; measured in 0d3fb83).
//!
//! A ray that reaches an instance is moved into the instance's object space once per visit,
//! the origin as a point and the direction as a vector, **not** renormalised, so `t` means
//! the same in both spaces and the closest hit so far bounds the object-space search; the
//! world-space ray is untouched (Embree `instance_intersector.cpp`, pbrt-v4
//! `TransformedPrimitive::Intersect`).

mod open;
mod packet;
pub(crate) mod system;

pub use system::TopLevel;

use std::sync::Arc;

use bevy_ecs::entity::Entity;
use glam::Affine3A;
use kinetrace_engine::{Aabb, AccelStats, Hit, Intersector, Ray, RayPacket, TraversalStats};

/// An object-space structure that is not one of this crate's BVHs (a grid, a kd-tree), placed
/// by the top level through [`ObjectRef::Custom`].
pub type Custom = Arc<dyn Intersector>;

use crate::build_binned::{self, Bounds};
use crate::node::{BvhNode, NodePair};
use crate::traverse::SharedSetup;
use crate::traverse_wide::{walk_any_wide, walk_closest_wide};
use crate::validate::{validate_permutation, validate_tree};
use crate::wide::{EMPTY_CHILD, LEAF_BIT, WideNode, collapse, leaf_ref};
use crate::{Bvh, BvhSettings};

/// One placed copy of an object-space BVH: 192 bytes, aligned to cache lines (tinybvh's
/// `BLASInstance`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Instance {
    /// Object to world.
    pub world_from_object: Affine3A,
    /// World to object: what a ray goes through on its way in.
    pub object_from_world: Affine3A,
    /// The object-space BVH's bounds after `world_from_object`.
    pub world_bounds: Aabb,
    /// What it places: one of [`Tlas::blases`] or one of [`Tlas::customs`].
    pub object: ObjectRef,
    /// The entity reported in [`Hit::entity`].
    pub entity: Entity,
    /// `world_from_object` is the identity: rays and packets skip the move into object space
    /// (and single rays reuse their world-space constants).
    pub identity: bool,
}

/// The object-space structure an [`Instance`] places.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectRef {
    /// A BVH, by its index in [`Tlas::blases`]: walked by the top level's own traversal.
    Bvh(u32),
    /// A structure of another kind, by its index in [`Tlas::customs`]: traced through
    /// [`Intersector`]'s methods (packets moved into object space as a [`RayPacket`]).
    Custom(u32),
}

const _: () = assert!(size_of::<Instance>() == 192 && align_of::<Instance>() == 64);

impl Instance {
    /// `ray` in this instance's object space (itself under the identity).
    #[inline(always)]
    pub fn to_object(&self, ray: &Ray) -> Ray {
        if self.identity {
            *ray
        } else {
            ray.transformed(&self.object_from_world)
        }
    }

    /// An instance of `blas` (whose object-space bounds are `object_bounds`) placed by
    /// `world_from_object`.
    pub fn new(
        world_from_object: Affine3A,
        object_bounds: &Aabb,
        blas: u32,
        entity: Entity,
    ) -> Self {
        Self {
            world_from_object,
            object_from_world: world_from_object.inverse(),
            world_bounds: object_bounds.transformed(&world_from_object),
            object: ObjectRef::Bvh(blas),
            entity,
            identity: world_from_object == Affine3A::IDENTITY,
        }
    }

    /// An instance of custom structure `custom` (an index into [`Tlas::customs`]) whose
    /// object-space bounds are `object_bounds`, placed by `world_from_object`.
    pub fn new_custom(
        world_from_object: Affine3A,
        object_bounds: &Aabb,
        custom: u32,
        entity: Entity,
    ) -> Self {
        Self {
            object: ObjectRef::Custom(custom),
            ..Self::new(world_from_object, object_bounds, custom, entity)
        }
    }
}

/// A top-level leaf: the subtree of one instance's BVH under `root`, a child reference of
/// that BVH's wide format (0: the whole BVH), with its world-space box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TopRef {
    /// The instance, an index into [`Tlas::instances`].
    pub inst: u32,
    /// Where in the instance's BVH rays start.
    pub root: u32,
    /// The subtree's box in world space.
    pub bounds: Aabb,
}

/// The top-level structure: a BVH whose leaves are instances of shared object-space BVHs
/// (and of any other object-space [`Intersector`], see [`Tlas::build_with_customs`]), or
/// subtrees of them ([`TopRef`], `tlas/open.rs`).
#[derive(Clone, Default)]
pub struct Tlas {
    pairs: Vec<NodePair>,
    ratios: Vec<f32>,
    /// The wide copy rays walk; a leaf reference names one of `refs`.
    wide: Vec<WideNode>,
    /// The leaves, in leaf order.
    refs: Vec<TopRef>,
    instances: Vec<Instance>,
    blases: Vec<Arc<Bvh>>,
    customs: Vec<Custom>,
    bounds: Aabb,
}

impl core::fmt::Debug for Tlas {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Tlas")
            .field("nodes", &(self.pairs.len() * 2))
            .field("instances", &self.instances.len())
            .field("blases", &self.blases.len())
            .field("customs", &self.customs.len())
            .field("bounds", &self.bounds)
            .finish()
    }
}

/// Top-level builds: one instance or subtree per leaf (entering one costs a second
/// traversal, and off the identity a transform, far more than a box test), everything
/// sequential (it is small).
const TLAS_SETTINGS: BvhSettings = BvhSettings {
    bins: 16,
    max_leaf_size: 1,
    traversal_cost: 1.0,
    intersection_cost: 1.0,
    parallel_threshold: u32::MAX,
    parallel_binning_threshold: u32::MAX,
    triangle_test: crate::TriangleTest::Watertight,
};

impl Tlas {
    /// The top level over `instances` of `blases` (each `Instance::blas` indexes
    /// `blases`). Instances of empty BVHs, or with a non-finite transform, are dropped: no
    /// ray can hit them.
    ///
    /// # Panics
    ///
    /// When an instance names a BVH past the end of `blases`.
    pub fn build(instances: &[Instance], blases: Vec<Arc<Bvh>>) -> Self {
        Self::build_with_customs(instances, blases, Vec::new())
    }

    /// [`Tlas::build`] where instances marked [`ObjectRef::Custom`] name one of `customs`
    /// (object-space structures of other kinds, traced through their [`Intersector`]
    /// methods). Instances of empty structures are dropped too.
    ///
    /// # Panics
    ///
    /// When an instance names a BVH or a custom structure past the end of its list.
    pub fn build_with_customs(
        instances: &[Instance],
        blases: Vec<Arc<Bvh>>,
        customs: Vec<Custom>,
    ) -> Self {
        Self::build_opening(
            instances,
            blases,
            customs,
            open::BUDGET,
            open::MIN_TRIANGLES,
        )
    }

    /// [`Tlas::build_with_customs`] with at most `budget` top-level leaves made by opening
    /// instances under the identity into subtrees of about `min_triangles` or more
    /// (`tlas/open.rs`; fewer leaves than instances: none opened).
    pub(crate) fn build_opening(
        instances: &[Instance],
        blases: Vec<Arc<Bvh>>,
        customs: Vec<Custom>,
        budget: usize,
        min_triangles: f32,
    ) -> Self {
        let kept: Vec<Instance> = instances
            .iter()
            .filter(|i| {
                let empty = match i.object {
                    ObjectRef::Custom(k) => customs[k as usize].bounds().is_empty(),
                    ObjectRef::Bvh(b) => blases[b as usize].is_empty(),
                };
                !empty
                    && !i.world_bounds.is_empty()
                    && i.world_bounds.min.is_finite()
                    && i.world_bounds.max.is_finite()
            })
            .copied()
            .collect();
        let refs = open::open(&kept, &blases, budget, min_triangles);
        let prims = refs
            .iter()
            .map(|r| Bounds {
                min: r.bounds.min.into(),
                max: r.bounds.max.into(),
            })
            .collect();
        let tree = build_binned::build(prims, &TLAS_SETTINGS, build_binned::LeafCost::Each);
        let (pairs, ratios) = tree.compact();
        let wide = collapse(&tree.slots, |leaf| {
            debug_assert_eq!(leaf.prim_count, 1, "one subtree per top-level leaf");
            LEAF_BIT | leaf.left_first
        });
        let refs = tree.order.iter().map(|&i| refs[i as usize]).collect();
        let mut tlas = Self {
            pairs,
            ratios,
            wide,
            refs,
            instances: kept,
            blases,
            customs,
            bounds: Aabb::EMPTY,
        };
        if let Some(root) = tlas.nodes().first() {
            tlas.bounds = root.aabb();
        }
        tlas
    }

    /// The top level of an empty scene.
    pub fn empty() -> Self {
        Self::default()
    }

    /// The nodes, laid out as a [`Bvh`]'s are.
    pub fn nodes(&self) -> &[BvhNode] {
        bytemuck::cast_slice(&self.pairs)
    }

    /// The instances.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// The leaves in leaf order: subtrees of the instances' BVHs.
    pub fn refs(&self) -> &[TopRef] {
        &self.refs
    }

    /// The wide copy rays walk (a leaf reference names one of [`Tlas::refs`]).
    pub(crate) fn wide_nodes(&self) -> &[WideNode] {
        &self.wide
    }

    /// The object-space BVHs the instances refer to.
    pub fn blases(&self) -> &[Arc<Bvh>] {
        &self.blases
    }

    /// The object-space structures of other kinds the [`ObjectRef::Custom`] instances refer
    /// to.
    pub fn customs(&self) -> &[Custom] {
        &self.customs
    }

    /// Checks the top-level tree as [`Bvh::validate`] does, each instance inside its leaf,
    /// and each instance's BVH index in range.
    pub fn validate(&self) -> Result<(), kinetrace_engine::ValidationError> {
        self.check()
            .map_err(|p| kinetrace_engine::ValidationError::new("top level", p))
    }

    /// [`Tlas::validate`]'s checks, the problem as text.
    fn check(&self) -> Result<(), String> {
        let inst = &self.instances;
        // The index an instance names and the length of the list it indexes.
        let named = |i: &Instance| match i.object {
            ObjectRef::Custom(k) => (k as usize, self.customs.len()),
            ObjectRef::Bvh(b) => (b as usize, self.blases.len()),
        };
        if let Some((k, i)) = inst.iter().enumerate().find(|(_, i)| {
            let (at, len) = named(i);
            at >= len
        }) {
            return Err(format!(
                "instance {k} names {:?} of {}",
                i.object,
                named(i).1
            ));
        }
        let refs = &self.refs;
        if let Some((j, r)) = refs
            .iter()
            .enumerate()
            .find(|(_, r)| r.inst as usize >= inst.len() || (r.root != 0 && !self.names_subtree(r)))
        {
            return Err(format!(
                "leaf {j} names subtree {:#x} of instance {}",
                r.root, r.inst
            ));
        }
        validate_tree(self.nodes(), &self.ratios, refs.len(), |j| {
            Some(refs[j].bounds)
        })?;
        // The wide copy names every leaf once, inside the box of its slot.
        let mut named = Vec::new();
        for (i, node) in self.wide.iter().enumerate() {
            for (lane, &r) in node.child.iter().enumerate() {
                if r == EMPTY_CHILD || r & LEAF_BIT == 0 {
                    if r != EMPTY_CHILD && r as usize <= i {
                        return Err(format!("wide node {i} lane {lane}: child {r} out of order"));
                    }
                    continue;
                }
                let j = leaf_ref(r).0;
                let (min, max) = node.child_box(lane);
                let b = refs
                    .get(j)
                    .ok_or(format!("wide leaf names leaf {j}"))?
                    .bounds;
                if !(b.min.cmpge(min).all() && b.max.cmple(max).all()) {
                    return Err(format!("leaf {j} outside its wide slot"));
                }
                named.push(j as u32);
            }
        }
        if named.len() != refs.len() {
            return Err(format!(
                "wide copy names {} of {} leaves",
                named.len(),
                refs.len()
            ));
        }
        validate_permutation(&named)?;
        // The leaves of each instance cover its BVH once: their triangle counts add up.
        let mut covered = vec![0usize; inst.len()];
        for r in refs {
            let i = &inst[r.inst as usize];
            covered[r.inst as usize] += match i.object {
                ObjectRef::Custom(_) => 1,
                ObjectRef::Bvh(b) => self.blases[b as usize].wide().triangles_under(r.root),
            };
        }
        for (k, i) in inst.iter().enumerate() {
            let whole = match i.object {
                ObjectRef::Custom(_) => 1,
                ObjectRef::Bvh(b) => self.blases[b as usize].wide().triangles_under(0),
            };
            if covered[k] != whole {
                return Err(format!(
                    "the leaves of instance {k} hold {} of its {whole} triangles",
                    covered[k]
                ));
            }
        }
        Ok(())
    }

    /// Whether `r.root` is a child reference in its instance's BVH (a node index in range, or
    /// a leaf reference whose block exists).
    fn names_subtree(&self, r: &TopRef) -> bool {
        let ObjectRef::Bvh(b) = self.instances[r.inst as usize].object else {
            return false;
        };
        let wide = self.blases[b as usize].wide();
        if r.root & LEAF_BIT == 0 {
            (r.root as usize) < wide.nodes.len()
        } else {
            leaf_ref(r.root).0 < wide.blocks.len()
        }
    }

    /// The instance whose object space is world space, with its BVH, when it is the only
    /// one and places a BVH: rays skip the top level and the move into object space.
    ///
    /// PERF: faster than walking a one-leaf top level and setting the ray up a second time
    /// (bunny as one instance under the identity; measured in e0fde41).
    #[inline]
    pub(crate) fn lone_identity(&self) -> Option<(&Instance, &Bvh)> {
        match self.instances.as_slice() {
            [only] if only.identity => match only.object {
                ObjectRef::Bvh(b) => Some((only, &self.blases[b as usize])),
                ObjectRef::Custom(_) => None,
            },
            _ => None,
        }
    }

    #[inline(always)]
    fn closest(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        if let Some((inst, blas)) = self.lone_identity() {
            let mut hit = blas.closest_hit(ray, stats)?;
            hit.entity = inst.entity;
            return Some(hit);
        }
        self.closest_from(0, ray, SharedSetup::new(ray), stats)
            .map(|(hit, _)| hit)
    }

    /// The closest hit of `ray` in the subtree of top-level child reference `start` (0: the
    /// whole top level), with the leaf-order index of the instance it lies in; `shared`
    /// holds `ray`'s constants.
    #[inline(always)]
    pub(crate) fn closest_from(
        &self,
        start: u32,
        ray: &Ray,
        mut shared: SharedSetup,
        stats: &mut TraversalStats,
    ) -> Option<(Hit, u32)> {
        let mut best: Option<(Hit, u32)> = None;
        let mut inner = TraversalStats::default();
        let top = shared.slab;
        walk_closest_wide(
            &self.wide,
            start,
            &top,
            ray,
            stats,
            #[inline(always)]
            |leaf, tfar| {
                let r = self.refs[leaf_ref(leaf).0];
                let k = r.inst as usize;
                let inst = &self.instances[k];
                inner.instances_entered += 1;
                let found = match inst.object {
                    ObjectRef::Custom(k) => {
                        let mut local = inst.to_object(ray);
                        local.tfar = *tfar;
                        self.custom_closest(k, &local, &mut inner)
                    }
                    ObjectRef::Bvh(b) if inst.identity => {
                        let local = Ray {
                            tfar: *tfar,
                            ..*ray
                        };
                        self.blases[b as usize].closest_hit_shared(
                            r.root,
                            &local,
                            &mut shared,
                            &mut inner,
                        )
                    }
                    ObjectRef::Bvh(b) => {
                        let mut local = inst.to_object(ray);
                        local.tfar = *tfar;
                        let mut own = SharedSetup::new(&local);
                        self.blases[b as usize]
                            .closest_hit_shared(r.root, &local, &mut own, &mut inner)
                    }
                };
                if let Some(mut hit) = found {
                    *tfar = hit.t;
                    hit.entity = inst.entity;
                    best = Some((hit, k as u32));
                }
            },
        );
        stats.add(&inner);
        best
    }

    #[inline(always)]
    fn any(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        if let Some((_, blas)) = self.lone_identity() {
            return blas.any_hit(ray, stats);
        }
        self.any_from(0, ray, SharedSetup::new(ray), stats)
    }

    /// Whether anything lies on `ray` in the subtree of top-level child reference `start`.
    #[inline(always)]
    pub(crate) fn any_from(
        &self,
        start: u32,
        ray: &Ray,
        mut shared: SharedSetup,
        stats: &mut TraversalStats,
    ) -> bool {
        let mut inner = TraversalStats::default();
        let top = shared.slab;
        let found = walk_any_wide(
            &self.wide,
            start,
            &top,
            ray,
            stats,
            #[inline(always)]
            |leaf| {
                let r = self.refs[leaf_ref(leaf).0];
                let inst = &self.instances[r.inst as usize];
                inner.instances_entered += 1;
                let blas = match inst.object {
                    ObjectRef::Custom(k) => {
                        return self.custom_any(k, &inst.to_object(ray), &mut inner);
                    }
                    ObjectRef::Bvh(b) => &self.blases[b as usize],
                };
                if inst.identity {
                    blas.any_hit_shared(r.root, ray, &mut shared, &mut inner)
                } else {
                    let local = inst.to_object(ray);
                    blas.any_hit_shared(r.root, &local, &mut SharedSetup::new(&local), &mut inner)
                }
            },
        );
        stats.add(&inner);
        found
    }
}

impl Tlas {
    /// The closest hit of object-space ray `local` in custom structure `k`.
    #[inline(never)]
    fn custom_closest(&self, k: u32, local: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        let mut own = TraversalStats::default();
        let hit = self.customs[k as usize].intersect(local, &mut own);
        stats.add_inner(&own);
        hit
    }

    /// Whether object-space ray `local` hits custom structure `k`.
    #[inline(never)]
    fn custom_any(&self, k: u32, local: &Ray, stats: &mut TraversalStats) -> bool {
        let mut own = TraversalStats::default();
        let hit = self.customs[k as usize].occluded(local, &mut own);
        stats.add_inner(&own);
        hit
    }
}

impl Intersector for Tlas {
    #[inline(always)]
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        stats.count_ray(
            #[inline(always)]
            |s| self.closest(ray, s),
        )
    }

    #[inline(always)]
    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        stats.count_ray(
            #[inline(always)]
            |s| self.any(ray, s),
        )
    }

    /// Each ray alone, the traversal compiled for the best SIMD level the CPU has.
    fn intersect_each(&self, rays: &[Ray], hits: &mut [Option<Hit>], stats: &mut TraversalStats) {
        crate::packet::single::intersect_each(self, rays, hits, stats);
    }

    /// Each ray alone (see `intersect_each`).
    fn occluded_each(&self, rays: &[Ray], occluded: &mut [bool], stats: &mut TraversalStats) {
        crate::packet::single::occluded_each(self, rays, occluded, stats);
    }

    /// As one packet (fewer than [`crate::MIN_PACKET`] rays: one by one); the hits are
    /// those of [`Intersector::intersect`], bit for bit.
    fn intersect_packet(
        &self,
        rays: &RayPacket,
        hits: &mut [Option<Hit>],
        stats: &mut TraversalStats,
    ) {
        packet::closest(self, rays, hits, stats);
    }

    /// As one packet (see `intersect_packet`).
    fn occluded_packet(&self, rays: &RayPacket, occluded: &mut [bool], stats: &mut TraversalStats) {
        packet::occluded(self, rays, occluded, stats);
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn stats(&self) -> AccelStats {
        let custom = self.customs.iter().map(|c| c.stats());
        let (custom_nodes, custom_bytes) =
            custom.fold((0, 0), |(n, b), s| (n + s.nodes, b + s.bytes));
        let blas_nodes: usize =
            self.blases.iter().map(|b| b.nodes().len()).sum::<usize>() + custom_nodes;
        let blas_bytes: usize = self.blases.iter().map(|b| b.bytes()).sum::<usize>() + custom_bytes;
        AccelStats {
            nodes: self.nodes().len() + blas_nodes,
            primitives: self.instances.len(),
            bytes: self.pairs.len() * size_of::<NodePair>()
                + self.wide.len() * size_of::<WideNode>()
                + self.ratios.len() * 4
                + self.instances.len() * size_of::<Instance>()
                + self.refs.len() * size_of::<TopRef>()
                + blas_bytes,
            sah_cost: 0.0,
        }
    }
}
