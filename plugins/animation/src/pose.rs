//! Posing in the ECS: the skin and morph components a loader puts on primitive entities, and
//! [`pose_meshes`], which writes their [`PosedVertices`] in `Stage::Animate` after the clips
//! are sampled (glTF 2.0 §3.7.2.2 morph targets, §3.7.3 skins).
//!
//! Posed vertices are in the primitive entity's object space, the space its `GlobalTransform`
//! maps to world: `world = GlobalTransform · posed`. For a skin, glTF ignores the skinned
//! node's own transform (`world = Σ w_i joint_world_i · inverse_bind_i · p`), so the joint
//! matrices get `inverse(entity_world)` folded in once per joint and cost nothing per vertex:
//! `posed = Σ w_i (inverse(entity_world) · joint_world_i · inverse_bind_i) · p`. A skinned
//! fox carried by a moving parent therefore keeps its object-space pose, and only its
//! instance moves. World matrices come from [`WorldMatrices`] (`f64`, this frame's local
//! `Transform`s), since propagation runs after `Stage::Animate`.
//!
//! Precision: the joint matrices are exact to `f32` rounding, but the posed positions are
//! `f32` values in object space, and `GlobalTransform` (`f32`, from propagation) takes them
//! back to world. Against the reference harness this round trip costs ≤ 5e-8 of the scene
//! diagonal on fox and robot; a skinned node placed far from its skeleton loses more (the
//! harness's feature scene puts a 2-unit strip's node 170 units away: ~1e-6 of the diagonal).
//!
//! Work follows change: the system runs only when some entity has a [`Skin`] or
//! [`MorphTargets`] and some pose input changed (a `Transform`, [`MorphWeights`], the skin
//! data or the mesh), and then writes only the entities whose joint matrices or weights
//! differ from the ones they were last posed with ([`PoseCache`]).

use std::sync::Arc;
use std::time::Instant;

use bevy_ecs::change_detection::Tick;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemChangeTick;
use bevy_transform::components::Transform;
use glam::{Affine3A, DMat4, Mat4};
use kinetrace_engine::{Diagnostics, FrameStats, PosedVertices, TraceMesh, TriangleMesh};
use rayon::prelude::*;

use crate::world::{WorldMatrices, affine_from};
use crate::{
    AnimationError, Deformation, JointInfluences, Morph, MorphTarget, MorphWeights, POSE_CHUNK,
    Skinning,
};

/// The skin of a skinned primitive entity (glTF `skin`): its joints' entities and inverse
/// bind matrices, joint `i` of [`SkinWeights`] being `joints[i]`. A missing inverse bind
/// matrix is the identity. Needs [`SkinWeights`] and a [`PosedVertices`] to be posed.
#[derive(Component, Clone, Debug, Default, PartialEq)]
#[require(PoseCache)]
pub struct Skin {
    /// The joint entities, in the skin's order.
    pub joints: Vec<Entity>,
    /// Per joint, bind space from the joint's space (glTF `inverseBindMatrices`).
    pub inverse_bind: Vec<Mat4>,
}

/// The per-vertex joints and weights of a skinned primitive, shared by its instances.
#[derive(Component, Clone, Debug, Default, PartialEq)]
#[require(PoseCache)]
pub struct SkinWeights(pub Arc<JointInfluences>);

/// The morph targets of a primitive, shared by its instances. Their weights are the
/// [`MorphWeights`] of the entity itself, else of its `ChildOf` parent (the glTF node whose
/// mesh it is); without either, the base positions are used. Needs a [`PosedVertices`].
#[derive(Component, Clone, Debug, Default, PartialEq)]
#[require(PoseCache)]
pub struct MorphTargets(pub Arc<[MorphTarget]>);

/// What an entity was last posed with, so that unchanged inputs cost no write.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct PoseCache {
    joint_matrices: Vec<Affine3A>,
    weights: Vec<f32>,
    posed: bool,
    failed: Option<AnimationError>,
}

impl PoseCache {
    /// The joint matrices (object space from bind space) of the last pose.
    pub fn joint_matrices(&self) -> &[Affine3A] {
        &self.joint_matrices
    }

    /// The morph weights of the last pose.
    pub fn weights(&self) -> &[f32] {
        &self.weights
    }

    /// Why the entity could not be posed, when it could not.
    pub fn failed(&self) -> Option<&AnimationError> {
        self.failed.as_ref()
    }
}

/// Run condition of [`pose_meshes`]: some entity has a [`Skin`] or [`MorphTargets`].
pub fn has_deforming(q: Query<(), Deforming>) -> bool {
    !q.is_empty()
}

