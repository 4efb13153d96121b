//! A glTF file's clips played by Bevy's own `AnimationPlayer`: the node tracks kinetrace's
//! loader read (translation, rotation, scale; LINEAR, STEP or CUBICSPLINE) become the curves
//! of one Bevy `AnimationClip`, each node an `AnimationTargetId` animated by one player, so a
//! game drives them as it drives any Bevy animation (speed, pause, seek, blending). The clips
//! that play together in kinetrace (all of them unless one is chosen) make one clip whose
//! duration is kinetrace's loop, so both wrap at the same time.
//!
//! Morph-weight tracks become `WeightsCurve`s: their node's kinetrace `MorphWeights` becomes
//! Bevy's `MorphWeights`, and the meshes it drives get a `MeshMorphWeights` reference to it,
//! as Bevy's glTF loader spawns them. Bevy's animation runs before the bridge and kinetrace's
//! `Stage::Animate` (the bridge orders them), so kinetrace's skinning and morphing pose the
//! meshes where Bevy put the joints and weights that frame.

use bevy_animation::animation_curves::WeightsCurve;
use bevy_animation::animation_curves::{AnimatableCurve, AnimatableKeyframeCurve};
use bevy_animation::gltf_curves::{
    CubicKeyframeCurve, CubicRotationCurve, SteppedKeyframeCurve, WideCubicKeyframeCurve,
    WideLinearKeyframeCurve, WideSteppedKeyframeCurve,
};
use bevy_animation::graph::{AnimationGraph, AnimationGraphHandle};
use bevy_animation::{
    AnimatedBy, AnimationClip, AnimationPlayer, AnimationTargetId, animated_field,
};
use bevy_asset::{Assets, Handle};
use bevy_curve::{ConstantCurve, Interval};
use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_mesh::morph::{MeshMorphWeights, MorphWeights as BevyMorphWeights};
use bevy_mesh::{Mesh, Mesh3d};
use bevy_transform::components::Transform;
use glam::{Quat, Vec3, Vec4};
use kinetrace_animation::{
    AnimatedNode, AnimationLibrary, Interpolation, Keyframe, MorphWeights, Property, Sampler,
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
        let mut node = world.entity_mut(entity);
        node.remove::<AnimatedNode>()
            .insert((id, AnimatedBy(player)));
        if let Some(weights) = node.take::<MorphWeights>() {
            hand_weights_to_bevy(world, entity, weights);
        }
    }
    Some(player)
}

/// `node`'s morph weights become Bevy's `MorphWeights`, referenced by the morphing meshes it
/// drives (itself and its children, as kinetrace's pose reads them).
fn hand_weights_to_bevy(world: &mut World, node: Entity, weights: MorphWeights) {
    let mut children = world.query::<(Entity, &ChildOf, &Mesh3d)>();
    let mut meshes: Vec<(Entity, Handle<Mesh>)> = children
        .iter(world)
        .filter(|(_, parent, _)| parent.parent() == node)
        .map(|(e, _, m)| (e, m.0.clone()))
        .collect();
    if let Some(m) = world.get::<Mesh3d>(node) {
        meshes.push((node, m.0.clone()));
    }
    let assets = world.resource::<Assets<Mesh>>();
    meshes.retain(|(_, h)| {
        assets
            .get(h)
            .is_some_and(|m| m.get_morph_targets().is_some())
    });
    let first = meshes.first().map(|(_, h)| h.clone());
    let bevy = BevyMorphWeights::new(weights.0, first).unwrap_or_default();
    world.entity_mut(node).insert(bevy);
    for (e, _) in meshes {
        world
            .entity_mut(e)
            .insert(MeshMorphWeights::Reference(node));
    }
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
        Property::Weights(s) => add_weights(clip, target, s),
    }
}

fn add_weights(clip: &mut AnimationClip, target: AnimationTargetId, s: &Sampler<f32>) {
    let (times, values) = (s.times(), s.values());
    if times.len() < 2 {
        // Bevy's curves want two keys: the one key's weights held from its time on.
        let per_key = values.len() / times.len().max(1);
        let offset = if s.interpolation() == Interpolation::CubicSpline {
            s.width()
        } else {
            0
        };
        let Some(w) = values
            .get(offset..offset + s.width())
            .filter(|_| per_key > 0)
        else {
            return;
        };
        let t = times.first().copied().unwrap_or(0.0);
        let held = w.iter().chain(w).copied();
        if let Ok(c) = WideSteppedKeyframeCurve::new([t, t + 1.0], held) {
            clip.add_curve_to_target(target, WeightsCurve(c));
        }
        return;
    }
    let times = times.iter().copied();
    let values = values.iter().copied();
    match s.interpolation() {
        Interpolation::Linear => {
            if let Ok(c) = WideLinearKeyframeCurve::new(times, values) {
                clip.add_curve_to_target(target, WeightsCurve(c));
            }
        }
        Interpolation::Step => {
            if let Ok(c) = WideSteppedKeyframeCurve::new(times, values) {
                clip.add_curve_to_target(target, WeightsCurve(c));
            }
        }
        Interpolation::CubicSpline => {
            if let Ok(c) = WideCubicKeyframeCurve::new(times, values) {
                clip.add_curve_to_target(target, WeightsCurve(c));
            }
        }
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
