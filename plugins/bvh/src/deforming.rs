//! The deforming objects' side of [`crate::BvhPlugin`]: an entity with [`PosedVertices`]
//! owns its BVH, built from its posed positions and its mesh's indices (two skinned
//! instances of one mesh pose differently, so nothing is shared through
//! [`crate::BlasCache`]). A frame in which its vertices moved refits it in place, and
//! rebuilds it when the quality monitor says so ([`Bvh::update_indexed`],
//! [`UpdateSettings`]; Lauterbach et al. 2006, "RT-DEFORM"); several such objects are
//! updated in parallel. A frame in which they did not move touches nothing.
//!
//! A [`Baked`] entity (see `bake.rs`) is kept the same way over its world-space triangles
//! (`GlobalTransform · positions`, its posed ones if it deforms): its BVH is updated when it
//! moves too, and the top level places it under the identity.

use std::sync::{Arc, Weak};
use std::time::Instant;

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use glam::{Affine3A, Vec3};
use kinetrace_engine::{
    FrameStats, ObjectAccel, ObjectUpdate, PosedVertices, SceneAccel, Structure, TraceMesh,
    TriangleMesh, UpdateAction,
};
use rayon::prelude::*;

use crate::{Baked, Blas, Bvh, BvhSettings, Tlas, TopLevel, UpdateSettings};

/// Marks an entity whose [`Blas`] is its own, built over its [`PosedVertices`], and counts
/// what was done to it.
#[derive(Component, Debug, Clone)]
pub struct DeformingBlas {
    /// The mesh whose topology the BVH was built for: a different `Arc` means a build.
    mesh: Weak<TriangleMesh>,
    /// Builds: the first, after a mesh change, and rebuilds.
    pub builds: u64,
    /// Refits kept (a refit followed by a rebuild counts as a build only).
    pub refits: u64,
    /// The degradation of the last update (see [`Bvh::degradation`]).
    pub degradation: f32,
    /// The BVH is over the entity's world-space triangles ([`Baked`]): the top level places
    /// it under the identity.
    pub world_space: bool,
}

impl DeformingBlas {
    /// True when the BVH was built for `mesh`'s topology.
    fn built_for(&self, mesh: &TraceMesh) -> bool {
        core::ptr::eq(self.mesh.as_ptr(), Arc::as_ptr(&mesh.0))
    }

    fn count(&mut self, action: UpdateAction, degradation: f32) {
        match action {
            UpdateAction::Refit => self.refits += 1,
            UpdateAction::Build | UpdateAction::Rebuild | UpdateAction::Restructure => {
                self.builds += 1
            }
        }
        self.degradation = degradation;
    }
}

/// Entities whose own BVH may need work this frame: deforming ones whose pose or mesh
/// changed, baked ones that also moved, either kind without a BVH of its own yet or just
/// (un)marked as baked.
type NeedsUpdate = (
    With<GlobalTransform>,
    Or<(With<PosedVertices>, With<Baked>)>,
    Or<(
        Changed<PosedVertices>,
        Changed<TraceMesh>,
        Without<DeformingBlas>,
        Changed<Baked>,
        (With<Baked>, Changed<GlobalTransform>),
    )>,
);

/// One object's work this frame, done in parallel with the others'.
struct Job<'w> {
    entity: Entity,
    mesh: &'w TraceMesh,
    posed: Option<&'w PosedVertices>,
    /// `Some(world_from_object)` for a baked entity.
    baked: Option<Affine3A>,
    blas: Option<Mut<'w, Blas>>,
    state: Option<Mut<'w, DeformingBlas>>,
    /// Build from scratch (no BVH of its own yet, or a new mesh), rather than update.
    fresh: bool,
    /// A BVH for an entity that has no [`Blas`] yet.
    built: Option<Arc<Bvh>>,
    action: UpdateAction,
    degradation: f32,
    ms: f64,
}

impl Job<'_> {
    fn run(&mut self, build: &BvhSettings, update: &UpdateSettings) {
        let start = Instant::now();
        let own = positions(&self.mesh.0, self.posed);
        let world: Vec<Vec3>;
        let positions = match self.baked {
            Some(m) if m != Affine3A::IDENTITY => {
                world = own.iter().map(|&p| m.transform_point3(p)).collect();
                &world[..]
            }
            _ => own,
        };
        let indices = &self.mesh.0.indices;
        match (&mut self.blas, self.fresh) {
            (Some(blas), false) => {
                // Unique once the top level let go of it (`release_top_level`); a clone
                // only if someone else still holds it.
                let bvh = Arc::make_mut(&mut blas.0);
                let done = bvh.update_indexed(positions, indices, update, build);
                (self.action, self.degradation) = (done.action, done.degradation);
            }
            (Some(blas), true) => {
                let bvh = Bvh::build_indexed(positions, indices, build);
                match Arc::get_mut(&mut blas.0) {
                    Some(own) => *own = bvh,
                    None => blas.0 = Arc::new(bvh),
                }
            }
            (None, _) => {
                self.built = Some(Arc::new(Bvh::build_indexed(positions, indices, build)));
            }
        }
        self.ms = start.elapsed().as_secs_f64() * 1e3;
    }
}