/// Run condition of [`pose_meshes`]: some pose input may have changed since it last ran, or
/// someone else wrote a deforming entity's [`PosedVertices`] (which it poses over).
pub fn pose_inputs_changed(
    q: Query<(), PoseInputChanged>,
    written: Query<Ref<PosedVertices>, (Deforming, Changed<PosedVertices>)>,
    last: Option<Res<LastPose>>,
    mut removed: RemovedInputs,
) -> bool {
    let ours = |p: &Ref<PosedVertices>| last.as_ref().is_some_and(|l| l.0 == p.last_changed());
    // Weights, a skin or targets taken away: the entity is posed without them from this frame.
    let removed = removed.any();
    removed || !q.is_empty() || written.iter().any(|p| !ours(&p))
}

/// Pose inputs removed from entities since the last look.
#[derive(bevy_ecs::system::SystemParam)]
pub struct RemovedInputs<'w, 's> {
    weights: RemovedComponents<'w, 's, MorphWeights>,
    skins: RemovedComponents<'w, 's, Skin>,
    influences: RemovedComponents<'w, 's, SkinWeights>,
    targets: RemovedComponents<'w, 's, MorphTargets>,
}

impl RemovedInputs<'_, '_> {
    /// Whether any was removed (reading them all, so that each is seen once).
    fn any(&mut self) -> bool {
        let counts = [
            self.weights.read().count(),
            self.skins.read().count(),
            self.influences.read().count(),
            self.targets.read().count(),
        ];
        counts.iter().any(|&c| c > 0)
    }
}

/// The change tick of [`pose_meshes`]' last run: the `PosedVertices` it wrote carry it, so that
/// [`pose_inputs_changed`] tells its own writes from someone else's.
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct LastPose(pub Tick);

/// Entities [`pose_meshes`] poses.
type Deforming = Or<(With<Skin>, With<MorphTargets>)>;

/// Entities whose change may change a pose.
type PoseInputChanged = Or<(
    Changed<Transform>,
    Changed<MorphWeights>,
    Changed<Skin>,
    Changed<SkinWeights>,
    Changed<MorphTargets>,
    Changed<TraceMesh>,
)>;

type Posed = (
    Entity,
    Ref<'static, TraceMesh>,
    Option<(&'static Skin, Ref<'static, SkinWeights>)>,
    Option<Ref<'static, MorphTargets>>,
    Option<&'static ChildOf>,
    &'static mut PoseCache,
    &'static mut PosedVertices,
);

/// One entity to pose this frame.
struct Job<'w> {
    mesh: &'w TriangleMesh,
    influences: Option<&'w JointInfluences>,
    targets: Option<&'w [MorphTarget]>,
    cache: Mut<'w, PoseCache>,
    out: Mut<'w, PosedVertices>,
}

impl Job<'_> {
    fn deformation(&self) -> Deformation<'_> {
        deformation(self.influences, self.targets, &self.cache)
    }

    fn run(&mut self) {
        let deformation = deformation(self.influences, self.targets, &self.cache);
        let result = deformation.apply(self.mesh, &mut self.out);
        debug_assert!(result.is_ok(), "checked before: {result:?}");
    }
}

fn deformation<'a>(
    influences: Option<&'a JointInfluences>,
    targets: Option<&'a [MorphTarget]>,
    cache: &'a PoseCache,
) -> Deformation<'a> {
    Deformation {
        morph: targets.map(|targets| Morph {
            targets,
            weights: &cache.weights,
        }),
        skin: influences.map(|influences| Skinning {
            influences,
            joint_matrices: &cache.joint_matrices,
        }),
    }
}

