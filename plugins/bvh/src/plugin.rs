//! The ECS side of the BVH, kept thin: one object-space [`Bvh`] per mesh (shared by every
//! entity whose [`TraceMesh`] holds the same `Arc`, as `bevy_solari` shares its BLASes), one of
//! its own for every deforming entity (`deforming.rs`: refitted, or rebuilt when its quality
//! degraded), a top level rebuilt only when an instance moved, appeared, went away or had
//! its BVH refitted, and the result published as [`SceneAccel`]. A frame in which nothing
//! changed does no BVH work.
//!
//! | what changed | work |
//! | --- | --- |
//! | nothing | none |
//! | `GlobalTransform` only (rigid motion) | the top level |
//! | `PosedVertices` (deformation) | refit, or rebuild past the threshold ([`UpdateSettings`]); the top level |
//! | `TraceMesh` (a new `Arc`: new topology) | build; the top level |
//! | `GlobalTransform` of a [`Baked`] entity (a small part) | refit, or rebuild past the threshold; the top level |

use std::collections::HashMap;
use std::sync::{Arc, Weak};
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{
    AccelKind, FrameStats, ObjectAccel, ObjectsOf, PosedVertices, SceneAccel, Structure, TraceMesh,
    TriangleMesh, UpdateSystems,
};
use rayon::prelude::*;

use crate::bake::choose_baked;
use crate::deforming::{DeformingBlas, update_deforming_blas};
use crate::top_level::system::{build_tlas, publish_accel};
use crate::{Baked, Bvh, BvhSettings, TopLevel, UpdateSettings};

/// An entity's object-space BVH, shared with every other instance of the same mesh, or (on
/// a deforming entity, one with [`PosedVertices`]) its own.
#[derive(Component, Clone, Debug)]
pub struct Blas(pub Arc<Bvh>);

impl core::ops::Deref for Blas {
    type Target = Bvh;
    fn deref(&self) -> &Bvh {
        &self.0
    }
}

/// Built BVHs by mesh, held weakly: a BVH lives as long as some entity's [`Blas`] holds it,
/// and a mesh seen again (another instance, or the same `Arc` re-inserted) is not rebuilt.
#[derive(Resource, Default, Debug)]
pub struct BlasCache {
    entries: HashMap<usize, (Weak<TriangleMesh>, Weak<Bvh>)>,
}

impl BlasCache {
    /// The live BVH built for `mesh`, if any.
    pub fn get(&self, mesh: &TraceMesh) -> Option<Arc<Bvh>> {
        let (m, b) = self.entries.get(&mesh.key())?;
        // The key is an address: make sure it is still this mesh, not a new one there.
        let same = m.upgrade().is_some_and(|m| Arc::ptr_eq(&m, &mesh.0));
        same.then(|| b.upgrade()).flatten()
    }

    /// Remembers `bvh` as `mesh`'s.
    pub fn insert(&mut self, mesh: &TraceMesh, bvh: &Arc<Bvh>) {
        self.entries
            .insert(mesh.key(), (Arc::downgrade(&mesh.0), Arc::downgrade(bvh)));
    }

    /// Forgets entries whose BVH or mesh is gone.
    pub fn prune(&mut self) {
        self.entries
            .retain(|_, (m, b)| m.strong_count() > 0 && b.strong_count() > 0);
    }

    /// Live and dead entries held.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True when nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

/// The BVH plugin's steps inside `Stage::Update`, in order.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub enum BvhSystems {
    /// Give meshes their shared object-space BVHs.
    BuildBlas,
    /// Build, refit or rebuild the BVHs of deforming entities.
    UpdateDeforming,
    /// Rebuild the top level when instances changed.
    BuildTlas,
    /// Hand the top level to the trace stage.
    Publish,
}

/// Keeps a [`Blas`] on every entity with a [`TraceMesh`] and a `GlobalTransform`, a [`Tlas`]
/// over them in [`TopLevel`], and publishes it as [`SceneAccel`]. Settings: [`BvhSettings`]
/// (how trees are built) and [`UpdateSettings`] (how deforming ones are kept up to date).
pub struct BvhPlugin;

