//! The one error type of the loader. Every variant names the file, and where the fault is
//! inside it (mesh and primitive, node, skin, accessor, animation and channel).

use std::path::PathBuf;

use kinetrace_animation::AnimationError;

/// Why a glTF file could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum GltfError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file is neither binary glTF (no `glTF` magic) nor JSON.
    #[error("{}: not a glTF file (neither binary glTF nor JSON)", path.display())]
    NotGltf {
        /// The file.
        path: PathBuf,
    },
    /// The binary container or the JSON is malformed (a truncated `.glb`, a syntax error).
    #[error("{}: cannot parse glTF: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the gltf crate said.
        source: gltf::Error,
    },
    /// The JSON parses but breaks the glTF 2.0 schema (dangling indices, bad enums, ...).
    #[error("{}: invalid glTF: {problems}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The schema violations, `json.path: problem`, separated by `; `.
        problems: String,
    },
    /// A buffer could not be loaded (missing `.bin`, bad base64, too short).
    #[error("{}: buffer {buffer}: {problem}", path.display())]
    Buffer {
        /// The file.
        path: PathBuf,
        /// Index of the buffer.
        buffer: usize,
        /// What is wrong.
        problem: String,
    },
    /// An accessor has the wrong type for its use, or reads outside its buffer.
    #[error("{}: accessor {accessor} ({used_as}): {problem}", path.display())]
    Accessor {
        /// The file.
        path: PathBuf,
        /// Index of the accessor.
        accessor: usize,
        /// What it was read for, e.g. `mesh 0 primitive 1 POSITION`.
        used_as: String,
        /// What is wrong.
        problem: String,
    },
    /// A primitive is made of points or lines (only triangles, strips and fans are drawn).
    #[error("{}: mesh {mesh} primitive {primitive}: mode {mode} is not TRIANGLES (nor strips or fans)", path.display())]
    NotTriangles {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
        /// The glTF mode (0 points, 1 lines, 2 line loop, 3 line strip).
        mode: u32,
    },
    /// A primitive has no `POSITION` attribute.
    #[error("{}: mesh {mesh} primitive {primitive} has no POSITION attribute", path.display())]
    MissingPositions {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
    },
    /// A vertex position is NaN or infinite.
    #[error("{}: mesh {mesh} primitive {primitive}: vertex {vertex} position is not finite", path.display())]
    NonFinitePosition {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
        /// Index of the vertex.
        vertex: usize,
    },
    /// A vertex index points past the primitive's vertices.
    #[error("{}: mesh {mesh} primitive {primitive}: index {index} is out of range ({vertex_count} vertices)", path.display())]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
        /// The offending index value.
        index: u32,
        /// Vertices in the primitive.
        vertex_count: usize,
    },
    /// A node's TRS or matrix has NaN or infinite entries.
    #[error("{}: node {node} has a non-finite transform", path.display())]
    NonFiniteTransform {
        /// The file.
        path: PathBuf,
        /// Node index.
        node: usize,
    },
    /// The node hierarchy is not a forest of trees rooted at the scene's nodes.
    #[error("{}: node {node} {problem}", path.display())]
    Hierarchy {
        /// The file.
        path: PathBuf,
        /// Node index.
        node: usize,
        /// What is wrong, e.g. `has two parents`.
        problem: &'static str,
    },
    /// The file has neither a scene nor any node.
    #[error("{}: has no scene and no nodes", path.display())]
    NoScene {
        /// The file.
        path: PathBuf,
    },
    /// An animation sampler is malformed (no keys, unsorted times, wrong value count).
    #[error("{}: animation {animation} channel {channel}: {source}", path.display())]
    Animation {
        /// The file.
        path: PathBuf,
        /// Animation index.
        animation: usize,
        /// Channel index within the animation (the sampler index for samplers no channel uses).
        channel: usize,
        /// What is wrong with the sampler.
        source: AnimationError,
    },
    /// A primitive's skin or morph data is malformed: `JOINTS_n`/`WEIGHTS_n` or morph target
    /// deltas that do not have one entry per vertex, non-finite weights or deltas.
    #[error("{}: mesh {mesh} primitive {primitive}: {source}", path.display())]
    Primitive {
        /// The file.
        path: PathBuf,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
        /// What is wrong.
        source: AnimationError,
    },
    /// A skinned node's primitive uses a joint index past its skin's joints.
    #[error("{}: node {node} (skin {skin}), mesh {mesh} primitive {primitive}: {source}", path.display())]
    SkinnedPrimitive {
        /// The file.
        path: PathBuf,
        /// The node with the skin and the mesh.
        node: usize,
        /// Skin index.
        skin: usize,
        /// Mesh index.
        mesh: usize,
        /// Primitive index within the mesh.
        primitive: usize,
        /// What is wrong ([`AnimationError::JointOutOfRange`]).
        source: AnimationError,
    },
    /// A skin's inverse bind matrices are fewer than its joints, or not finite.
    #[error("{}: skin {skin}: {problem}", path.display())]
    Skin {
        /// The file.
        path: PathBuf,
        /// Skin index.
        skin: usize,
        /// What is wrong.
        problem: String,
    },
}
