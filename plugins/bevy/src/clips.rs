//! A glTF file's clips played by Bevy's own `AnimationPlayer`: the node tracks kinetrace's
//! loader read (translation, rotation, scale; LINEAR, STEP or CUBICSPLINE) become the curves
//! of one Bevy `AnimationClip`, each node an `AnimationTargetId` animated by one player, so a
//! game drives them as it drives any Bevy animation (speed, pause, seek, blending). The clips
//! that play together in kinetrace (all of them unless one is chosen) make one clip whose
//! duration is kinetrace's loop, so both wrap at the same time.
//!
//! Nodes with morph-weight tracks keep kinetrace's own tracks (Bevy's morph weights are not
//! bridged yet). Bevy's animation runs before kinetrace's `Stage::Animate` (the bridge orders
//! them), so kinetrace's skinning poses the joints where Bevy put them that frame.

use bevy_animation::animation_curves::{AnimatableCurve, AnimatableKeyframeCurve};
use bevy_animation::gltf_curves::{CubicKeyframeCurve, CubicRotationCurve, SteppedKeyframeCurve};
use bevy_animation::graph::{AnimationGraph, AnimationGraphHandle};
use bevy_animation::{
    AnimatedBy, AnimationClip, AnimationPlayer, AnimationTargetId, animated_field,
};
use bevy_asset::Assets;
use bevy_curve::{ConstantCurve, Interval};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3, Vec4};
use kinetrace_animation::{
    AnimatedNode, AnimationLibrary, Interpolation, Keyframe, Property, Sampler,
};

/// Moves the node tracks of the clips that play into one Bevy `AnimationClip` played (on
/// repeat) by a new `AnimationPlayer` entity, which it returns; `None` when nothing is
/// animated that way. `world` must hold `Assets<AnimationClip>` and `Assets<AnimationGraph>`
/// (Bevy's `AnimationPlugin`).
pub fn play_clips_with_bevy(world: &mut World) -> Option<Entity> {
    let library = world.get_resource::<AnimationLibrary>()?.clone();
    let mut clip = AnimationClip::default();
    let mut targets = Vec::new();
    let mut q = world.query::<(Entity, &AnimatedNode)>();
    for (entity, node) in q.iter(world) {
        let playing = node.tracks.iter().filter(|t| library.plays(t.clip));
        if node
            .tracks
            .iter()
            .any(|t| matches!(t.property, Property::Weights(_)))
        {
            continue;
        }
        let id = AnimationTargetId::from_name(&Name::new(format!("kinetrace node {entity}")));
        for track in playing {
            add_track(&mut clip, id, &track.property);
        }
        targets.push((entity, id));
    }
    if targets.is_empty() {
        return None;
    }
    clip.set_duration(library.duration());
    let clip = world.resource_mut::<Assets<AnimationClip>>().add(clip);
    let (graph, node) = AnimationGraph::from_clip(clip);
    let graph = world.resource_mut::<Assets<AnimationGraph>>().add(graph);
    let mut player = AnimationPlayer::default();
    player.play(node).repeat();
    let player = world
        .spawn((
            player,
            AnimationGraphHandle(graph),
            Name::new("kinetrace clips"),
        ))
        .id();
    for (entity, id) in targets {
        world
            .entity_mut(entity)
            .remove::<AnimatedNode>()
            .insert((id, AnimatedBy(player)));
    }
    Some(player)
}

/// The value of a sampler with one keyframe (Bevy's keyframe curves want two): its value,
/// the middle of the three a cubic spline keeps per key.
fn single_key<T: Keyframe>(s: &Sampler<T>) -> Option<T> {
    match s.interpolation() {
        Interpolation::CubicSpline => s.values().get(1).copied(),
        _ => s.values().first().copied(),
    }
}

/// Adds `property`'s curve for `target` to `clip`.
fn add_track(clip: &mut AnimationClip, target: AnimationTargetId, property: &Property) {
    match property {
        Property::Translation(s) => add_vec3(clip, target, s, true),
        Property::Scale(s) => add_vec3(clip, target, s, false),
        Property::Rotation(s) => add_rotation(clip, target, s),
        Property::Weights(_) => {}
    }
}

fn add_vec3(
    clip: &mut AnimationClip,
    target: AnimationTargetId,
    s: &Sampler<Vec3>,
    translation: bool,
) {
    macro_rules! put {
        ($curve:expr) => {
            if translation {
                clip.add_curve_to_target(
                    target,
                    AnimatableCurve::new(animated_field!(Transform::translation), $curve),
                );
            } else {
                clip.add_curve_to_target(
                    target,
                    AnimatableCurve::new(animated_field!(Transform::scale), $curve),
                );
            }
        };
    }
    let (times, values) = (s.times(), s.values());
    let keys = || times.iter().copied().zip(values.iter().copied());
    if times.len() < 2 {
        if let Some(v) = single_key(s) {
            put!(ConstantCurve::new(Interval::EVERYWHERE, v));
        }
        return;
    }
    match s.interpolation() {
        Interpolation::Linear => {
            if let Ok(c) = AnimatableKeyframeCurve::new(keys()) {
                put!(c);
            }
        }
        Interpolation::Step => {
            if let Ok(c) = SteppedKeyframeCurve::new(keys()) {
                put!(c);
            }
        }
        Interpolation::CubicSpline => {
            if let Ok(c) = CubicKeyframeCurve::new(times.iter().copied(), values.iter().copied()) {
                put!(c);
            }
        }
    }
}

fn add_rotation(clip: &mut AnimationClip, target: AnimationTargetId, s: &Sampler<Quat>) {
    let field = || animated_field!(Transform::rotation);
    let (times, values) = (s.times(), s.values());
    let keys = || times.iter().copied().zip(values.iter().copied());
    if times.len() < 2 {
        if let Some(v) = single_key(s) {
            clip.add_curve_to_target(
                target,
                AnimatableCurve::new(field(), ConstantCurve::new(Interval::EVERYWHERE, v)),
            );
        }
        return;
    }
    match s.interpolation() {
        Interpolation::Linear => {
            if let Ok(c) = AnimatableKeyframeCurve::new(keys()) {
                clip.add_curve_to_target(target, AnimatableCurve::new(field(), c));
            }
        }
        Interpolation::Step => {
            if let Ok(c) = SteppedKeyframeCurve::new(keys()) {
                clip.add_curve_to_target(target, AnimatableCurve::new(field(), c));
            }
        }
        Interpolation::CubicSpline => {
            let v4 = values.iter().map(|q| Vec4::from(*q));
            if let Ok(c) = CubicRotationCurve::new(times.iter().copied(), v4) {
                clip.add_curve_to_target(target, AnimatableCurve::new(field(), c));
            }
        }
    }
}
