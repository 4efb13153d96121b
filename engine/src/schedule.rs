//! The order of a frame. kinetrace's stages run in `PostUpdate`, around bevy_transform's
//! propagation as bevy_animation does: `Animate` before `TransformSystems::Propagate`, then
//! `Update → Trace → Shade → Output` after it. Plugins add systems into these sets only.

use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::TransformSystems;

use crate::scene::{Diagnostics, FrameStats, Framebuffer, RenderSettings, TraceResult};

/// The stages of a frame, in order. Propagation (bevy_transform) runs between `Animate` and
/// `Update`.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Sample clips into local transforms and weights; pose deforming vertices.
    Animate,
    /// Bring acceleration structures up to date with what changed.
    Update,
    /// Primary and shadow rays.
    Trace,
    /// Shade hits into the framebuffer.
    Shade,
    /// Hand the frame on; record stats.
    Output,
}

/// The steps of `Stage::Update`, in order: which structure each object gets, every kind's
/// plugin letting go of what it built for entities that left it, the object structures
/// (every kind's plugin builds, refits or rebuilds its own), then the top level over them and
/// its publication as the scene's accel.
///
/// Every kind releases before any kind builds: an entity moving from one kind to another
/// gets the new kind's structure in `Objects` whatever the order of the two kinds, and no
/// plugin's release can take away what another just gave it.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub enum UpdateSystems {
    /// Write each entity's [`crate::Structure`].
    Choose,
    /// Each kind drops the structures of entities whose [`crate::Structure`] is now another
    /// kind, or that lost their mesh.
    Release,
    /// Object-space structures.
    Objects,
    /// The top level, and `SceneAccel`.
    TopLevel,
}

/// One kind's object structures inside [`UpdateSystems::Objects`]: the kinds run one after
/// the other in [`crate::AccelKind`]'s order (they all count into `FrameStats`, so that its
/// per-object rows come in a fixed order).
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub struct ObjectsOf(pub crate::accel::AccelKind);

/// The engine's own bookkeeping around the stages.
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub enum EngineSystems {
    /// Starts the frame's clock and clears its stats, before `Stage::Animate`.
    BeginFrame,
    /// Closes the `update` interval, between `Stage::Update` and `Stage::Trace`.
    EndUpdate,
}

/// Where animation time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClockSource {
    /// Bevy's `Time` when the app has one (a game: clips play at their real speed, whatever
    /// the frame rate), fixed steps otherwise.
    #[default]
    Auto,
    /// `t = frame / fps`: one step per update, whatever the wall time (the protocol's, for
    /// `render` and `bench`, and for hosts that drive frames themselves).
    Fixed,
    /// Bevy's `Time`: the sum of its frame deltas, less the paused ones (fixed steps when the
    /// app has no `Time`).
    Time,
}

/// The animation clock.
///
/// With fixed steps frame `f` samples every clip at `t = f / fps` seconds: a host that drives
/// frames itself sets [`FrameClock::frame`] before `app.update()`; left alone, the clock
/// advances by one frame after each update. Following Bevy's `Time` ([`ClockSource`]), `t`
/// is the real time played so far and `frame` only counts updates.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct FrameClock {
    /// The frame being computed.
    pub frame: u64,
    /// Frames per second of animation time (the protocol's 30), for fixed steps.
    pub fps: f64,
    /// Advance `frame` by one at the end of each update.
    pub auto_advance: bool,
    /// Hold animation time still (a paused clip causes no animation work).
    pub paused: bool,
    /// Where `t` comes from.
    pub source: ClockSource,
    /// Seconds played under Bevy's `Time`, when this frame follows it.
    played: Option<f64>,
}

impl Default for FrameClock {
    fn default() -> Self {
        Self {
            frame: 0,
            fps: 30.0,
            auto_advance: true,
            paused: false,
            source: ClockSource::Auto,
            played: None,
        }
    }
}

impl FrameClock {
    /// A clock of fixed steps at `fps` (the protocol's clock at 30).
    pub fn fixed(fps: f64) -> Self {
        Self {
            fps,
            source: ClockSource::Fixed,
            ..Self::default()
        }
    }

    /// Animation time of the current frame, in seconds.
    pub fn seconds(&self) -> f64 {
        self.played.unwrap_or(self.frame as f64 / self.fps)
    }

    /// True when this frame's time follows Bevy's `Time`.
    pub fn follows_time(&self) -> bool {
        self.played.is_some()
    }

    /// Moves the clock to this frame's time: with `time` (Bevy's, when the app has one) and
    /// a source that follows it, by its last delta unless paused; otherwise back to fixed
    /// steps (a clock switched to `Fixed` forgets the time it had played).
    fn tick(&mut self, time: Option<&bevy_time::Time>) {
        let follow = match self.source {
            ClockSource::Fixed => None,
            ClockSource::Auto | ClockSource::Time => time,
        };
        self.played = follow.map(|t| {
            let played = self.played.unwrap_or(0.0);
            if self.paused {
                played
            } else {
                played + t.delta_secs_f64()
            }
        });
    }
}

