//! Bevy's skinned meshes in: a `Mesh3d` with a `SkinnedMesh` gets kinetrace's [`Skin`] (its
//! joint entities and the `SkinnedMeshInverseBindposes` asset's matrices), [`SkinWeights`]
//! from the mesh's `JOINT_INDEX` / `JOINT_WEIGHT` attributes and a [`PosedVertices`], so that
//! kinetrace's skinning poses it on the CPU each frame from its joints' transforms, as it
//! poses a glTF skin of its own, and the frame and the ray queries see it as drawn.

use std::collections::HashMap;
use std::sync::Arc;

use bevy_asset::{AssetId, Assets};
use bevy_ecs::prelude::*;
use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy_mesh::{Mesh, Mesh3d, VertexAttributeValues};
use kinetrace_animation::{JointInfluences, Skin, SkinWeights};
use kinetrace_engine::{Diagnostics, PosedVertices};

/// Converted joint influences, by mesh asset.
#[derive(Resource, Debug, Default)]
pub struct BridgedSkins {
    influences: HashMap<AssetId<Mesh>, Option<Arc<JointInfluences>>>,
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

/// Skinned `Mesh3d`s whose skin is new or changed, or not bridged yet.
type NeedsSkin = (
    With<Mesh3d>,
    Or<(Changed<SkinnedMesh>, Changed<Mesh3d>, Without<Skin>)>,
);

/// Gives each skinned `Mesh3d` entity kinetrace's skin (see the module).
pub(crate) fn sync_skins(
    mut commands: Commands,
    mut bridged: ResMut<BridgedSkins>,
    mut diagnostics: ResMut<Diagnostics>,
    meshes: Option<Res<Assets<Mesh>>>,
    binds: Option<Res<Assets<SkinnedMeshInverseBindposes>>>,
    skinned: Query<(Entity, &Mesh3d, &SkinnedMesh), NeedsSkin>,
    mut unskinned: RemovedComponents<SkinnedMesh>,
) {
    for e in unskinned.read() {
        if let Ok(mut entity) = commands.get_entity(e) {
            entity.remove::<(Skin, SkinWeights, PosedVertices)>();
        }
    }
    let (Some(meshes), Some(binds)) = (meshes, binds) else {
        return;
    };
    for (entity, handle, skin) in &skinned {
        let (Some(mesh), Some(inverse)) = (meshes.get(handle), binds.get(&skin.inverse_bindposes))
        else {
            continue; // Still loading: tried again next frame.
        };
        let influences = bridged
            .influences
            .entry(handle.id())
            .or_insert_with(|| match joint_influences(mesh) {
                Ok(i) => i.map(Arc::new),
                Err(e) => {
                    diagnostics
                        .warnings
                        .push(format!("mesh {}: not skinned: {e}", handle.id()));
                    None
                }
            })
            .clone();
        let Some(influences) = influences else {
            continue;
        };
        let positions: Vec<glam::Vec3> = match mesh.try_attribute_option(Mesh::ATTRIBUTE_POSITION) {
            Ok(Some(VertexAttributeValues::Float32x3(p))) => p.iter().map(|&p| p.into()).collect(),
            _ => continue,
        };
        commands.entity(entity).insert((
            Skin {
                joints: skin.joints.clone(),
                inverse_bind: inverse.to_vec(),
            },
            SkinWeights(influences),
            PosedVertices {
                positions,
                normals: None,
            },
        ));
    }
}
