//! The top level's systems: rebuilt from every placed entity (a BVH's [`Blas`], or another
//! kind's [`ObjectAccel`]) only when an instance moved, appeared, went away or had its
//! structure replaced or refitted, and published as the scene's [`SceneAccel`]. The top level
//! serves every kind of object structure; the BVH plugin runs these systems because the top
//! level is itself a BVH over the instances.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{AlphaMasked, FrameStats, ObjectAccel, SceneAccel, TraceMesh};

use crate::deforming::DeformingBlas;
use crate::{Blas, Bvh, Instance, Tlas};

/// The current top level, replaced (never mutated) when it is rebuilt.
#[derive(Resource, Clone, Debug, Default)]
pub struct TopLevel(pub Arc<Tlas>);

/// What makes the top level stale: an instance moved, was placed, or got a new structure.
type MovedOrNew = (
    With<TraceMesh>,
    Or<(
        Changed<GlobalTransform>,
        Changed<Blas>,
        Changed<ObjectAccel>,
        Changed<AlphaMasked>,
    )>,
);

/// Entities the top level places: with a BVH or a structure of another kind.
type Placed = Or<(With<Blas>, With<ObjectAccel>)>;

/// Removals that change the set of instances.
type Removed<'w, 's> = (
    RemovedComponents<'w, 's, TraceMesh>,
    RemovedComponents<'w, 's, Blas>,
    RemovedComponents<'w, 's, ObjectAccel>,
    RemovedComponents<'w, 's, AlphaMasked>,
);

/// What the top level reads of an instance: a BVH, or a structure of another kind (which
/// wins when both are there for a frame).
type InstanceRow = (
    Entity,
    Option<&'static Blas>,
    Option<&'static ObjectAccel>,
    &'static GlobalTransform,
    Option<&'static DeformingBlas>,
    Option<&'static AlphaMasked>,
);

/// Rebuilds the top level when an instance moved, got a new or refitted BVH, or lost its
/// mesh (or was despawned), or when another system replaced [`TopLevel`] (the deforming
/// update lets go of it to refit in place); otherwise leaves it untouched.
pub(crate) fn build_tlas(
    mut top: ResMut<TopLevel>,
    mut stats: ResMut<FrameStats>,
    mut built_once: Local<bool>,
    changed: Query<(), (Placed, MovedOrNew)>,
    (mut removed_mesh, mut removed_blas, mut removed_custom, mut removed_mask): Removed,
    instances: Query<InstanceRow, With<TraceMesh>>,
) {
    // Read removals first, so that they are consumed whatever else happens.
    let removed = removed_mesh.read().count()
        + removed_blas.read().count()
        + removed_custom.read().count()
        + removed_mask.read().count();
    if *built_once && removed == 0 && changed.is_empty() && !top.is_changed() {
        stats.instances = top.bypass_change_detection().0.instances().len() as u64;
        return;
    }
    let start = Instant::now();
    let mut index: HashMap<*const Bvh, u32> = HashMap::new();
    let mut blases: Vec<Arc<Bvh>> = Vec::new();
    let mut custom_index: HashMap<*const (), u32> = HashMap::new();
    let mut customs: Vec<crate::Custom> = Vec::new();
    let mut list = Vec::with_capacity(instances.iter().len());
    let mut masked_index: HashMap<(*const Bvh, *const kinetrace_engine::AlphaMask), u32> =
        HashMap::new();
    for (entity, blas, custom, transform, own, mask) in &instances {
        if let Some(custom) = custom {
            // Instances of one mesh share its structure, as they share a BVH.
            let key = Arc::as_ptr(&custom.accel).cast::<()>();
            let k = *custom_index.entry(key).or_insert_with(|| {
                customs.push(custom.accel.clone());
                customs.len() as u32 - 1
            });
            let bounds = custom.accel.bounds();
            list.push(Instance::new_custom(transform.affine(), &bounds, k, entity));
            continue;
        }
        let Some(blas) = blas else { continue };
        // A baked entity's BVH is over its world-space triangles.
        let world_from_object = match own {
            Some(own) if own.world_space => glam::Affine3A::IDENTITY,
            _ => transform.affine(),
        };
        if let Some(mask) = mask {
            // A masked object is traced through its mask, as a structure of its own; its
            // instances share one as they share the BVH.
            let key = (Arc::as_ptr(&blas.0), Arc::as_ptr(&mask.0));
            let k = *masked_index.entry(key).or_insert_with(|| {
                customs.push(Arc::new(crate::MaskedBvh {
                    bvh: blas.0.clone(),
                    mask: mask.0.clone(),
                }));
                customs.len() as u32 - 1
            });
            list.push(Instance::new_custom(
                world_from_object,
                &blas.bounds(),
                k,
                entity,
            ));
            continue;
        }
        let k = *index.entry(Arc::as_ptr(&blas.0)).or_insert_with(|| {
            blases.push(blas.0.clone());
            blases.len() as u32 - 1
        });
        list.push(Instance::new(world_from_object, &blas.bounds(), k, entity));
    }
    let tlas = Tlas::build_with_customs(&list, blases, customs);
    stats.instances = tlas.instances().len() as u64;
    stats.tlas_builds += 1;
    top.0 = Arc::new(tlas);
    *built_once = true;
    stats.accel_ms += start.elapsed().as_secs_f64() * 1e3;
}

/// Publishes the top level as the scene's accel when it was rebuilt (or nothing was
/// published yet).
pub(crate) fn publish_accel(top: Res<TopLevel>, mut accel: ResMut<SceneAccel>) {
    if top.is_changed() || accel.0.is_none() {
        accel.0 = Some(top.0.clone());
    }
}
