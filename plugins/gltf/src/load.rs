//! `load`: a glTF 2.0 file (`.gltf` or `.glb`) to a [`GltfScene`]. Nodes keep their TRS (or
//! their matrix decomposed with glam); meshes are loaded once and shared by every node that
//! uses them; materials are made once, with their images decoded once and shared; animations
//! become clips and per-node tracks.

use std::path::Path;

use bevy_transform::components::Transform;
use glam::{Mat4, Quat, Vec3};
use gltf::camera::Projection;
use gltf::khr_lights_punctual::Kind;
use gltf::{Document, Node};
use kinetrace_engine::{Aabb, LightKind, TraceLight};

use crate::accessor::Reader;
use crate::animation::load_animations;
use crate::document::{Source, open};
use crate::material::Materials;
use crate::mesh::load_mesh;
use crate::skins_morphs::TargetSource;
use crate::skins_morphs::{check_joint_indices, load_skins};
use crate::{GltfError, GltfScene, NodeData, PrimitiveData};

/// Loads `path`, a glTF 2.0 file, with everything kinetrace draws or animates.
///
/// Fails, naming the file and the place in it, on unreadable or malformed input, on points
/// and lines, non-finite positions or transforms, indices out of range, a node hierarchy that
/// is not a forest, malformed animation samplers, and skin or morph data that does not fit
/// (joint indices past the skin, counts that differ from the vertices', non-finite weights,
/// deltas or inverse bind matrices). It never panics. A texture whose image is missing or
/// cannot be decoded is left out, with a warning (its material keeps its factors).
pub fn load(path: &Path) -> Result<GltfScene, GltfError> {
    let Source {
        document,
        buffers,
        tex_coord_targets,
    } = open(path)?;
    let reader = Reader {
        path,
        buffers: &buffers,
    };
    let mut warnings = Vec::new();
    let mut materials = Materials::new(path, &document, &buffers);
    let meshes = document
        .meshes()
        .map(|mesh| {
            let targets = TargetSource {
                document: &document,
                tex_coords: &tex_coord_targets,
            };
            load_mesh(reader, mesh, &mut materials, targets, &mut warnings)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut nodes = document
        .nodes()
        .map(|node| load_node(path, &node, &meshes))
        .collect::<Result<Vec<_>, _>>()?;
    let matrix_nodes: Vec<bool> = nodes.iter().map(|n| n.has_matrix).collect();
    let (clips, tracks) = load_animations(reader, &document, &matrix_nodes, &mut warnings)?;
    for (node, tracks) in nodes.iter_mut().zip(tracks) {
        node.tracks = tracks;
    }
    let skins = load_skins(reader, &document)?;
    check_joint_indices(path, &nodes, &meshes, &skins)?;
    let roots = scene_roots(path, &document, &nodes)?;
    let mut scene = GltfScene {
        path: path.to_owned(),
        meshes,
        nodes,
        roots,
        clips,
        skins,
        bounds: Aabb::EMPTY,
        warnings,
    };
    scene.bounds = rest_bounds(&scene);
    Ok(scene)
}

fn load_node(
    path: &Path,
    node: &Node<'_>,
    meshes: &[Vec<PrimitiveData>],
) -> Result<NodeData, GltfError> {
    let (transform, has_matrix) = node_transform(node);
    if !(transform.translation.is_finite()
        && transform.rotation.is_finite()
        && transform.scale.is_finite())
    {
        return Err(GltfError::NonFiniteTransform {
            path: path.to_owned(),
            node: node.index(),
        });
    }
    let mesh = node.mesh().map(|m| m.index());
    Ok(NodeData {
        name: node
            .name()
            .map_or_else(|| format!("node {}", node.index()), str::to_owned),
        transform,
        has_matrix,
        children: node.children().map(|c| c.index()).collect(),
        mesh,
        camera: node.camera().and_then(|c| match c.projection() {
            Projection::Perspective(p) => Some(p.yfov()),
            Projection::Orthographic(_) => None,
        }),
        light: light(node),
        skin: node.skin().map(|s| s.index()),
        tracks: Vec::new(),
        weights: initial_weights(node, mesh.and_then(|m| meshes.get(m))),
    })
}

/// The node's local transform, and whether it came from a matrix.
fn node_transform(node: &Node<'_>) -> (Transform, bool) {
    match node.transform() {
        gltf::scene::Transform::Matrix { matrix } => (from_matrix(matrix), true),
        gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let transform = Transform {
                translation: Vec3::from(translation),
                rotation: unit(Quat::from_array(rotation)),
                scale: Vec3::from(scale),
            };
            (transform, false)
        }
    }
}

/// The node's `KHR_lights_punctual` light.
fn light(node: &Node<'_>) -> Option<TraceLight> {
    let light = node.light()?;
    let kind = match light.kind() {
        Kind::Point => LightKind::Point,
        Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => LightKind::Spot {
            inner_cone: inner_cone_angle,
            outer_cone: outer_cone_angle,
        },
        Kind::Directional => LightKind::Directional,
    };
    Some(TraceLight {
        kind,
        color: Vec3::from(light.color()),
        intensity: light.intensity(),
        range: light.range().filter(|_| kind != LightKind::Directional),
    })
}

/// A glTF matrix as TRS (a shear, which TRS cannot hold, is lost). A zero scale leaves no
/// rotation to recover: it becomes the identity.
fn from_matrix(matrix: [[f32; 4]; 4]) -> Transform {
    let mut transform = Transform::from_matrix(Mat4::from_cols_array_2d(&matrix));
    if !transform.rotation.is_finite() && transform.scale.is_finite() {
        transform.rotation = Quat::IDENTITY;
    }
    transform
}

/// `q` normalised (glTF rotations must be unit; exporters round); the zero quaternion, which
/// is no rotation at all, becomes the identity.
fn unit(q: Quat) -> Quat {
    if q.length_squared() > 0.0 {
        q.normalize()
    } else if q.is_finite() {
        Quat::IDENTITY
    } else {
        q
    }
}

/// `node.weights`, else `mesh.weights`, else zeros, sized to the mesh's most targets.
fn initial_weights(node: &Node<'_>, primitives: Option<&Vec<PrimitiveData>>) -> Vec<f32> {
    let targets = primitives
        .into_iter()
        .flatten()
        .map(PrimitiveData::morph_targets)
        .max()
        .unwrap_or(0);
    let source = node
        .weights()
        .or_else(|| node.mesh().and_then(|m| m.weights()))
        .unwrap_or(&[]);
    (0..targets)
        .map(|k| source.get(k).copied().unwrap_or(0.0))
        .collect()
}

/// The roots of the scene to draw, after checking that every node has at most one parent
/// and that the roots have none (so a depth-first walk from them is finite).
fn scene_roots(
    path: &Path,
    document: &Document,
    nodes: &[NodeData],
) -> Result<Vec<usize>, GltfError> {
    let fail = |node, problem| GltfError::Hierarchy {
        path: path.to_owned(),
        node,
        problem,
    };
    let mut parent = vec![None; nodes.len()];
    for (n, node) in nodes.iter().enumerate() {
        for &c in &node.children {
            if parent[c].is_some() || c == n {
                return Err(fail(c, "has two parents (or is its own child)"));
            }
            parent[c] = Some(n);
        }
    }
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    let roots: Vec<usize> = match scene {
        Some(scene) => scene.nodes().map(|n| n.index()).collect(),
        None if nodes.is_empty() => {
            return Err(GltfError::NoScene {
                path: path.to_owned(),
            });
        }
        None => (0..nodes.len()).filter(|&n| parent[n].is_none()).collect(),
    };
    let mut listed = vec![false; nodes.len()];
    for &r in &roots {
        if parent[r].is_some() {
            return Err(fail(r, "is a scene root but has a parent"));
        }
        if std::mem::replace(&mut listed[r], true) {
            return Err(fail(r, "is listed twice in the scene"));
        }
    }
    Ok(roots)
}

/// The world box of every drawn primitive at rest (each mesh's box, transformed per instance).
fn rest_bounds(scene: &GltfScene) -> Aabb {
    let local: Vec<Aabb> = scene
        .meshes
        .iter()
        .map(|prims| {
            prims
                .iter()
                .fold(Aabb::EMPTY, |b, p| b.union(p.mesh.bounds()))
        })
        .collect();
    let world = scene.rest_world();
    scene
        .nodes
        .iter()
        .zip(world)
        .filter_map(|(node, world)| Some(local.get(node.mesh?)?.transformed(&world?)))
        .fold(Aabb::EMPTY, Aabb::union)
}