impl Plugin for BvhPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<kinetrace_engine::AccelSettings>();
        let mut accel = app
            .world_mut()
            .resource_mut::<kinetrace_engine::AccelSettings>();
        accel.available.insert(kinetrace_engine::AccelKind::Bvh);
        app.init_resource::<BvhSettings>()
            .init_resource::<UpdateSettings>()
            .init_resource::<BlasCache>()
            .init_resource::<TopLevel>()
            .insert_resource(kinetrace_engine::TopLevelBuilder(
                "kinetrace_bvh::BvhPlugin",
            ))
            .init_resource::<FrameStats>()
            .init_resource::<SceneAccel>()
            .configure_sets(
                PostUpdate,
                (BvhSystems::BuildBlas, BvhSystems::UpdateDeforming)
                    .chain()
                    .in_set(ObjectsOf(AccelKind::Bvh)),
            )
            .configure_sets(
                PostUpdate,
                (BvhSystems::BuildTlas, BvhSystems::Publish)
                    .chain()
                    .in_set(UpdateSystems::TopLevel),
            )
            .add_systems(
                PostUpdate,
                (
                    (choose_baked, build_blas)
                        .chain()
                        .in_set(BvhSystems::BuildBlas),
                    update_deforming_blas.in_set(BvhSystems::UpdateDeforming),
                    build_tlas.in_set(BvhSystems::BuildTlas),
                    publish_accel.in_set(BvhSystems::Publish),
                )
                    .chain(),
            )
            .add_systems(PostUpdate, release_blas.in_set(UpdateSystems::Release));
    }
}

/// Non-deforming, unbaked entities that need their shared BVH: new, with a changed mesh, or
/// no longer deforming or baked (still holding a BVH of their own).
type NeedsBlas = (
    With<GlobalTransform>,
    Without<PosedVertices>,
    Without<Baked>,
    Or<(Changed<TraceMesh>, Without<Blas>, With<DeformingBlas>)>,
);

/// What `build_blas` reads of an entity needing a shared BVH.
type SharedRow = (
    Entity,
    &'static TraceMesh,
    Option<&'static Blas>,
    Has<DeformingBlas>,
    Option<&'static Structure>,
    Has<ObjectAccel>,
);

/// What tells that an entity with a BVH no longer needs it.
type OrphanRow = (
    Entity,
    Has<TraceMesh>,
    Has<ObjectAccel>,
    Option<&'static Structure>,
);

/// True when the BVH plugin serves an entity: its [`Structure`] says the BVH, or it has none
/// and no [`ObjectAccel`] either (a host may place a structure of its own without a choice).
/// The choice alone decides when there is one (the other kind's structure is dropped in
/// [`UpdateSystems::Release`], before the BVH is given back).
pub(crate) fn served(structure: Option<&Structure>, custom: bool) -> bool {
    match structure {
        Some(s) => s.0 == AccelKind::Bvh,
        None => !custom,
    }
}

/// Drops the BVH of entities that lost their mesh or are now traced through a structure of
/// another kind (before any kind builds: see [`UpdateSystems::Release`]).
fn release_blas(mut commands: Commands, orphans: Query<OrphanRow, With<Blas>>) {
    for (e, has_mesh, custom, structure) in &orphans {
        if !has_mesh || !served(structure, custom) {
            commands.entity(e).remove::<(Blas, DeformingBlas)>();
        }
    }
}

/// Gives each new or changed non-deforming mesh entity its shared BVH, building each
/// distinct new mesh once (in parallel when there are several).
fn build_blas(
    mut commands: Commands,
    settings: Res<BvhSettings>,
    mut cache: ResMut<BlasCache>,
    mut stats: ResMut<FrameStats>,
    needs: Query<SharedRow, NeedsBlas>,
) {
    if needs.is_empty() {
        return;
    }
    let start = Instant::now();
    let mut missing: HashMap<usize, &TraceMesh> = HashMap::new();
    for (_, mesh, _, _, structure, custom) in &needs {
        if served(structure, custom) && cache.get(mesh).is_none() {
            missing.entry(mesh.key()).or_insert(mesh);
        }
    }
    let built: Vec<(&TraceMesh, Arc<Bvh>)> = missing
        .into_values()
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|m| (m, Arc::new(Bvh::build_mesh(&m.0, &settings))))
        .collect();
    stats.object_builds += built.len() as u64;
    if !built.is_empty() {
        cache.prune();
    }
    for (mesh, bvh) in &built {
        cache.insert(mesh, bvh);
    }
    for (entity, mesh, current, deformed, structure, custom) in &needs {
        if !served(structure, custom) {
            continue;
        }
        if deformed {
            commands.entity(entity).remove::<DeformingBlas>();
        }
        let Some(bvh) = cache.get(mesh) else {
            continue;
        };
        if current.is_none_or(|c| !Arc::ptr_eq(&c.0, &bvh)) {
            commands.entity(entity).insert(Blas(bvh));
        }
    }
    stats.accel_ms += start.elapsed().as_secs_f64() * 1e3;
}
