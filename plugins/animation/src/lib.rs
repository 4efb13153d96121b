//! Animation for kinetrace: glTF 2.0 clip sampling (LINEAR, STEP and CUBICSPLINE, slerp for
//! rotations) into local `Transform`s and morph weights, before bevy_transform propagates them.
//!
//! The core ([`Sampler`], [`Track`], [`AnimationLibrary`], [`sample_tracks`]) knows nothing of
//! the ECS; [`AnimationPlugin`] adds the one system, [`animate_nodes`], to
//! [`Stage::Animate`](kinetrace_engine::Stage::Animate).
//!
//! Time follows the benchmark protocol: frame `f` samples every playing clip at `f / fps`
//! seconds, wrapped (fmod) at the longest playing clip's end; each sampler clamps outside its
//! own keys.

mod clip;
mod library;
mod plugin;
mod sampler;

pub use clip::{Property, Track, sample_tracks};
pub use library::{AnimationLibrary, ClipInfo, wrap_time};
pub use plugin::{AnimatedNode, AnimationPlugin, AnimationSystems, MorphWeights, animate_nodes};
pub use sampler::{Interpolation, Keyframe, Sampler, slerp};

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
}