/// The posed positions, or the mesh's own when there is no pose or it does not fit the
/// topology (a new mesh whose pose was not written yet).
fn positions<'a>(mesh: &'a TriangleMesh, posed: Option<&'a PosedVertices>) -> &'a [Vec3] {
    PosedVertices::positions_of(posed, mesh)
}

/// Builds, refits or rebuilds the BVH of every deforming entity whose posed vertices or
/// mesh changed (or that has no BVH of its own yet), recording each in
/// [`FrameStats::objects`].
pub(crate) fn update_deforming_blas(
    mut commands: Commands,
    build: Res<BvhSettings>,
    update: Res<UpdateSettings>,
    mut top: ResMut<TopLevel>,
    mut accel: ResMut<SceneAccel>,
    mut stats: ResMut<FrameStats>,
    mut query: Query<DeformingRow, NeedsUpdate>,
) {
    if query.is_empty() {
        return;
    }
    let start = Instant::now();
    let mut jobs: Vec<Job<'_>> = query
        .iter_mut()
        .filter(|row| crate::plugin::served(row.7, row.8))
        .map(job)
        .collect();
    if jobs.is_empty() {
        return;
    }
    if jobs.iter().any(|j| j.blas.is_some() && !j.fresh) {
        release_top_level(&mut top, &mut accel);
    }
    let (build, update) = (*build, *update);
    // A lone object needs no task of its own (its refit parallelises inside when large).
    if jobs.len() == 1 {
        jobs[0].run(&build, &update);
    } else {
        jobs.par_iter_mut().for_each(|j| j.run(&build, &update));
    }
    for job in jobs {
        record(&mut commands, &mut stats, job);
    }
    stats.accel_ms += start.elapsed().as_secs_f64() * 1e3;
}

/// What the system reads and writes of a deforming or baked entity.
type DeformingRow = (
    Entity,
    &'static TraceMesh,
    Option<&'static PosedVertices>,
    &'static GlobalTransform,
    Has<Baked>,
    Option<&'static mut Blas>,
    Option<&'static mut DeformingBlas>,
    Option<&'static Structure>,
    Has<ObjectAccel>,
);

/// One fetched [`DeformingRow`].
type Row<'w> = (
    Entity,
    &'w TraceMesh,
    Option<&'w PosedVertices>,
    &'w GlobalTransform,
    bool,
    Option<Mut<'w, Blas>>,
    Option<Mut<'w, DeformingBlas>>,
    Option<&'w Structure>,
    bool,
);

fn job((entity, mesh, posed, placed, baked, blas, state, _, _): Row<'_>) -> Job<'_> {
    let fresh = blas.is_none()
        || state
            .as_ref()
            .is_none_or(|s| !s.built_for(mesh) || s.world_space != baked);
    Job {
        entity,
        mesh,
        posed,
        baked: baked.then(|| placed.affine()),
        blas,
        state,
        fresh,
        built: None,
        action: UpdateAction::Build,
        degradation: 0.0,
        ms: 0.0,
    }
}

/// Drops the top level's references to the object BVHs (it is rebuilt later this frame,
/// as every refitted [`Blas`] is changed), so that the refits find them uniquely owned and
/// work in place instead of cloning them.
fn release_top_level(top: &mut TopLevel, accel: &mut SceneAccel) {
    top.0 = Arc::new(Tlas::empty());
    accel.0 = None;
}

/// Counts `job` into the frame's stats and its entity's [`DeformingBlas`], and inserts
/// what a new deforming entity lacks.
fn record(commands: &mut Commands, stats: &mut FrameStats, job: Job<'_>) {
    match job.action {
        UpdateAction::Refit => stats.object_refits += 1,
        UpdateAction::Build | UpdateAction::Rebuild | UpdateAction::Restructure => {
            stats.object_builds += 1
        }
    }
    stats.objects.push(ObjectUpdate {
        entity: job.entity,
        name: job.mesh.0.name.clone(),
        action: job.action,
        degradation: job.degradation,
        ms: job.ms,
        structure: kinetrace_engine::AccelKind::Bvh,
    });
    let mut entity = commands.entity(job.entity);
    if let Some(bvh) = job.built {
        entity.insert(Blas(bvh));
    }
    match job.state {
        Some(mut state) => {
            if job.fresh {
                state.mesh = Arc::downgrade(&job.mesh.0);
                state.world_space = job.baked.is_some();
            }
            state.count(job.action, job.degradation);
        }
        None => {
            let mut state = DeformingBlas {
                mesh: Arc::downgrade(&job.mesh.0),
                builds: 0,
                refits: 0,
                degradation: 0.0,
                world_space: job.baked.is_some(),
            };
            state.count(job.action, job.degradation);
            entity.insert(state);
        }
    }
}
