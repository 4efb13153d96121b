//! Tracks: one sampler bound to one property of one node, tagged with the clip it belongs to,
//! and the evaluation of a node's tracks over its rest pose at one time.

use bevy_transform::components::Transform;
use glam::{Quat, Vec3};

use crate::Sampler;

/// The property a track animates, with its sampler (glTF `channel.target.path`).
#[derive(Clone, Debug, PartialEq)]
pub enum Property {
    /// Local translation.
    Translation(Sampler<Vec3>),
    /// Local rotation (unit quaternion).
    Rotation(Sampler<Quat>),
    /// Local scale.
    Scale(Sampler<Vec3>),
    /// Morph-target weights, one per target (the sampler's width).
    Weights(Sampler<f32>),
}

/// One animated property of one node, as part of clip `clip` (the glTF animation index).
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Index of the clip in [`AnimationLibrary::clips`](crate::AnimationLibrary::clips).
    pub clip: u32,
    /// What it animates and how.
    pub property: Property,
}

impl Track {
    /// The last key time of the track's sampler.
    pub fn end(&self) -> f32 {
        match &self.property {
            Property::Translation(s) | Property::Scale(s) => s.end(),
            Property::Rotation(s) => s.end(),
            Property::Weights(s) => s.end(),
        }
    }
}

/// A node's local transform at time `t`: `rest` with every property that a playing track
/// animates replaced by the track's value. Weights tracks write into `weights` when given
/// (the first `min(len, width)` weights); a later track overrides an earlier one, as glTF
/// channels are applied in order.
///
/// ```
/// use bevy_transform::components::Transform;
/// use glam::Vec3;
/// use kinetrace_animation::{Interpolation, Property, Sampler, Track, sample_tracks};
///
/// let s = Sampler::new(Interpolation::Step, vec![0.0, 1.0], vec![Vec3::ZERO, Vec3::Y]).unwrap();
/// let tracks = [Track { clip: 0, property: Property::Translation(s) }];
/// let rest = Transform::from_scale(Vec3::splat(2.0));
/// let local = sample_tracks(&tracks, &rest, 1.5, |_| true, None);
/// assert_eq!(local, Transform::from_translation(Vec3::Y).with_scale(Vec3::splat(2.0)));
/// ```
pub fn sample_tracks(
    tracks: &[Track],
    rest: &Transform,
    t: f64,
    plays: impl Fn(u32) -> bool,
    mut weights: Option<&mut [f32]>,
) -> Transform {
    let mut local = *rest;
    for track in tracks.iter().filter(|track| plays(track.clip)) {
        match &track.property {
            Property::Translation(s) => local.translation = s.sample(t),
            Property::Rotation(s) => local.rotation = s.sample(t),
            Property::Scale(s) => local.scale = s.sample(t),
            Property::Weights(s) => {
                if let Some(out) = weights.as_deref_mut() {
                    s.sample_into(t, out);
                }
            }
        }
    }
    local
}
