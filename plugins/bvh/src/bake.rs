//! Which entities' BVHs are built over their world-space triangles ("baked") instead of
//! their object-space ones.
//!
//! Two-level tracing moves every ray that reaches an instance into its object space (and
//! works out its constants again), so that rigid motion costs the top level only. For a small
//! part the trade turns: its few vertices cost less to move than the rays that enter it.
//! Embree's users flatten such parts by hand; here [`choose_baked`] marks every entity placed
//! off the identity whose mesh has at most [`UpdateSettings::bake_max_triangles`] triangles
//! and is its own (no other entity shares the `Arc`: instances of a shared mesh share one
//! object-space BVH, and baking would give each a copy; a deforming mesh's BVH is its own
//! anyway). An entity under the identity has nothing to gain; one that was baked stays baked
//! when it comes back there.
//!
//! A baked entity's BVH is kept by the deforming update ([`crate::DeformingBlas`]): built
//! over `GlobalTransform · positions`, refitted (and rebuilt past the threshold) when the
//! entity moves or its pose changes, and placed under the identity.

use std::collections::HashMap;

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{ObjectAccel, PosedVertices, Structure, TraceMesh};

use crate::UpdateSettings;
use crate::plugin::served;

/// Marks an entity whose BVH is built over its world-space triangles (see the module).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Baked;

/// What the choice reads of a mesh entity.
type BakeRow = (
    Entity,
    &'static TraceMesh,
    &'static GlobalTransform,
    Has<PosedVertices>,
    Has<Baked>,
    Option<&'static Structure>,
    Has<ObjectAccel>,
);

/// Something that can change which entities are baked.
type MeshesChanged = Or<(
    Changed<TraceMesh>,
    Added<PosedVertices>,
    Changed<Structure>,
    (Without<Baked>, Changed<GlobalTransform>),
)>;

/// Marks (and unmarks) the entities to bake. Runs its pass only in a frame in which a mesh
/// entity appeared, changed mesh or structure, started deforming, went away or (unbaked)
/// moved, or the settings changed; otherwise it reads nothing.
pub(crate) fn choose_baked(
    mut commands: Commands,
    settings: Res<UpdateSettings>,
    changed: Query<(), (With<TraceMesh>, MeshesChanged)>,
    mut removed: RemovedComponents<TraceMesh>,
    mut unposed: RemovedComponents<PosedVertices>,
    rows: Query<BakeRow, With<GlobalTransform>>,
) {
    let unposed: Vec<Entity> = unposed.read().collect();
    let gone = removed.read().count() + unposed.len();
    if gone == 0 && changed.is_empty() && !settings.is_changed() {
        return;
    }
    let mut users: HashMap<usize, u32> = HashMap::new();
    for (_, mesh, ..) in &rows {
        *users.entry(mesh.key()).or_default() += 1;
    }
    let limit = settings.bake_max_triangles;
    for (entity, mesh, placed, deforming, baked, structure, custom) in &rows {
        let small = limit > 0 && mesh.0.indices.len() <= limit;
        let own = deforming || users[&mesh.key()] == 1;
        let moved = baked || placed.affine() != glam::Affine3A::IDENTITY;
        let want = served(structure, custom) && small && own && moved;
        if want && !baked {
            commands.entity(entity).insert(Baked);
        } else if !want && baked {
            commands.entity(entity).remove::<Baked>();
        } else if want && unposed.contains(&entity) {
            // It stays baked but lost its pose: marked again, its world-space BVH goes back
            // to the mesh's own positions this frame (nothing else about it changed).
            commands.entity(entity).insert(Baked);
        }
    }
}
