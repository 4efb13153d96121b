//! Bevy's skinned meshes in: a `Mesh3d` with a `SkinnedMesh` gets kinetrace's [`Skin`] (its
//! joint entities and the `SkinnedMeshInverseBindposes` asset's matrices), [`SkinWeights`]
//! from the mesh's `JOINT_INDEX` / `JOINT_WEIGHT` attributes and a [`PosedVertices`], so that
//! kinetrace's skinning poses it on the CPU each frame from its joints' transforms, as it
//! poses a glTF skin of its own, and the frame and the ray queries see it as drawn.

use std::sync::Arc;

use bevy_asset::Assets;
use bevy_ecs::prelude::*;
use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy_mesh::{Mesh, VertexAttributeValues};
use kinetrace_animation::{JointInfluences, MorphTargets, Skin, SkinWeights};
use kinetrace_engine::{Diagnostics, PosedVertices, TraceMesh, TriangleMesh};

use crate::FromMesh3d;
use crate::mesh::ByVersion;

/// Converted joint influences, by mesh asset.
#[derive(Resource, Debug, Default)]
pub struct BridgedSkins {
    /// With the traced mesh they were converted beside (a new one: a new asset version).
    influences: ByVersion<JointInfluences>,
}

/// The per-vertex joints and weights of a Bevy mesh, `None` when it has none (or they do not
/// fit its vertices, which is reported).
pub fn joint_influences(mesh: &Mesh) -> Result<Option<JointInfluences>, String> {
    let joints = match mesh.try_attribute_option(Mesh::ATTRIBUTE_JOINT_INDEX) {
        Ok(Some(VertexAttributeValues::Uint16x4(j))) => j.clone(),
        Ok(None) => return Ok(None),
        Ok(Some(_)) => return Err("joint indices are not Uint16x4".into()),
        Err(e) => return Err(e.to_string()),
    };
    let weights = match mesh.try_attribute_option(Mesh::ATTRIBUTE_JOINT_WEIGHT) {
        Ok(Some(VertexAttributeValues::Float32x4(w))) => w.clone(),
        Ok(None) => return Err("joint indices without weights".into()),
        Ok(Some(_)) => return Err("joint weights are not Float32x4".into()),
        Err(e) => return Err(e.to_string()),
    };
    JointInfluences::new(vec![(joints, weights)])
        .map(Some)
        .map_err(|e| e.to_string())
}

/// Skinned `Mesh3d`s whose skin or traced mesh (a new version of the asset) is new, or that
/// are not bridged yet.
type NeedsSkin = (
    With<FromMesh3d>,
    Or<(Changed<SkinnedMesh>, Changed<TraceMesh>, Without<Skin>)>,
);

/// The assets a skin is read from: meshes (joints and weights) and inverse bind poses.
type SkinAssets<'w> = (
    Option<Res<'w, Assets<Mesh>>>,
    Option<Res<'w, Assets<SkinnedMeshInverseBindposes>>>,
);

/// Gives each skinned `Mesh3d` entity kinetrace's skin (see the module).
pub(crate) fn sync_skins(
    mut commands: Commands,
    mut bridged: ResMut<BridgedSkins>,
    mut diagnostics: ResMut<Diagnostics>,
    (meshes, binds): SkinAssets,
    skinned: Query<(Entity, &FromMesh3d, &TraceMesh, &SkinnedMesh), NeedsSkin>,
    mut unskinned: RemovedComponents<SkinnedMesh>,
    morphed: Query<(), With<MorphTargets>>,
) {
    for e in unskinned.read() {
        if let Ok(mut entity) = commands.get_entity(e) {
            entity.remove::<(Skin, SkinWeights)>();
            if !morphed.contains(e) {
                entity.remove::<PosedVertices>(); // Still posed by its morph targets else.
            }
        }
    }
    let (Some(meshes), Some(binds)) = (meshes, binds) else {
        return;
    };
    for (entity, from, mesh, skin) in &skinned {
        let (Some(asset), Some(inverse)) = (meshes.get(from.0), binds.get(&skin.inverse_bindposes))
        else {
            continue; // Still loading: tried again next frame.
        };
        let fresh = |(m, _): &(Arc<TriangleMesh>, _)| Arc::ptr_eq(m, &mesh.0);
        if !bridged.influences.get(&from.0).is_some_and(fresh) {
            let influences = match joint_influences(asset) {
                Ok(i) => i.map(Arc::new),
                Err(e) => {
                    diagnostics
                        .warnings
                        .push(format!("mesh {}: not skinned: {e}", from.0));
                    None
                }
            };
            bridged
                .influences
                .insert(from.0, (mesh.0.clone(), influences));
        }
        let Some(influences) = bridged.influences[&from.0].1.clone() else {
            continue;
        };
        commands.entity(entity).insert((
            Skin {
                joints: skin.joints.clone(),
                inverse_bind: inverse.to_vec(),
            },
            SkinWeights(influences),
            PosedVertices {
                positions: mesh.0.positions.clone(),
                normals: mesh.0.normals.clone(),
                tex_coords: Vec::new(),
            },
        ));
    }
    // Forget the versions no entity traces any more.
    if !skinned.is_empty() {
        bridged
            .influences
            .retain(|_, (m, _)| Arc::strong_count(m) > 1);
    }
}
