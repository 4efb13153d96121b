//! glTF meshes to triangle meshes: positions, optional normals, texture coordinate sets
//! (`TEXCOORD_0`, `TEXCOORD_1`, ... up to the first missing one) and vertex colours
//! (`COLOR_0`), and indices (or `0..n` when the primitive has none), with their materials,
//! skin influences and morph targets (`deform`), strips and fans converted to triangle lists
//! (glTF 2.0 §3.7.2.1 winding: strip triangle `k` is `(k, k+1, k+2)` for even `k`,
//! `(k+1, k, k+2)` for odd, fan triangle `k` is `(0, k+1, k+2)`). Texture coordinates are
//! floats or normalised unsigned bytes or shorts; colours `VEC3` or `VEC4` of the same.
//! Morph targets' `TEXCOORD_n` deltas are read (for the sets the primitive has); their
//! `COLOR_n` and `TANGENT` deltas are not.

use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};
use gltf::mesh::Mode;
use gltf::{Mesh as GltfMesh, Primitive, Semantic};
use kinetrace_animation::{JointInfluences, MorphTarget};
use kinetrace_engine::{TraceMaterial, TriangleMesh};

use crate::GltfError;
use crate::accessor::Reader;
use crate::material::{self, Materials};
use crate::skins_morphs::{At, TargetSource, load_influences, load_targets};

/// One drawable primitive of a glTF mesh. Every node that uses the mesh shares `mesh`,
/// `influences` and `targets`.
#[derive(Clone, Debug)]
pub struct PrimitiveData {
    /// Object-space triangles (bind pose, base positions), shared by all instances.
    pub mesh: Arc<TriangleMesh>,
    /// The primitive's material: base colour, emission and alpha mode, with their textures
    /// (the default white material when it has none).
    pub material: TraceMaterial,
    /// The material's name, `material N` when it has none, `default` without a material.
    pub material_name: String,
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

/// Loads every primitive of `mesh`, with its material from `materials`; `warnings` collects
/// what was dropped (attributes that do not fit, a trailing partial triangle, images that
/// cannot be decoded).
pub(crate) fn load_mesh(
    reader: Reader<'_>,
    mesh: GltfMesh<'_>,
    materials: &mut Materials<'_>,
    targets: TargetSource<'_>,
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
            load_primitive(
                reader,
                mesh.index(),
                &primitive,
                name,
                materials,
                targets,
                warnings,
            )
        })
        .collect()
}

fn load_primitive(
    reader: Reader<'_>,
    mesh: usize,
    primitive: &Primitive<'_>,
    name: String,
    materials: &mut Materials<'_>,
    targets: TargetSource<'_>,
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
    let n = positions.len();
    let normals = load_normals(reader, primitive, n, &at("NORMAL"), warnings);
    let tex_coords = load_tex_coords(reader, primitive, n, &at(""), warnings);
    let colors = load_colors(reader, primitive, n, &at("COLOR_0"), warnings);
    let gltf_material = primitive.material();
    let material = materials.get(&gltf_material, warnings);
    let here = format!("{}: {}", path.display(), at("").trim_end());
    material::check_tex_coords(&here, &gltf_material, &material, tex_coords.len(), warnings);
    let place = At {
        path,
        mesh,
        primitive: p,
    };
    let influences = load_influences(reader, place, primitive, positions.len())?;
    let targets = load_targets(
        reader,
        place,
        primitive,
        positions.len(),
        &tex_coords,
        targets,
        warnings,
    )?;
    Ok(PrimitiveData {
        mesh: Arc::new(TriangleMesh {
            name,
            positions,
            normals,
            indices,
            tex_coords,
            colors,
        }),
        material,
        material_name: material::name(&gltf_material),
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
) -> Option<Vec<Vec3>> {
    let accessor = primitive.get(&Semantic::Normals)?;
    let read = reader.vec3(accessor, used_as);
    fitting(read, vertex_count, "normals", Vec3::is_finite)
        .map_err(|problem| ignored(reader, used_as, &problem, warnings))
        .ok()
}

/// Every `TEXCOORD_n` from `n = 0` up to the first missing one, each one per vertex and
/// finite. A set that does not fit is dropped with a warning, and so are the sets after it
/// (set `n` must stay at index `n`), as are sets after a gap. `at` names the primitive.
fn load_tex_coords(
    reader: Reader<'_>,
    primitive: &Primitive<'_>,
    vertex_count: usize,
    at: &str,
    warnings: &mut Vec<String>,
) -> Vec<Vec<Vec2>> {
    let mut sets = Vec::new();
    while let Some(accessor) = primitive.get(&Semantic::TexCoords(sets.len() as u32)) {
        let used_as = format!("{at}TEXCOORD_{}", sets.len());
        let read = reader.tex_coords(accessor, &used_as);
        match fitting(read, vertex_count, "texture coordinates", Vec2::is_finite) {
            Ok(set) => sets.push(set),
            Err(problem) => {
                ignored(reader, &used_as, &problem, warnings);
                break;
            }
        }
    }
    let later = primitive
        .attributes()
        .filter_map(|(semantic, _)| match semantic {
            Semantic::TexCoords(n) if n as usize > sets.len() => Some(n),
            _ => None,
        });
    for n in later {
        let problem = format!("TEXCOORD_{} is missing or dropped", sets.len());
        ignored(reader, &format!("{at}TEXCOORD_{n}"), &problem, warnings);
    }
    sets
}

/// `COLOR_0` when it is present, one per vertex and finite; else `None` with a warning.
fn load_colors(
    reader: Reader<'_>,
    primitive: &Primitive<'_>,
    vertex_count: usize,
    used_as: &str,
    warnings: &mut Vec<String>,
) -> Option<Vec<Vec4>> {
    let accessor = primitive.get(&Semantic::Colors(0))?;
    let read = reader.colors(accessor, used_as);
    fitting(read, vertex_count, "colours", Vec4::is_finite)
        .map_err(|problem| ignored(reader, used_as, &problem, warnings))
        .ok()
}

/// `read` when it has one finite value per vertex; else what is wrong (`what` names the
/// values).
fn fitting<T: Copy>(
    read: Result<Vec<T>, GltfError>,
    vertex_count: usize,
    what: &str,
    finite: impl Fn(T) -> bool,
) -> Result<Vec<T>, String> {
    match read {
        Ok(values) if values.len() != vertex_count => Err(format!(
            "{} {what} for {vertex_count} vertices",
            values.len()
        )),
        Ok(values) if !values.iter().all(|&v| finite(v)) => Err("not finite".to_owned()),
        Ok(values) => Ok(values),
        Err(GltfError::Accessor {
            accessor, problem, ..
        }) => Err(format!("accessor {accessor} {problem}")),
        Err(e) => Err(e.to_string()),
    }
}

/// The warning that the attribute `used_as` was dropped because of `problem`.
fn ignored(reader: Reader<'_>, used_as: &str, problem: &str, warnings: &mut Vec<String>) {
    warnings.push(format!(
        "{}: {used_as} ignored: {problem}",
        reader.path.display()
    ));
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
