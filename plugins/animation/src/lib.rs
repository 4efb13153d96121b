//! Animation for kinetrace: glTF 2.0 clip sampling (LINEAR, STEP and CUBICSPLINE, slerp for
//! rotations; §3.11 and Appendix C) into local `Transform`s and morph weights, then posing of
//! skinned (§3.7.3) and morphed (§3.7.2.2) meshes into
//! [`PosedVertices`](kinetrace_engine::PosedVertices), before bevy_transform propagates the
//! transforms.
//!
//! The core ([`Sampler`], [`Track`], [`AnimationLibrary`], [`sample_tracks`], and
//! [`Deformation`] with [`skin_vertices`] and [`morph_vertices`]) knows nothing of the ECS;
//! [`AnimationPlugin`] adds [`animate_nodes`] and then [`pose_meshes`] to
//! [`Stage::Animate`](kinetrace_engine::Stage::Animate).
//!
//! Time follows the benchmark protocol: frame `f` samples every playing clip at `f / fps`
//! seconds, wrapped (fmod) at the longest playing clip's end; each sampler clamps outside its
//! own keys.

mod clip;
mod deform;
mod library;
mod plugin;
mod pose;
mod sampler;
mod world;

pub use clip::{Property, Track, sample_tracks};
pub use deform::{
    Deformation, JointInfluences, JointSet, Morph, MorphTarget, POSE_CHUNK, Skinning,
    morph_vertices, skin_vertices,
};
pub use library::{AnimationLibrary, ClipInfo, wrap_time};
pub use plugin::{AnimatedNode, AnimationPlugin, AnimationSystems, MorphWeights, animate_nodes};
pub use pose::{
    LastPose, MorphTargets, PoseCache, Skin, SkinWeights, has_deforming, pose_inputs_changed,
    pose_meshes,
};
pub use sampler::{Interpolation, Keyframe, Sampler, slerp};
pub use world::{WorldMatrices, affine_from, local_matrix};

/// What can go wrong when building samplers or choosing a clip.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnimationError {
    /// A sampler needs at least one key.
    #[error("animation sampler has no keys")]
    NoKeys,
    /// Key times must be finite and non-decreasing.
    #[error("animation sampler key {key} has time {time}: times must be finite and increasing")]
    KeyTimes {
        /// Index of the offending key.
        key: usize,
        /// Its time.
        time: f32,
    },
    /// The number of values does not fit the keys, the width and the interpolation.
    #[error(
        "animation sampler has {values} values for {keys} keys of width {width} with {interpolation:?} interpolation"
    )]
    ValueCount {
        /// Values given.
        values: usize,
        /// Keys given.
        keys: usize,
        /// Values per key and output.
        width: usize,
        /// The interpolation, which decides whether tangents are stored.
        interpolation: Interpolation,
    },
    /// A stored value or tangent is NaN or infinite.
    #[error("animation sampler value {index} is not finite")]
    NonFiniteValue {
        /// Index into the stored values.
        index: usize,
    },
    /// [`AnimationLibrary::select`] got a name or index that names no clip.
    #[error("no animation clip {requested:?}; available: {available}")]
    UnknownClip {
        /// What was asked for.
        requested: String,
        /// The clips there are, as `index "name"` pairs, or `none`.
        available: String,
    },
    /// A joint set's `JOINTS_n` and `WEIGHTS_n` do not both have one entry per vertex.
    #[error(
        "joint set {set}: {joints} JOINTS and {weights} WEIGHTS entries for {vertices} vertices"
    )]
    InfluenceCount {
        /// The set (`n` of `JOINTS_n`).
        set: usize,
        /// Entries of `JOINTS_n`.
        joints: usize,
        /// Entries of `WEIGHTS_n`.
        weights: usize,
        /// Vertices (entries of set 0).
        vertices: usize,
    },
    /// A skin weight is NaN or infinite.
    #[error("WEIGHTS_{set} of vertex {vertex} is not finite")]
    NonFiniteWeight {
        /// The set.
        set: usize,
        /// The vertex.
        vertex: usize,
    },
    /// A joint index points past the skin's joints.
    #[error("joint index {joint} is out of range (the skin has {joints} joints)")]
    JointOutOfRange {
        /// The largest joint index used.
        joint: u16,
        /// Joints of the skin.
        joints: usize,
    },
    /// Per-vertex data does not have one entry per mesh vertex.
    #[error("{what} have {found} entries for {expected} vertices")]
    VertexCount {
        /// What was counted.
        what: &'static str,
        /// Entries found.
        found: usize,
        /// Vertices of the mesh.
        expected: usize,
    },
    /// A morph target's deltas do not have one entry per vertex.
    #[error("morph target {target} {attribute} has {count} entries for {vertices} vertices")]
    MorphTargetCount {
        /// Index of the target.
        target: usize,
        /// `POSITION` or `NORMAL`.
        attribute: &'static str,
        /// Entries found.
        count: usize,
        /// Vertices of the primitive.
        vertices: usize,
    },
    /// A morph target delta is NaN or infinite.
    #[error("morph target {target} {attribute} of vertex {vertex} is not finite")]
    NonFiniteDelta {
        /// Index of the target.
        target: usize,
        /// `POSITION` or `NORMAL`.
        attribute: &'static str,
        /// The vertex.
        vertex: usize,
    },
    /// A skin's joint entity has no `Transform` (or its `ChildOf` chain is a cycle).
    #[error("joint {joint} of the skin has no Transform")]
    MissingJoint {
        /// Index of the joint in the skin.
        joint: usize,
    },
    /// A skinned entity's world transform cannot be inverted, so its pose has no object space.
    #[error("the skinned entity's world transform is singular (or missing)")]
    SingularTransform,
}
