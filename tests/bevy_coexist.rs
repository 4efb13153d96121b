//! kinetrace beside Bevy's own plugins: bevy_transform's `TransformPlugin` (and bevy_time's
//! `TimePlugin`, whose clock kinetrace follows) added before or after kinetrace's plugins, or
//! not at all; each way the frame is traced from propagated transforms, with one propagation.

mod common;

use std::time::Duration;

use bevy_app::{App, PluginsState};
use bevy_ecs::prelude::*;
use bevy_time::{TimePlugin, TimeUpdateStrategy};
use bevy_transform::TransformPlugin;
use bevy_transform::components::Transform;
use kinetrace::prelude::*;

/// A camera at z = 5 looking down -Z, a light, a square moved to `x` by a parent (so only a
/// propagated `GlobalTransform` puts it there).
fn populate(app: &mut App, x: f32) -> Entity {
    app.insert_resource(RenderSettings {
        width: 16,
        height: 16,
        tile: 4,
        ..RenderSettings::default()
    });
    let world = app.world_mut();
    world.spawn((
        TraceCamera {
            yfov: 0.9,
            ..TraceCamera::default()
        },
        Transform::from_xyz(0.0, 0.0, 5.0),
    ));
    world.spawn((TraceLight::default(), Transform::from_xyz(1.0, 2.0, 5.0)));
    let parent = world.spawn(Transform::from_xyz(x, 0.0, 0.0)).id();
    world
        .spawn((
            common::square(),
            TraceMaterial::default(),
            Transform::from_xyz(0.0, 0.0, -1.0),
            ChildOf(parent),
        ))
        .id()
}

/// Finishes the app as Bevy's runner does before its first update.
fn finish(app: &mut App) {
    while app.plugins_state() == PluginsState::Adding {}
    app.finish();
    app.cleanup();
}

fn check_frame(app: &mut App, square: Entity, what: &str) {
    app.update();
    let hit = common::centre_hit(app).unwrap_or_else(|| panic!("{what}: centre not hit"));
    assert_eq!(hit.entity, square, "{what}");
    // The centre pixel's ray is half a pixel off the axis.
    assert!((hit.t - 6.0).abs() < 0.02, "{what}: t {}", hit.t);
    // Moving the parent moves the square off the centre in that frame.
    let world = app.world_mut();
    let parent = world.get::<ChildOf>(square).unwrap().parent();
    world.get_mut::<Transform>(parent).unwrap().translation.x = 3.0;
    app.update();
    assert!(
        common::centre_hit(app).is_none(),
        "{what}: moved square still hit"
    );
}

#[test]
fn bevy_transform_plugin_before_kinetrace() {
    let mut app = App::new();
    app.add_plugins((TransformPlugin, TimePlugin));
    app.add_plugins(kinetrace::KinetracePlugins);
    finish(&mut app);
    assert!(app.world().get_resource::<OwnPropagation>().is_none());
    let square = populate(&mut app, 0.0);
    check_frame(&mut app, square, "bevy first");
}

#[test]
fn bevy_transform_plugin_after_kinetrace() {
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.add_plugins((TransformPlugin, TimePlugin));
    finish(&mut app);
    assert!(
        app.world().get_resource::<OwnPropagation>().is_none(),
        "Bevy's propagation runs, kinetrace's does not"
    );
    let square = populate(&mut app, 0.0);
    check_frame(&mut app, square, "kinetrace first");
}

#[test]
fn a_host_without_bevy_plugins_gets_propagation_without_finishing_the_app() {
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    assert!(app.world().get_resource::<OwnPropagation>().is_some());
    let square = populate(&mut app, 0.0);
    check_frame(&mut app, square, "no Bevy plugin, no finish");
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    finish(&mut app);
    assert!(app.world().get_resource::<OwnPropagation>().is_some());
    let square = populate(&mut app, 0.0);
    check_frame(&mut app, square, "no Bevy plugin, finished");
}

/// A game at 144 Hz plays a clip at its real speed: animation time is the sum of Bevy's
/// frame deltas, and the frame traced is the one a fixed clock gives at that time.
#[test]
fn animation_time_follows_bevy_time_in_a_game_and_fixed_steps_otherwise() {
    let settings = RenderSettings {
        width: 24,
        height: 24,
        tile: 8,
        ..RenderSettings::default()
    };
    let path = common::asset("fox.glb");
    let mut game =
        kinetrace::scene_app(&path, settings.clone(), kinetrace::Stages::TraceOnly).unwrap();
    game.app.add_plugins(TimePlugin);
    let step = Duration::from_nanos(1_000_000_000 / 144);
    game.app
        .insert_resource(TimeUpdateStrategy::ManualDuration(step));
    finish(&mut game.app);
    for _ in 0..100 {
        game.app.update();
    }
    let clock = game.app.world().resource::<FrameClock>().clone();
    assert!(clock.follows_time());
    let played = game
        .app
        .world()
        .resource::<bevy_time::Time>()
        .elapsed_secs_f64();
    assert!(
        (clock.seconds() - played).abs() < 1e-9,
        "{} vs {played}",
        clock.seconds()
    );
    assert!(played > 0.6, "100 frames at 144 Hz: {played} s");
    // The same time on the protocol's fixed clock, at a frame rate that lands on it.
    let mut fixed = kinetrace::scene_app(&path, settings, kinetrace::Stages::TraceOnly).unwrap();
    let mut at_played = FrameClock::fixed(1.0 / played);
    at_played.frame = 1;
    *fixed.app.world_mut().resource_mut::<FrameClock>() = at_played;
    fixed.app.update();
    assert!(!fixed.app.world().resource::<FrameClock>().follows_time());
    let (want, got) = (
        fixed.app.world().resource::<TraceResult>(),
        game.app.world().resource::<TraceResult>(),
    );
    let hits = common::agree("fox at the game's time", want, got, 1);
    assert!(hits > 0);
    // Paused: time stands still.
    game.app.world_mut().resource_mut::<FrameClock>().paused = true;
    game.app.update();
    let held = game.app.world().resource::<FrameClock>().seconds();
    assert_eq!(held, clock.seconds());
}

/// A clock that followed Bevy's `Time` and is switched to fixed steps takes `frame / fps`
/// from that frame on.
#[test]
fn a_clock_switched_to_fixed_steps_forgets_the_time_it_played() {
    let mut app = App::new();
    app.add_plugins((TimePlugin, kinetrace::KinetracePlugins));
    app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_millis(7)));
    finish(&mut app);
    for _ in 0..5 {
        app.update();
    }
    assert!(app.world().resource::<FrameClock>().follows_time());
    let mut clock = app.world_mut().resource_mut::<FrameClock>();
    clock.source = ClockSource::Fixed;
    clock.auto_advance = false;
    clock.frame = 12;
    app.update();
    let clock = app.world().resource::<FrameClock>();
    assert!(!clock.follows_time());
    assert_eq!(clock.seconds(), 12.0 / 30.0);
}
