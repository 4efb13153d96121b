//! Bevy's morph targets in: a `Mesh3d` whose asset has morph targets gets kinetrace's
//! [`MorphTargets`] (one `Arc` per asset version, shared by its entities) and a
//! [`PosedVertices`], so that kinetrace's morphing (and skinning, when it is skinned too) poses
//! it on the CPU each frame. Its weights are Bevy's, as Bevy's renderer takes them: the
//! entity's `MeshMorphWeights`, its own values or the `MorphWeights` of the entity it
//! references (where Bevy's glTF loader and animation put them). They are copied into
//! kinetrace's own [`MorphWeights`] on the mesh entity only when they differ, so a clip that
//! does not play poses nothing. Without a `MeshMorphWeights`, kinetrace's own weights of the
//! entity's parent (as kinetrace's clips drive them in a file spawned by
//! [`crate::spawn_as_bevy`]) are used, else none: the mesh as it is.
//!
//! Bevy stores a mesh's targets in one list, target after target, each with one entry per
//! vertex (`MorphAttributes`: position, normal and tangent deltas); kinetrace's
//! [`MorphTarget`] holds one target's position and normal deltas.

use std::sync::Arc;

use bevy_asset::Assets;
use bevy_ecs::prelude::*;
use bevy_mesh::Mesh;
use bevy_mesh::morph::{MeshMorphWeights, MorphAttributes, MorphWeights as BevyMorphWeights};
use glam::Vec3;
use kinetrace_animation::{MorphTarget, MorphTargets, MorphWeights, Skin};
use kinetrace_engine::{Diagnostics, PosedVertices, TraceMesh, TriangleMesh};

use crate::FromMesh3d;
use crate::mesh::ByVersion;

/// Marks [`MorphTargets`] (and the [`MorphWeights`] beside them) that the bridge made from the
/// entity's mesh asset, so that it removes only its own.
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct FromMorphTargets;

/// Converted morph targets, by mesh asset, with the traced mesh they were converted beside
/// (a new one means a new version of the asset).
#[derive(Resource, Debug, Default)]
pub struct BridgedMorphs {
    targets: ByVersion<[MorphTarget]>,
}

/// The morph targets of a Bevy mesh of `vertices` vertices, `None` when it has none.
pub fn morph_targets(mesh: &Mesh, vertices: usize) -> Result<Option<Vec<MorphTarget>>, String> {
    let deltas = match mesh.try_morph_targets() {
        Ok(d) => d,
        Err(bevy_mesh::MeshAccessError::NotFound) => return Ok(None),
        Err(e) => return Err(e.to_string()),
    };
    if vertices == 0 || deltas.is_empty() {
        return Ok(None);
    }
    if !deltas.len().is_multiple_of(vertices) {
        return Err(format!(
            "{} morph deltas do not make whole targets of {vertices} vertices",
            deltas.len()
        ));
    }
    // A list of zero deltas is left out: it moves nothing and would cost a pass per frame.
    let nonzero = |d: Vec<Vec3>| d.iter().any(|&v| v != Vec3::ZERO).then_some(d);
    Ok(Some(
        deltas
            .chunks_exact(vertices)
            .map(|target| MorphTarget {
                positions: nonzero(target.iter().map(|a| a.position).collect()),
                normals: nonzero(target.iter().map(|a| a.normal).collect()),
                // Bevy's morph attributes are positions, normals and tangents only.
                tex_coords: Vec::new(),
            })
            .collect(),
    ))
}

/// Bevy's list of `targets` over `vertices` vertices (see the module), for
/// `Mesh::set_morph_targets`.
pub fn bevy_morph_targets(targets: &[MorphTarget], vertices: usize) -> Vec<MorphAttributes> {
    let at = |d: &Option<Vec<Vec3>>, v: usize| d.as_ref().map_or(Vec3::ZERO, |d| d[v]);
    targets
        .iter()
        .flat_map(|t| {
            (0..vertices).map(move |v| {
                MorphAttributes::new(at(&t.positions, v), at(&t.normals, v), Vec3::ZERO)
            })
        })
        .collect()
}

/// Bridged meshes whose traced mesh is new (a new `Mesh3d` or a new version of its asset).
type NewMesh = (With<FromMesh3d>, Changed<TraceMesh>);

