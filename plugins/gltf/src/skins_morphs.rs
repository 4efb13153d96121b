//! Skins and morph targets into the animation crate's data: glTF 2.0 §3.7.3 ("Skins":
//! `JOINTS_n`/`WEIGHTS_n` of every set, joints as unsigned bytes or shorts, weights as floats
//! or normalised unsigned bytes or shorts, `inverseBindMatrices` or identities) and §3.7.2.2
//! ("Morph Targets": `POSITION`, `NORMAL` and `TEXCOORD_n` deltas, sparse accessors included;
//! tangents and colours are not used). Counts that do not match the primitive's vertices, non-finite weights, deltas
//! or matrices, and joint indices past the skin are errors that name the place.

use std::path::Path;

use glam::{Mat4, Vec2};
use gltf::{Document, Primitive, Semantic};
use kinetrace_animation::{AnimationError, JointInfluences, MorphTarget};

use crate::accessor::Reader;
use crate::document::TexCoordTargets;
use crate::{GltfError, NodeData, PrimitiveData, SkinData};

/// Where a primitive is, for errors.
#[derive(Clone, Copy)]
pub(crate) struct At<'a> {
    pub path: &'a Path,
    pub mesh: usize,
    pub primitive: usize,
}

impl At<'_> {
    fn fail(&self, source: AnimationError) -> GltfError {
        GltfError::Primitive {
            path: self.path.to_owned(),
            mesh: self.mesh,
            primitive: self.primitive,
            source,
        }
    }

    fn used_as(&self, what: &str) -> String {
        format!("mesh {} primitive {} {what}", self.mesh, self.primitive)
    }
}

/// Every `JOINTS_n`/`WEIGHTS_n` set from `n = 0` up to the first missing pair, or `None`
/// when the primitive has no `JOINTS_0`/`WEIGHTS_0`.
pub(crate) fn load_influences(
    reader: Reader<'_>,
    at: At<'_>,
    primitive: &Primitive<'_>,
    vertices: usize,
) -> Result<Option<JointInfluences>, GltfError> {
    let mut sets = Vec::new();
    for set in 0.. {
        let joints = primitive.get(&Semantic::Joints(set));
        let weights = primitive.get(&Semantic::Weights(set));
        if joints.is_none() && weights.is_none() {
            break;
        }
        let joints = match joints {
            Some(a) => reader.joints(a, &at.used_as(&format!("JOINTS_{set}")))?,
            None => Vec::new(),
        };
        let weights = match weights {
            Some(a) => reader.skin_weights(a, &at.used_as(&format!("WEIGHTS_{set}")))?,
            None => Vec::new(),
        };
        if joints.len() != vertices || weights.len() != vertices {
            return Err(at.fail(AnimationError::InfluenceCount {
                set: set as usize,
                joints: joints.len(),
                weights: weights.len(),
                vertices,
            }));
        }
        sets.push((joints, weights));
    }
    if sets.is_empty() {
        return Ok(None);
    }
    JointInfluences::new(sets).map(Some).map_err(|e| at.fail(e))
}

/// What morph targets are read from beyond the primitive: the document (for accessors by
/// index) and the targets' `TEXCOORD_n` attributes, which the gltf crate's model drops.
#[derive(Clone, Copy)]
pub(crate) struct TargetSource<'a> {
    pub document: &'a Document,
    pub tex_coords: &'a TexCoordTargets,
}

