//! The ECS side: the components a loader puts on animated nodes and the system that samples
//! them each frame in [`Stage::Animate`], before bevy_transform propagates local transforms.

use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use kinetrace_engine::{FrameClock, FrameStats, Stage};

use crate::{
    AnimationLibrary, Track, has_deforming, pose_inputs_changed, pose_meshes, sample_tracks,
};

/// A node that animation tracks drive.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct AnimatedNode {
    /// The node's tracks, in glTF channel order.
    pub tracks: Vec<Track>,
    /// The node's own TRS: the value of every property that no playing track animates.
    pub rest: Transform,
    /// The node's morph weights at rest (`node.weights`, else `mesh.weights`): the value of
    /// every weight that no playing track animates. Empty: such weights keep their current
    /// value.
    pub rest_weights: Vec<f32>,
}

/// Morph-target weights of a node's mesh, one per target. Weights tracks write here; entities
/// without this component ignore their weights tracks. Weights that no playing track animates
/// take the node's [`AnimatedNode::rest_weights`] (so that choosing another clip restores
/// them), or keep their current value when it has none.
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct MorphWeights(pub Vec<f32>);

/// Steps of the animation plugin inside [`Stage::Animate`].
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub enum AnimationSystems {
    /// Sample clips into local `Transform`s and [`MorphWeights`].
    Sample,
    /// Pose skinned and morphed meshes into `PosedVertices` ([`pose_meshes`]), after
    /// `Sample`.
    Pose,
}

/// Samples the [`AnimationLibrary`]'s clips into [`AnimatedNode`]s each frame, then poses
/// skinned and morphed meshes ([`pose_meshes`], only in scenes that have them and only when
/// an input changed). Needs `EnginePlugin` (the stages, [`FrameClock`], [`FrameStats`]).
pub struct AnimationPlugin;

impl Plugin for AnimationPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<AnimationLibrary>()
            .init_resource::<crate::pose::LastPose>()
            .configure_sets(
                PostUpdate,
                (AnimationSystems::Sample, AnimationSystems::Pose)
                    .chain()
                    .in_set(Stage::Animate),
            )
            .add_systems(
                PostUpdate,
                (
                    animate_nodes
                        .run_if(AnimationLibrary::should_run)
                        .in_set(AnimationSystems::Sample),
                    pose_meshes
                        .run_if(has_deforming.and_then(pose_inputs_changed))
                        .in_set(AnimationSystems::Pose),
                ),
            );
    }
}

/// Writes each [`AnimatedNode`]'s `Transform` (and [`MorphWeights`]) at the clock's time,
/// through `set_if_neq`, so that nodes whose pose did not change trigger no change detection
/// downstream. Adds its wall time to [`FrameStats::animate_ms`].
pub fn animate_nodes(
    library: Res<AnimationLibrary>,
    clock: Res<FrameClock>,
    mut stats: ResMut<FrameStats>,
    mut nodes: Query<(&AnimatedNode, &mut Transform, Option<&mut MorphWeights>)>,
    mut scratch: Local<Vec<f32>>,
) {
    let start = Instant::now();
    let t = library.time_at(clock.seconds());
    let plays = |clip| library.plays(clip);
    for (node, mut transform, weights) in &mut nodes {
        let Some(mut weights) = weights else {
            transform.set_if_neq(sample_tracks(&node.tracks, &node.rest, t, plays, None));
            continue;
        };
        scratch.clear();
        if node.rest_weights.len() == weights.0.len() {
            scratch.extend_from_slice(&node.rest_weights);
        } else {
            scratch.extend_from_slice(&weights.0);
        }
        let local = sample_tracks(&node.tracks, &node.rest, t, plays, Some(&mut scratch));
        transform.set_if_neq(local);
        if weights.0 != *scratch {
            weights.0.copy_from_slice(&scratch);
        }
    }
    stats.animate_ms += start.elapsed().as_secs_f64() * 1e3;
}

#[cfg(test)]
mod tests {
    use bevy_transform::components::GlobalTransform;
    use glam::{Quat, Vec3};
    use kinetrace_engine::EnginePlugin;

    use super::*;
    use crate::{ClipInfo, Interpolation, Property, Sampler};