/// Writes the [`PosedVertices`] of every skinned or morphed entity whose pose inputs changed,
/// in parallel across entities (and across vertex chunks of large meshes). Counts them into
/// [`FrameStats::posed`] and adds its time to [`FrameStats::animate_ms`]. An entity whose data
/// does not fit (joint index past its skin, influences or targets of the wrong length, a
/// missing joint, a singular world transform) is left as it is, with a warning in
/// [`Diagnostics`] (once per distinct error).
pub fn pose_meshes(
    (ticks, last): (SystemChangeTick, Option<ResMut<LastPose>>),
    mut stats: ResMut<FrameStats>,
    diagnostics: Option<ResMut<Diagnostics>>,
    nodes: Query<(&Transform, Option<&ChildOf>)>,
    weights: Query<&MorphWeights>,
    mut posed: Query<Posed, Deforming>,
    (mut worlds, mut scratch): (Local<WorldMatrices>, Local<Vec<Affine3A>>),
) {
    let start = Instant::now();
    worlds.clear();
    let mut jobs = Vec::new();
    let mut warnings = Vec::new();
    for (entity, mesh, skin, targets, parent, mut cache, out) in &mut posed {
        // What the cache does not hold: the mesh and per-vertex data it was posed over, and
        // whether someone else wrote the pose (its own writes are not seen as changes here).
        if mesh.is_changed()
            || skin.as_ref().is_some_and(|(_, w)| w.is_changed())
            || targets.as_ref().is_some_and(Ref::is_changed)
            || out.is_changed()
        {
            cache.posed = false;
        }
        let targets = targets.map(Ref::into_inner);
        let skin = skin.map(|(s, w)| (s, Ref::into_inner(w)));
        let mesh = Ref::into_inner(mesh);
        let weights = targets.map_or(&[][..], |_| morph_weights(entity, parent, &weights));
        let changed = joint_matrices(
            entity,
            skin.map(|(s, _)| s),
            &nodes,
            &mut worlds,
            &mut scratch,
        )
        .map(|()| update_cache(&mut cache, &scratch, weights));
        let mut job = Job {
            mesh: &mesh.0,
            influences: skin.map(|(_, w)| &*w.0),
            targets: targets.map(|t| &*t.0),
            cache,
            out,
        };
        let checked = changed.and_then(|changed| {
            job.deformation().check(job.mesh.positions.len())?;
            Ok(changed)
        });
        match checked {
            Ok(true) => {
                job.cache.failed = None;
                jobs.push(job);
            }
            Ok(false) => {}
            Err(error) => {
                job.cache.posed = false;
                if job.cache.failed.as_ref() != Some(&error) {
                    warnings.push(format!("cannot pose {entity} ({}): {error}", mesh.0.name));
                    job.cache.failed = Some(error);
                }
            }
        }
    }
    // PERF: as for vertex chunks (`POSE_CHUNK`), spreading a few small meshes over threads
    // costs more than posing them (robot: four hands of ~150 vertices; measured in ee60ba2).
    let vertices: usize = jobs.iter().map(|job| job.mesh.positions.len()).sum();
    if jobs.len() > 1 && vertices > POSE_CHUNK {
        jobs.par_iter_mut().for_each(Job::run);
    } else {
        jobs.iter_mut().for_each(Job::run);
    }
    if let (Some(mut diagnostics), false) = (diagnostics, warnings.is_empty()) {
        diagnostics.warnings.extend(warnings);
    }
    if let Some(mut last) = last {
        last.0 = ticks.this_run();
    }
    stats.posed += jobs.len() as u64;
    stats.animate_ms += start.elapsed().as_secs_f64() * 1e3;
}

/// The weights of `entity`'s morph targets: its own [`MorphWeights`], else its parent's.
fn morph_weights<'q>(
    entity: Entity,
    parent: Option<&ChildOf>,
    weights: &'q Query<&MorphWeights>,
) -> &'q [f32] {
    weights
        .get(entity)
        .or_else(|_| weights.get(parent.ok_or(())?.parent()).map_err(|_| ()))
        .map_or(&[][..], |w| w.0.as_slice())
}

/// `inverse(entity_world) · joint_world_i · inverse_bind_i` per joint of `skin` into `out`
/// (empty without a skin).
fn joint_matrices(
    entity: Entity,
    skin: Option<&Skin>,
    nodes: &Query<(&Transform, Option<&ChildOf>)>,
    worlds: &mut WorldMatrices,
    out: &mut Vec<Affine3A>,
) -> Result<(), AnimationError> {
    out.clear();
    let Some(skin) = skin else { return Ok(()) };
    let world = worlds
        .get(entity, nodes)
        .ok_or(AnimationError::SingularTransform)?;
    let det = world.determinant();
    if !(det.is_finite() && det != 0.0) {
        return Err(AnimationError::SingularTransform);
    }
    let object_from_world = world.inverse();
    for (joint, &e) in skin.joints.iter().enumerate() {
        let joint_world = worlds
            .get(e, nodes)
            .ok_or(AnimationError::MissingJoint { joint })?;
        let inverse_bind = skin
            .inverse_bind
            .get(joint)
            .map_or(DMat4::IDENTITY, Mat4::as_dmat4);
        out.push(affine_from(
            &(object_from_world * joint_world * inverse_bind),
        ));
    }
    Ok(())
}

/// Stores the new inputs and says whether they differ from the last pose's.
fn update_cache(cache: &mut Mut<PoseCache>, joints: &[Affine3A], weights: &[f32]) -> bool {
    if cache.posed && cache.joint_matrices == joints && cache.weights == weights {
        return false;
    }
    let cache = cache.as_mut();
    cache.joint_matrices.clear();
    cache.joint_matrices.extend_from_slice(joints);
    cache.weights.clear();
    cache.weights.extend_from_slice(weights);
    cache.posed = true;
    true
}

#[cfg(test)]
mod tests;
