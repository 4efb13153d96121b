//! System-level tests of the frame: stage order, no ambiguities, changes visible in the very
//! frame they are made, and static frames doing no work.

mod common;

use bevy_app::{App, PostUpdate};
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{LogLevel, ScheduleBuildSettings};
use bevy_transform::components::Transform;
use common::*;
use glam::Vec3;
use kinetrace::prelude::*;

#[derive(Resource, Default)]
struct Order(Vec<&'static str>);

fn push(name: &'static str) -> impl FnMut(ResMut<Order>) {
    move |mut o: ResMut<Order>| o.0.push(name)
}

#[test]
fn stages_run_in_order_and_the_schedule_has_no_ambiguities() {
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.init_resource::<Order>();
    app.add_systems(PostUpdate, push("animate").in_set(Stage::Animate));
    app.add_systems(
        PostUpdate,
        push("update").in_set(Stage::Update).after(push_marker),
    );
    app.add_systems(PostUpdate, push_marker.in_set(Stage::Update));
    app.add_systems(PostUpdate, push("trace").in_set(Stage::Trace));
    app.add_systems(PostUpdate, push("shade").in_set(Stage::Shade));
    app.add_systems(PostUpdate, push("output").in_set(Stage::Output));
    app.edit_schedule(PostUpdate, |s| {
        s.set_build_settings(ScheduleBuildSettings {
            ambiguity_detection: LogLevel::Error,
            ..ScheduleBuildSettings::default()
        });
    });
    // Initialising reports an ambiguity as an error (a panic here).
    app.world_mut()
        .schedule_scope(PostUpdate, |w, s| s.initialize(w))
        .unwrap();
    app.update();
    let order = &app.world().resource::<Order>().0;
    assert_eq!(
        order.as_slice(),
        ["animate", "update", "trace", "shade", "output"]
    );
}

fn push_marker() {}

#[test]
fn a_moved_instance_is_seen_moved_in_the_same_frame() {
    let mut app = small_app(32);
    let e = spawn_square(&mut app, Vec3::ZERO);
    app.update();
    let first = centre_hit(&app).expect("square in front of the camera");
    assert!((first.t - 5.0).abs() < 1e-2, "t = {}", first.t);
    app.world_mut()
        .get_mut::<Transform>(e)
        .unwrap()
        .translation
        .z = 2.0;
    app.update();
    let moved = centre_hit(&app).expect("still in front");
    assert!(
        (moved.t - 3.0).abs() < 1e-2,
        "the move must show in this frame, t = {}",
        moved.t
    );
    app.world_mut()
        .get_mut::<Transform>(e)
        .unwrap()
        .translation
        .x = 10.0;
    app.update();
    assert!(
        centre_hit(&app).is_none(),
        "moved out of view in this frame"
    );
}

#[test]
fn a_despawned_instance_disappears_in_that_frame_and_a_spawned_one_appears() {
    let mut app = small_app(32);
    let near = spawn_square(&mut app, Vec3::new(0.0, 0.0, 1.0));
    spawn_square(&mut app, Vec3::ZERO);
    app.update();
    assert_eq!(centre_hit(&app).map(|h| h.entity), Some(near));
    app.world_mut().despawn(near);
    app.update();
    let h = centre_hit(&app).expect("the far square remains");
    assert!((h.t - 5.0).abs() < 1e-2, "t = {}", h.t);
    let nearer = spawn_square(&mut app, Vec3::new(0.0, 0.0, 2.0));
    app.update();
    assert_eq!(
        centre_hit(&app).map(|h| h.entity),
        Some(nearer),
        "spawned this frame, seen this frame"
    );
}

#[test]
fn static_frames_build_nothing() {
    let mut app = small_app(16);
    let mesh = square();
    app.world_mut().spawn((mesh.clone(), Transform::IDENTITY));
    app.world_mut()
        .spawn((mesh, Transform::from_xyz(0.3, 0.0, -1.0)));
    app.update();
    let s = app.world().resource::<FrameStats>();
    assert_eq!(
        (s.object_builds, s.tlas_builds),
        (1, 1),
        "two instances of one mesh share one BLAS"
    );
    app.update();
    app.update();
    let s = app.world().resource::<FrameStats>();
    assert_eq!(
        (s.object_builds, s.tlas_builds),
        (0, 0),
        "nothing moved: no BVH work"
    );
    assert!(s.hits > 0);
}

#[test]
fn the_shadow_of_a_square_falls_on_the_one_behind() {
    let mut app = small_app(64);
    // A small occluder between the light (1, 2, 5) and the big back square.
    let back = app
        .world_mut()
        .spawn((
            square(),
            TraceMaterial::default(),
            Transform::from_xyz(0.0, 0.0, -1.0).with_scale(Vec3::splat(8.0)),
        ))
        .id();
    app.world_mut().spawn((
        square(),
        TraceMaterial::default(),
        Transform::from_xyz(0.5, 1.0, 2.0).with_scale(Vec3::splat(0.5)),
    ));
    app.update();
    let r = app.world().resource::<TraceResult>();
    let lit_back = r
        .primary
        .iter()
        .zip(&r.occluded)
        .filter(|(h, o)| h.is_some_and(|h| h.entity == back) && !**o)
        .count();
    let dark_back = r
        .primary
        .iter()
        .zip(&r.occluded)
        .filter(|(h, o)| h.is_some_and(|h| h.entity == back) && **o)
        .count();
    assert!(
        lit_back > 0 && dark_back > 0,
        "lit {lit_back}, shadowed {dark_back}"
    );
    let fb = app.world().resource::<Framebuffer>();
    assert_eq!(fb.pixels.len(), 64 * 64);
}