/// The primitive's morph targets, in order, each checked against `vertices`: `POSITION`, `NORMAL`, and `TEXCOORD_n` for each set `n` the primitive has
/// (`tex_coords`; a target's set the primitive lacks is skipped with a warning).
pub(crate) fn load_targets(
    reader: Reader<'_>,
    at: At<'_>,
    primitive: &Primitive<'_>,
    vertices: usize,
    tex_coords: &[Vec<Vec2>],
    source: TargetSource<'_>,
    warnings: &mut Vec<String>,
) -> Result<Vec<MorphTarget>, GltfError> {
    primitive
        .morph_targets()
        .enumerate()
        .map(|(k, target)| {
            let read = |accessor: Option<gltf::Accessor<'_>>, what: &str| {
                accessor
                    .map(|a| reader.vec3(a, &at.used_as(&format!("target {k} {what}"))))
                    .transpose()
            };
            let mut uv_deltas = vec![None; tex_coords.len()];
            for &(set, index) in source.tex_coords.of(at.mesh, at.primitive, k) {
                let used_as = at.used_as(&format!("target {k} TEXCOORD_{set}"));
                let Some(accessor) = source.document.accessors().nth(index) else {
                    return Err(GltfError::Accessor {
                        path: at.path.to_owned(),
                        accessor: index,
                        used_as,
                        problem: format!(
                            "does not exist (the file has {} accessors)",
                            source.document.accessors().len()
                        ),
                    });
                };
                let deltas = reader.tex_coord_deltas(accessor, &used_as)?;
                match uv_deltas.get_mut(set as usize) {
                    Some(slot) => *slot = Some(deltas),
                    None => warnings.push(format!(
                        "{}: {used_as}: ignored: the primitive has no TEXCOORD_{set}",
                        at.path.display()
                    )),
                }
            }
            let target = MorphTarget {
                positions: read(target.positions(), "POSITION")?,
                normals: read(target.normals(), "NORMAL")?,
                tex_coords: uv_deltas,
            };
            target.check(k, vertices).map_err(|e| at.fail(e))?;
            Ok(target)
        })
        .collect()
}

/// Every skin of the file: its joints and inverse bind matrices (identities when absent).
pub(crate) fn load_skins(
    reader: Reader<'_>,
    document: &Document,
) -> Result<Vec<SkinData>, GltfError> {
    document
        .skins()
        .map(|skin| {
            let i = skin.index();
            let fail = |problem: String| GltfError::Skin {
                path: reader.path.to_owned(),
                skin: i,
                problem,
            };
            let joints: Vec<usize> = skin.joints().map(|n| n.index()).collect();
            let mut inverse_bind = match skin.inverse_bind_matrices() {
                Some(a) => reader.mat4(a, &format!("skin {i} inverseBindMatrices"))?,
                None => vec![Mat4::IDENTITY; joints.len()],
            };
            if inverse_bind.len() < joints.len() {
                return Err(fail(format!(
                    "{} inverse bind matrices for {} joints",
                    inverse_bind.len(),
                    joints.len()
                )));
            }
            inverse_bind.truncate(joints.len());
            if let Some(j) = inverse_bind.iter().position(|m| !m.is_finite()) {
                return Err(fail(format!("inverse bind matrix {j} is not finite")));
            }
            Ok(SkinData {
                name: skin
                    .name()
                    .map_or_else(|| format!("skin {i}"), str::to_owned),
                joints,
                inverse_bind,
            })
        })
        .collect()
}

/// Every skinned node's primitives use only joints its skin has (glTF leaves a skin on a node
/// whose primitives have no `JOINTS_0` without effect; such primitives are drawn rigidly).
pub(crate) fn check_joint_indices(
    path: &Path,
    nodes: &[NodeData],
    meshes: &[Vec<PrimitiveData>],
    skins: &[SkinData],
) -> Result<(), GltfError> {
    for (node, data) in nodes.iter().enumerate() {
        let (Some(skin), Some(mesh)) = (data.skin, data.mesh) else {
            continue;
        };
        let joints = skins.get(skin).map_or(0, |s| s.joints.len());
        for (primitive, p) in meshes.get(mesh).into_iter().flatten().enumerate() {
            let max = p.influences.as_ref().and_then(|i| i.max_joint());
            if let Some(joint) = max.filter(|&j| usize::from(j) >= joints) {
                return Err(GltfError::SkinnedPrimitive {
                    path: path.to_owned(),
                    node,
                    skin,
                    mesh,
                    primitive,
                    source: AnimationError::JointOutOfRange { joint, joints },
                });
            }
        }
    }
    Ok(())
}
