//! glTF meshes to triangle meshes: positions, optional normals, and indices (or `0..n` when
//! the primitive has none), with their skin influences and morph targets (`deform`), strips
//! and fans converted to triangle lists (glTF 2.0
//! §3.7.2.1 winding: strip triangle `k` is `(k, k+1, k+2)` for even `k`, `(k+1, k, k+2)` for
//! odd, fan triangle `k` is `(0, k+1, k+2)`).

use std::sync::Arc;

use glam::Vec4;
use gltf::mesh::Mode;
use gltf::{Mesh as GltfMesh, Primitive, Semantic};
use kinetrace_animation::{JointInfluences, MorphTarget};
use kinetrace_engine::{TraceMaterial, TriangleMesh};

use crate::GltfError;
use crate::accessor::Reader;
use crate::skins_morphs::{At, load_influences, load_targets};

/// One drawable primitive of a glTF mesh. Every node that uses the mesh shares `mesh`,
/// `influences` and `targets`.
#[derive(Clone, Debug)]
pub struct PrimitiveData {
    /// Object-space triangles (bind pose, base positions), shared by all instances.
    pub mesh: Arc<TriangleMesh>,
    /// The primitive's material (base colour factor; white when it has none).
    pub material: TraceMaterial,
    /// Every `JOINTS_n`/`WEIGHTS_n` set, when it has `JOINTS_0`/`WEIGHTS_0`; used when the
    /// node drawing it has a skin.
    pub influences: Option<Arc<JointInfluences>>,
    /// The morph targets (`POSITION` and `NORMAL` deltas), empty when it has none.
    pub targets: Arc<[MorphTarget]>,
}

impl PrimitiveData {
    /// Number of morph targets.
    pub fn morph_targets(&self) -> usize {
        self.targets.len()
    }

    /// True when the primitive has `JOINTS_0` and `WEIGHTS_0`.
    pub fn is_skinned(&self) -> bool {
        self.influences.is_some()
    }
}

/// Loads every primitive of `mesh`; `warnings` collects what was dropped (normals that do not
/// fit, a trailing partial triangle).
pub(crate) fn load_mesh(
    reader: Reader<'_>,
    mesh: GltfMesh<'_>,
    warnings: &mut Vec<String>,
) -> Result<Vec<PrimitiveData>, GltfError> {
    let count = mesh.primitives().len();
    let base_name = mesh
        .name()
        .map_or_else(|| format!("mesh {}", mesh.index()), str::to_owned);
    mesh.primitives()
        .map(|primitive| {
            let name = if count > 1 {
                format!("{base_name}#{}", primitive.index())
            } else {
                base_name.clone()
            };
            load_primitive(reader, mesh.index(), &primitive, name, warnings)
        })
        .collect()
}

fn load_primitive(
    reader: Reader<'_>,
    mesh: usize,
    primitive: &Primitive<'_>,
    name: String,
    warnings: &mut Vec<String>,
) -> Result<PrimitiveData, GltfError> {
    let p = primitive.index();
    let path = reader.path;
    let mode = primitive.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Err(GltfError::NotTriangles {
            path: path.to_owned(),
            mesh,
            primitive: p,
            mode: mode.as_gl_enum(),
        });
    }
    let at = |what: &str| format!("mesh {mesh} primitive {p} {what}");
    let positions = match primitive.get(&Semantic::Positions) {
        Some(accessor) => reader.vec3(accessor, &at("POSITION"))?,
        None => {
            return Err(GltfError::MissingPositions {
                path: path.to_owned(),
                mesh,
                primitive: p,
            });
        }
    };
    if let Some(vertex) = positions.iter().position(|v| !v.is_finite()) {
        return Err(GltfError::NonFinitePosition {
            path: path.to_owned(),
            mesh,
            primitive: p,
            vertex,
        });
    }
    let raw = match primitive.indices() {
        Some(accessor) => reader.indices(accessor, &at("indices"))?,
        None => (0..positions.len() as u32).collect(),
    };
    if let Some(&index) = raw.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(GltfError::IndexOutOfRange {
            path: path.to_owned(),
            mesh,
            primitive: p,
            index,
            vertex_count: positions.len(),
        });
    }
    let indices = triangulate(mode, &raw);
    if mode == Mode::Triangles && !raw.len().is_multiple_of(3) {
        warnings.push(format!(
            "{}: {}: {} indices is not a multiple of 3; the last {} ignored",
            path.display(),
            at(""),
            raw.len(),
            raw.len() % 3
        ));
    }
    let normals = load_normals(reader, primitive, positions.len(), &at("NORMAL"), warnings);
    let place = At {
        path,
        mesh,
        primitive: p,
    };
    let influences = load_influences(reader, place, primitive, positions.len())?;
    let targets = load_targets(reader, place, primitive, positions.len())?;
    Ok(PrimitiveData {
        mesh: Arc::new(TriangleMesh {
            name,
            positions,
            normals,
            indices,
            ..Default::default()
        }),
        material: TraceMaterial::color(Vec4::from(
            primitive
                .material()
                .pbr_metallic_roughness()
                .base_color_factor(),
        )),
        influences: influences.map(Arc::new),
        targets: targets.into(),
    })
}

/// Normals when they are present, one per vertex and finite; else `None` with a warning.
fn load_normals(
    reader: Reader<'_>,
    primitive: &Primitive<'_>,
    vertex_count: usize,
    used_as: &str,
    warnings: &mut Vec<String>,
) -> Option<Vec<glam::Vec3>> {
    let accessor = primitive.get(&Semantic::Normals)?;
    let problem = match reader.vec3(accessor, used_as) {
        Ok(normals) if normals.len() != vertex_count => {
            format!("{} normals for {vertex_count} vertices", normals.len())
        }
        Ok(normals) if normals.iter().any(|n| !n.is_finite()) => "not finite".to_owned(),
        Ok(normals) => return Some(normals),
        Err(e) => e.to_string(),
    };
    warnings.push(format!(
        "{}: {used_as} ignored: {problem}",
        reader.path.display()
    ));
    None
}

/// Triangle lists from the indices of a `TRIANGLES`, `TRIANGLE_STRIP` or `TRIANGLE_FAN`
/// primitive. A trailing partial triangle of a list is dropped.
pub fn triangulate(mode: Mode, raw: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::TriangleStrip => (2..raw.len())
            .map(|k| {
                if k % 2 == 0 {
                    [raw[k - 2], raw[k - 1], raw[k]]
                } else {
                    [raw[k - 1], raw[k - 2], raw[k]]
                }
            })
            .collect(),
        Mode::TriangleFan => (2..raw.len())
            .map(|k| [raw[0], raw[k - 1], raw[k]])
            .collect(),
        _ => raw.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans_become_lists() {
        let raw = [0, 1, 2, 3, 4];
        assert_eq!(
            triangulate(Mode::TriangleStrip, &raw),
            vec![[0, 1, 2], [2, 1, 3], [2, 3, 4]]
        );
        assert_eq!(
            triangulate(Mode::TriangleFan, &raw),
            vec![[0, 1, 2], [0, 2, 3], [0, 3, 4]]
        );
        assert_eq!(triangulate(Mode::Triangles, &raw), vec![[0, 1, 2]]);
        assert!(triangulate(Mode::TriangleStrip, &[0, 1]).is_empty());
    }
}