/// When the current frame started, for `FrameStats::update_ms`.
#[derive(Resource, Debug, Clone, Copy)]
struct FrameStart(Instant);

/// Present while kinetrace runs transform propagation itself, the app having no
/// `TransformPlugin` of its own (see [`EnginePlugin`]).
#[derive(Resource, Debug, Default)]
pub struct OwnPropagation;

/// The ordered stage sets, the engine's resources, and transform propagation when the app
/// has none.
///
/// A Bevy game already has bevy_transform's `TransformPlugin` (in Bevy's `DefaultPlugins`),
/// added before or after kinetrace's plugins; a host with its own loop may have nothing. So
/// the engine never adds `TransformPlugin` (a second one panics): when the app has none at
/// build time, the engine schedules bevy_transform's own propagation systems in
/// `TransformSystems::Propagate`, as bevy_transform documents for third-party plugins, and
/// stops running them at [`Plugin::finish`] if a `TransformPlugin` was added after it.
pub struct EnginePlugin;

impl Plugin for EnginePlugin {
    fn build(&self, app: &mut App) {
        if !app.is_plugin_added::<bevy_transform::TransformPlugin>() {
            add_own_propagation(app);
        }
        app.init_resource::<FrameClock>()
            .init_resource::<FrameStats>()
            .init_resource::<RenderSettings>()
            .init_resource::<TraceResult>()
            .init_resource::<Framebuffer>()
            .init_resource::<Diagnostics>()
            .init_resource::<crate::accel::SceneAccel>()
            .init_resource::<crate::accel::AccelSettings>()
            .insert_resource(FrameStart(Instant::now()))
            .configure_sets(
                PostUpdate,
                (EngineSystems::BeginFrame, Stage::Animate)
                    .chain()
                    .before(TransformSystems::Propagate),
            )
            .configure_sets(
                PostUpdate,
                (
                    Stage::Update,
                    EngineSystems::EndUpdate,
                    Stage::Trace,
                    Stage::Shade,
                    Stage::Output,
                )
                    .chain()
                    .after(TransformSystems::Propagate),
            )
            .configure_sets(
                PostUpdate,
                (
                    UpdateSystems::Choose,
                    UpdateSystems::Release,
                    UpdateSystems::Objects,
                    UpdateSystems::TopLevel,
                )
                    .chain()
                    .in_set(Stage::Update),
            )
            .configure_sets(
                PostUpdate,
                (
                    ObjectsOf(crate::accel::AccelKind::Bvh),
                    ObjectsOf(crate::accel::AccelKind::Grid),
                    ObjectsOf(crate::accel::AccelKind::KdTree),
                )
                    .chain()
                    .in_set(UpdateSystems::Objects),
            )
            .add_systems(PostUpdate, begin_frame.in_set(EngineSystems::BeginFrame))
            .add_systems(
                PostUpdate,
                crate::material::update_alpha_masks.in_set(UpdateSystems::Choose),
            )
            .add_systems(PostUpdate, end_update.in_set(EngineSystems::EndUpdate))
            .add_systems(Last, advance_clock);
    }

    fn finish(&self, app: &mut App) {
        if app.is_plugin_added::<bevy_transform::TransformPlugin>() {
            app.world_mut().remove_resource::<OwnPropagation>();
        }
    }
}

/// bevy_transform's propagation, in its own set, while [`OwnPropagation`] is present.
fn add_own_propagation(app: &mut App) {
    use bevy_transform::systems::{
        StaticTransformOptimizations, mark_dirty_trees, propagate_parent_transforms,
        sync_simple_transforms,
    };
    let propagate = || {
        (
            mark_dirty_trees,
            propagate_parent_transforms,
            sync_simple_transforms,
        )
            .chain()
            .in_set(TransformSystems::Propagate)
            .run_if(resource_exists::<OwnPropagation>)
    };
    app.init_resource::<OwnPropagation>()
        .init_resource::<StaticTransformOptimizations>()
        .add_systems(PostStartup, propagate())
        .add_systems(PostUpdate, propagate());
}

fn begin_frame(
    mut start: ResMut<FrameStart>,
    mut stats: ResMut<FrameStats>,
    mut clock: ResMut<FrameClock>,
    time: Option<Res<bevy_time::Time>>,
) {
    start.0 = Instant::now();
    clock.tick(time.as_deref());
    *stats = FrameStats {
        frame: clock.frame,
        ..FrameStats::default()
    };
}

fn end_update(start: Res<FrameStart>, mut stats: ResMut<FrameStats>) {
    stats.update_ms = start.0.elapsed().as_secs_f64() * 1e3;
}

fn advance_clock(mut clock: ResMut<FrameClock>) {
    if clock.auto_advance {
        clock.frame += 1;
    }
}