/// Gives each bridged `Mesh3d` whose asset has morph targets kinetrace's [`MorphTargets`], and
/// takes them away when its asset no longer has any or it is no longer a `Mesh3d`.
pub(crate) fn sync_morph_targets(
    mut commands: Commands,
    mut bridged: ResMut<BridgedMorphs>,
    mut diagnostics: ResMut<Diagnostics>,
    assets: Option<Res<Assets<Mesh>>>,
    new: Query<(Entity, &FromMesh3d, &TraceMesh, Has<PosedVertices>), NewMesh>,
    ours: Query<Has<Skin>, With<FromMorphTargets>>,
    mut unbridged: RemovedComponents<FromMesh3d>,
) {
    let unmorph = |commands: &mut Commands, e: Entity, skinned: bool| {
        let mut entity = commands.entity(e);
        entity.remove::<(MorphTargets, MorphWeights, FromMorphTargets)>();
        if !skinned {
            entity.remove::<PosedVertices>();
        }
    };
    for e in unbridged.read() {
        if let Ok(skinned) = ours.get(e) {
            unmorph(&mut commands, e, skinned);
        }
    }
    let Some(assets) = assets else { return };
    for (entity, from, mesh, posed) in &new {
        let fresh = |(m, _): &(Arc<TriangleMesh>, _)| Arc::ptr_eq(m, &mesh.0);
        if !bridged.targets.get(&from.0).is_some_and(fresh) {
            let targets = match assets
                .get(from.0)
                .map(|a| morph_targets(a, mesh.0.positions.len()))
            {
                Some(Ok(t)) => t.map(Arc::from),
                Some(Err(e)) => {
                    diagnostics
                        .warnings
                        .push(format!("mesh {}: not morphed: {e}", from.0));
                    None
                }
                None => None,
            };
            bridged.targets.insert(from.0, (mesh.0.clone(), targets));
        }
        match bridged.targets[&from.0].1.clone() {
            Some(targets) => {
                let mut e = commands.entity(entity);
                e.insert((MorphTargets(targets), FromMorphTargets));
                if !posed {
                    e.insert(PosedVertices {
                        positions: mesh.0.positions.clone(),
                        normals: mesh.0.normals.clone(),
                        tex_coords: Vec::new(),
                    });
                }
            }
            None => {
                if let Ok(skinned) = ours.get(entity) {
                    unmorph(&mut commands, entity, skinned);
                }
            }
        }
    }
    // Forget the versions no entity traces any more.
    if !new.is_empty() {
        bridged.targets.retain(|_, (m, _)| Arc::strong_count(m) > 1);
    }
}

/// What [`sync_morph_weights`] reads of a morphing mesh entity.
type Morphing = (
    Entity,
    Option<&'static MeshMorphWeights>,
    Option<&'static mut MorphWeights>,
);

/// Copies Bevy's weights of each bridged morphing mesh into its kinetrace [`MorphWeights`]
/// when they differ (see the module).
pub(crate) fn sync_morph_weights(
    mut commands: Commands,
    mut morphing: Query<Morphing, With<FromMorphTargets>>,
    bevy_weights: Query<&BevyMorphWeights>,
) {
    for (entity, mesh_weights, ours) in &mut morphing {
        let weights = match mesh_weights {
            Some(MeshMorphWeights::Value { weights }) => Some(weights.as_slice()),
            Some(MeshMorphWeights::Reference(source)) => {
                // A reference to an entity without weights: Bevy draws the mesh unmorphed.
                Some(
                    bevy_weights
                        .get(*source)
                        .map_or(&[][..], BevyMorphWeights::weights),
                )
            }
            None => None,
        };
        match (weights, ours) {
            (Some(w), Some(mut ours)) => {
                if ours.0 != w {
                    ours.0 = w.to_vec();
                }
            }
            (Some(w), None) => {
                commands.entity(entity).insert(MorphWeights(w.to_vec()));
            }
            // Bevy's weights went: kinetrace's of the parent, if any, apply again.
            (None, Some(_)) => {
                commands.entity(entity).remove::<MorphWeights>();
            }
            (None, None) => {}
        }
    }
}
