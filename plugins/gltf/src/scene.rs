//! The loaded scene as plain data: meshes, the node forest, clips and tracks, with no ECS.
//! [`GltfScene::spawn`](crate::GltfScene::spawn) turns it into entities.

use std::path::PathBuf;

use bevy_transform::components::Transform;
use glam::{Affine3A, Mat4};
use kinetrace_animation::{AnimationLibrary, ClipInfo, Track};
use kinetrace_engine::{Aabb, TraceLight};

use crate::PrimitiveData;

/// One glTF node.
#[derive(Clone, Debug)]
pub struct NodeData {
    /// The node's name, or `node N` when it has none.
    pub name: String,
    /// Local transform at rest (from TRS, or the decomposed `matrix`).
    pub transform: Transform,
    /// True when the file gave a `matrix` rather than TRS.
    pub has_matrix: bool,
    /// Child node indices, in file order.
    pub children: Vec<usize>,
    /// Index into [`GltfScene::meshes`].
    pub mesh: Option<usize>,
    /// Vertical field of view of the node's perspective camera.
    pub camera: Option<f32>,
    /// The node's `KHR_lights_punctual` light.
    pub light: Option<TraceLight>,
    /// Index into [`GltfScene::skins`] of the node's skin: its mesh's primitives with joint
    /// influences are skinned by it (and the node's own transform is then ignored for them).
    pub skin: Option<usize>,
    /// Animation tracks that target this node.
    pub tracks: Vec<Track>,
    /// Initial morph weights (`node.weights`, else `mesh.weights`, else zeros), one per
    /// target of the node's mesh; empty when it has none.
    pub weights: Vec<f32>,
}

/// One glTF skin (§3.7.3).
#[derive(Clone, Debug, PartialEq)]
pub struct SkinData {
    /// The skin's name, or `skin N`.
    pub name: String,
    /// Its joints, as node indices; joint `i` of a primitive's `JOINTS_n` is `joints[i]`.
    pub joints: Vec<usize>,
    /// Per joint, bind space from the joint's space (identities when the file has none).
    pub inverse_bind: Vec<Mat4>,
}

/// A glTF file as data, ready to inspect ([`GltfScene::summary`]) or to spawn.
#[derive(Clone, Debug)]
pub struct GltfScene {
    /// The file it came from.
    pub path: PathBuf,
    /// Per glTF mesh, its primitives. Instances share the `Arc`s.
    pub meshes: Vec<Vec<PrimitiveData>>,
    /// Every node of the file, by glTF index.
    pub nodes: Vec<NodeData>,
    /// Root nodes of the scene drawn (the default scene, else scene 0, else every node
    /// without a parent when the file has no scene).
    pub roots: Vec<usize>,
    /// The animations, in file order.
    pub clips: Vec<ClipInfo>,
    /// The skins of the file.
    pub skins: Vec<SkinData>,
    /// World-space box of the scene's triangles at rest (node TRS, no animation).
    pub bounds: Aabb,
    /// What was tolerated while loading (ignored normals, channels, partial triangles).
    pub warnings: Vec<String>,
}

impl GltfScene {
    /// The scene's nodes depth-first from the roots, children in order, each with its
    /// parent: the order of the benchmark harness's triangle dumps.
    pub fn depth_first(&self) -> Vec<(usize, Option<usize>)> {
        self.depth_first_from(&self.roots)
    }

    /// The trees under `roots` depth-first, children in order, each node with its parent.
    pub fn depth_first_from(&self, roots: &[usize]) -> Vec<(usize, Option<usize>)> {
        let mut order = Vec::new();
        let mut stack: Vec<(usize, Option<usize>)> =
            roots.iter().rev().map(|&r| (r, None)).collect();
        while let Some((node, parent)) = stack.pop() {
            order.push((node, parent));
            if let Some(data) = self.nodes.get(node) {
                stack.extend(data.children.iter().rev().map(|&c| (c, Some(node))));
            }
        }
        order
    }

    /// World transform at rest of every node in the scene (`None` for nodes outside it).
    pub fn rest_world(&self) -> Vec<Option<Affine3A>> {
        let mut world = vec![None; self.nodes.len()];
        for (node, parent) in self.depth_first() {
            let parent = parent.and_then(|p| world[p]).unwrap_or(Affine3A::IDENTITY);
            world[node] = Some(parent * self.nodes[node].transform.compute_affine());
        }
        world
    }

    /// The first node, depth-first, with a perspective camera.
    pub fn camera_node(&self) -> Option<usize> {
        self.first(|n| n.camera.is_some())
    }

    /// The nodes with a light, depth-first.
    pub fn light_nodes(&self) -> Vec<usize> {
        let lit = |&(n, _): &(usize, _)| self.nodes[n].light.is_some();
        self.depth_first()
            .into_iter()
            .filter(lit)
            .map(|(n, _)| n)
            .collect()
    }

    /// The file name without its folders, for messages.
    pub fn file_name(&self) -> String {
        self.path.file_name().map_or_else(
            || self.path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    }

    /// True when any node has animation tracks (the protocol then runs 60 frames, else 1).
    pub fn is_animated(&self) -> bool {
        self.nodes.iter().any(|n| !n.tracks.is_empty())
    }

    /// The clips as a resource, all playing.
    pub fn animation_library(&self) -> AnimationLibrary {
        AnimationLibrary::new(self.clips.clone())
    }

    fn first(&self, pred: impl Fn(&NodeData) -> bool) -> Option<usize> {
        self.depth_first()
            .into_iter()
            .map(|(n, _)| n)
            .find(|&n| pred(&self.nodes[n]))
    }
}