    fn app_with_clip() -> (App, Entity) {
        let mut app = App::new();
        app.add_plugins((EnginePlugin, AnimationPlugin));
        app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
        app.insert_resource(AnimationLibrary::new(vec![ClipInfo {
            name: "move".into(),
            duration: 2.0,
        }]));
        let translation = Sampler::new(
            Interpolation::Linear,
            vec![0.0, 2.0],
            vec![Vec3::ZERO, Vec3::new(4.0, 0.0, 0.0)],
        )
        .unwrap();
        let node = AnimatedNode {
            tracks: vec![Track {
                clip: 0,
                property: Property::Translation(translation),
            }],
            rest: Transform::from_rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2)),
            rest_weights: Vec::new(),
        };
        let parent = app
            .world_mut()
            .spawn(Transform::from_xyz(0.0, 0.0, 10.0))
            .id();
        let child = app
            .world_mut()
            .spawn((node, Transform::IDENTITY, ChildOf(parent)))
            .id();
        (app, child)
    }

    #[test]
    fn frame_clock_drives_global_transform() {
        let (mut app, child) = app_with_clip();
        app.world_mut().resource_mut::<FrameClock>().frame = 15; // 0.5 s
        app.update();
        let global = app.world().get::<GlobalTransform>(child).unwrap();
        let expected = Vec3::new(1.0, 0.0, 10.0);
        assert!(
            global.translation().abs_diff_eq(expected, 1e-5),
            "{global:?}"
        );
        let x = global.affine().transform_vector3(Vec3::X);
        assert!(x.abs_diff_eq(Vec3::Y, 1e-6), "rest rotation kept: {x}");
        // 75 frames = 2.5 s wraps to 0.5 s.
        app.world_mut().resource_mut::<FrameClock>().frame = 75;
        app.update();
        let global = app.world().get::<GlobalTransform>(child).unwrap();
        assert!(global.translation().abs_diff_eq(expected, 1e-5));
        assert!(app.world().resource::<FrameStats>().animate_ms >= 0.0);
    }

    #[test]
    fn schedule_has_no_ambiguities() {
        use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings};
        let (mut app, _) = app_with_clip();
        app.edit_schedule(PostUpdate, |schedule| {
            schedule.set_build_settings(ScheduleBuildSettings {
                ambiguity_detection: LogLevel::Error,
                ..Default::default()
            });
        });
        app.world_mut()
            .schedule_scope(PostUpdate, |world, schedule| schedule.initialize(world))
            .expect("PostUpdate builds without ambiguities");
    }

    #[test]
    fn paused_clock_holds_the_pose() {
        let (mut app, child) = app_with_clip();
        app.world_mut().resource_mut::<FrameClock>().paused = true;
        app.update(); // the library is new: the first frame is posed
        app.world_mut().resource_mut::<FrameClock>().frame = 30;
        app.update();
        let transform = app.world().get::<Transform>(child).unwrap();
        assert_eq!(transform.translation, Vec3::ZERO, "frame 0's pose is held");
        assert_eq!(app.world().resource::<FrameStats>().animate_ms, 0.0);
    }

    #[test]
    fn unchanged_pose_is_not_a_change() {
        let (mut app, child) = app_with_clip();
        // A query for `Changed<_>` after `app.update()` sees nothing (the update's end clears
        // the trackers), so compare the component's change tick instead.
        let changed = |app: &App| {
            let ticks = app.world().entity(child).get_change_ticks::<Transform>();
            ticks.unwrap().changed
        };
        app.world_mut().resource_mut::<FrameClock>().frame = 90; // past the end: clamped
        app.update();
        let first = changed(&app);
        app.update();
        assert_eq!(
            changed(&app),
            first,
            "same pose twice must not mark Transform changed"
        );
        app.world_mut().resource_mut::<FrameClock>().frame = 15;
        app.update();
        assert_ne!(changed(&app), first, "a new pose does");
    }

    #[test]
    fn weights_tracks_sample_into_morph_weights() {
        let (mut app, child) = app_with_clip();
        let weights = Sampler::with_width(
            Interpolation::Linear,
            vec![0.0, 2.0],
            vec![0.0, 1.0, 1.0, 0.0],
            2,
        )
        .unwrap();
        let mut node = app.world().get::<AnimatedNode>(child).unwrap().clone();
        node.tracks.push(Track {
            clip: 0,
            property: Property::Weights(weights),
        });
        app.world_mut()
            .entity_mut(child)
            .insert((node, MorphWeights(vec![0.0; 2])));
        app.world_mut().resource_mut::<FrameClock>().frame = 30; // 1 s
        app.update();
        let weights = app.world().get::<MorphWeights>(child).unwrap();
        assert_eq!(weights.0, vec![0.5, 0.5]);
    }

    #[test]
    fn choosing_another_clip_restores_rest_weights() {
        let (mut app, child) = app_with_clip();
        let weights =
            Sampler::with_width(Interpolation::Step, vec![0.0], vec![1.0, 1.0], 2).unwrap();
        let mut node = app.world().get::<AnimatedNode>(child).unwrap().clone();
        node.tracks.push(Track {
            clip: 0,
            property: Property::Weights(weights),
        });
        node.rest_weights = vec![0.25, 0.0];
        app.world_mut()
            .entity_mut(child)
            .insert((node, MorphWeights(vec![0.25, 0.0])));
        app.update();
        assert_eq!(
            app.world().get::<MorphWeights>(child).unwrap().0,
            [1.0, 1.0]
        );
        let mut library = app.world_mut().resource_mut::<AnimationLibrary>();
        library.clips.push(ClipInfo {
            name: "other".into(),
            duration: 1.0,
        });
        library.select("other").unwrap();
        app.update();
        assert_eq!(
            app.world().get::<MorphWeights>(child).unwrap().0,
            [0.25, 0.0]
        );
    }

    #[test]
    fn inactive_clip_leaves_rest_pose() {
        let (mut app, child) = app_with_clip();
        let mut library = app.world_mut().resource_mut::<AnimationLibrary>();
        library.clips.push(ClipInfo {
            name: "other".into(),
            duration: 1.0,
        });
        library.select("other").unwrap();
        app.world_mut().resource_mut::<FrameClock>().frame = 15;
        app.update();
        let transform = app.world().get::<Transform>(child).unwrap();
        assert_eq!(transform.translation, Vec3::ZERO);
    }
}
