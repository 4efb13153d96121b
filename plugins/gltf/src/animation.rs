//! glTF animations to clips and per-node tracks. A clip's duration is the largest key time of
//! all its samplers (the benchmark harness's rule); channels that target a node given by a
//! `matrix` are ignored with a warning (glTF forbids animating such nodes, and the reference
//! harness keeps the matrix).

use gltf::animation::{Channel, Interpolation as GltfInterpolation, Property as GltfProperty};
use gltf::{Animation, Document};
use kinetrace_animation::{AnimationError, ClipInfo, Interpolation, Property, Sampler, Track};

use crate::GltfError;
use crate::accessor::Reader;

/// The clips of `document`, and each node's tracks (indexed by node).
pub(crate) fn load_animations(
    reader: Reader<'_>,
    document: &Document,
    matrix_nodes: &[bool],
    warnings: &mut Vec<String>,
) -> Result<(Vec<ClipInfo>, Vec<Vec<Track>>), GltfError> {
    let mut clips = Vec::new();
    let mut tracks = vec![Vec::new(); document.nodes().len()];
    for animation in document.animations() {
        clips.push(ClipInfo {
            name: animation
                .name()
                .map_or_else(|| format!("animation {}", animation.index()), str::to_owned),
            duration: clip_duration(reader, &animation)?,
        });
        for channel in animation.channels() {
            let node = channel.target().node().index();
            if matrix_nodes.get(node).copied().unwrap_or(false) {
                warnings.push(format!(
                    "{}: animation {} channel {} targets node {node}, which has a matrix: ignored",
                    reader.path.display(),
                    animation.index(),
                    channel.index()
                ));
                continue;
            }
            let track = load_track(reader, &animation, &channel)?;
            tracks[node].push(track);
        }
    }
    Ok((clips, tracks))
}

/// The largest key time over all samplers of the animation.
fn clip_duration(reader: Reader<'_>, animation: &Animation<'_>) -> Result<f32, GltfError> {
    let mut duration = 0.0f32;
    for (s, sampler) in animation.samplers().enumerate() {
        let used_as = format!("animation {} sampler {s} input", animation.index());
        let times = reader.floats(sampler.input(), &used_as)?;
        duration = times.iter().copied().fold(duration, f32::max);
    }
    Ok(duration)
}

fn load_track(
    reader: Reader<'_>,
    animation: &Animation<'_>,
    channel: &Channel<'_>,
) -> Result<Track, GltfError> {
    let sampler = channel.sampler();
    let interpolation = match sampler.interpolation() {
        GltfInterpolation::Linear => Interpolation::Linear,
        GltfInterpolation::Step => Interpolation::Step,
        GltfInterpolation::CubicSpline => Interpolation::CubicSpline,
    };
    let at = |what: &str| {
        format!(
            "animation {} channel {} {what}",
            animation.index(),
            channel.index()
        )
    };
    let times = reader.floats(sampler.input(), &at("input"))?;
    let output = sampler.output();
    let used_as = at("output");
    let property = match channel.target().property() {
        GltfProperty::Translation => reader
            .vec3(output, &used_as)
            .map(|v| Sampler::new(interpolation, times, v).map(Property::Translation))?,
        GltfProperty::Scale => reader
            .vec3(output, &used_as)
            .map(|v| Sampler::new(interpolation, times, v).map(Property::Scale))?,
        GltfProperty::Rotation => reader
            .rotations(output, &used_as)
            .map(|v| Sampler::new(interpolation, times, v).map(Property::Rotation))?,
        GltfProperty::MorphTargetWeights => {
            let values = reader.weights(output, &used_as)?;
            let per_key = times.len() * interpolation.elements_per_key();
            let width = values.len().checked_div(per_key).unwrap_or(0);
            Sampler::with_width(interpolation, times, values, width).map(Property::Weights)
        }
    };
    let property = property.map_err(|source: AnimationError| GltfError::Animation {
        path: reader.path.to_owned(),
        animation: animation.index(),
        channel: channel.index(),
        source,
    })?;
    Ok(Track {
        clip: animation.index() as u32,
        property,
    })
}
