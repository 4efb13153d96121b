//! Skinned and morphed scenes in an `App` with `EnginePlugin` and `AnimationPlugin`: what
//! spawn puts on the primitives, poses computed by hand (SimpleSkin), and the frames on which
//! `PosedVertices` must not be written (a repeated frame, a paused clock, a static scene).

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use common::{app_with, asset, triangles_of};
use glam::Vec3;
use kinetrace_animation::{MorphTargets, Skin, SkinWeights, has_deforming};
use kinetrace_engine::{FrameClock, FrameStats, PosedVertices};
use kinetrace_gltf::{SpawnedScene, load};

fn spawn(name: &str) -> (App, SpawnedScene) {
    let scene = load(&asset(name)).unwrap_or_else(|e| panic!("{e}"));
    app_with(&scene)
}

/// The primitives whose `PosedVertices` frame `frame` writes. (A `Changed<_>` query after
/// `app.update()` sees nothing, because the update ends by clearing the trackers; the change
/// ticks tell.)
fn written_at(app: &mut App, frame: u64) -> Vec<Entity> {
    let ticks = |app: &mut App| {
        let world = app.world_mut();
        let mut q = world.query::<(Entity, Ref<PosedVertices>)>();
        let ticks: Vec<_> = q.iter(world).map(|(e, p)| (e, p.last_changed())).collect();
        ticks
    };
    let before = ticks(app);
    app.world_mut().resource_mut::<FrameClock>().frame = frame;
    app.update();
    let after = ticks(app);
    after
        .into_iter()
        .filter(|entry| !before.contains(entry))
        .map(|(e, _)| e)
        .collect()
}

fn posed(app: &App, entity: Entity) -> &PosedVertices {
    app.world().get::<PosedVertices>(entity).unwrap()
}

#[test]
fn simple_skin_bends_as_computed_by_hand() {
    let (mut app, spawned) = spawn("SimpleSkin.gltf");
    app.world_mut().resource_mut::<FrameClock>().frame = 30; // 1 s: joint 1 turned 90° about Z
    app.update();
    let triangles = triangles_of(&app, &spawned);
    let world = posed(&app, spawned.primitives[0]).positions.clone();
    assert_eq!(triangles.len(), 8);
    // Joint matrices J0 = T(0,1,0)·IBM, J1 = T(0,1,0)·Rz(90°)·IBM with IBM = T(-0.5,-1,0).
    let expected = [
        (0, Vec3::new(-0.5, 0.0, 0.0)),   // J0 only
        (4, Vec3::new(-0.25, 0.75, 0.0)), // (J0 + J1) / 2 of (0, 1, 0)
        (8, Vec3::new(-1.0, 0.5, 0.0)),   // J1 only
        (9, Vec3::new(-1.0, 1.5, 0.0)),
    ];
    for (vertex, p) in expected {
        assert!(
            world[vertex].abs_diff_eq(p, 1e-5),
            "vertex {vertex}: {}",
            world[vertex]
        );
    }
}

#[test]
fn fox_poses_each_frame_and_holds_when_paused_or_repeated() {
    let (mut app, spawned) = spawn("fox.glb");
    let fox = spawned.primitives[0];
    let world = app.world();
    assert_eq!(world.get::<Skin>(fox).unwrap().joints.len(), 24);
    assert_eq!(
        world.get::<SkinWeights>(fox).unwrap().0.vertex_count(),
        1728
    );
    let bind = posed(&app, fox).clone();
    assert_eq!(written_at(&mut app, 0), vec![fox]);
    assert_ne!(posed(&app, fox), &bind, "frame 0 is not the bind pose");
    assert_eq!(app.world().resource::<FrameStats>().posed, 1);
    for frame in 1..4 {
        assert_eq!(written_at(&mut app, frame), vec![fox], "frame {frame}");
    }
    assert!(written_at(&mut app, 3).is_empty(), "the same frame again");
    assert_eq!(app.world().resource::<FrameStats>().posed, 0);
    app.world_mut().resource_mut::<FrameClock>().paused = true;
    assert!(written_at(&mut app, 20).is_empty(), "paused");
    let stats = app.world().resource::<FrameStats>();
    assert_eq!((stats.posed, stats.animate_ms), (0, 0.0));
    assert_eq!(posed(&app, fox).positions.len(), 1728);
    assert_eq!(posed(&app, fox).normals, None, "the fox has no normals");
}

#[test]
fn robot_poses_four_skins_and_three_morphed_heads() {
    let (mut app, spawned) = spawn("robot.glb");
    let world = app.world_mut();
    let skins: Vec<Entity> = world
        .query_filtered::<Entity, With<Skin>>()
        .iter(world)
        .collect();
    let morphs = world
        .query_filtered::<(), With<MorphTargets>>()
        .iter(world)
        .count();
    assert_eq!((skins.len(), morphs, spawned.primitives.len()), (4, 3, 20));
    let joints: Vec<Vec<Entity>> = skins
        .iter()
        .map(|&e| world.get::<Skin>(e).unwrap().joints.clone())
        .collect();
    assert!(
        joints.iter().all(|j| j.len() == 43 && j == &joints[0]),
        "shared joints"
    );
    assert_eq!(
        written_at(&mut app, 0).len(),
        7,
        "all deforming primitives, once"
    );
    let moved = written_at(&mut app, 10);
    assert!(
        moved.len() >= 4 && skins.iter().all(|s| moved.contains(s)),
        "{moved:?}"
    );
    let normals = posed(&app, skins[0]).normals.as_ref().unwrap();
    assert!(normals.iter().all(|n| (n.length() - 1.0).abs() < 1e-5));
}

#[test]
fn morph_targets_pose_marbles_and_repeat_frames_write_nothing() {
    let (mut app, spawned) = spawn("marbles.glb");
    let marbles = spawned.primitives[0];
    assert_eq!(
        app.world().get::<MorphTargets>(marbles).unwrap().0.len(),
        21
    );
    assert_eq!(written_at(&mut app, 7), vec![marbles]);
    assert!(written_at(&mut app, 7).is_empty());
}

#[test]
fn static_scenes_run_no_posing() {
    for name in ["bunny.glb", "toys.glb"] {
        let (mut app, _) = spawn(name);
        for frame in 0..3 {
            assert!(written_at(&mut app, frame).is_empty());
            assert_eq!(app.world().resource::<FrameStats>().posed, 0);
        }
        let world = app.world_mut();
        assert_eq!(
            world.query::<&PosedVertices>().iter(world).count(),
            0,
            "{name}"
        );
        assert!(!world.run_system_cached(has_deforming).unwrap(), "{name}");
    }
}

#[test]
fn summary_says_skins_and_morphs_are_posed() {
    let text = load(&asset("robot.glb")).unwrap().summary().to_string();
    assert!(
        text.contains("skins:         4 (posed each frame"),
        "{text}"
    );
    assert!(text.contains("(blended each frame)"), "{text}");
}

#[test]
fn selecting_a_clip_by_name_or_index_plays_only_it() {
    use kinetrace_animation::AnimationLibrary;
    let scene = load(&asset("features.glb")).unwrap();
    let names: Vec<&str> = scene.clips.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["a", "b"]);
    let triangles_at = |choice: Option<&str>, frame| {
        let (mut app, spawned) = app_with(&scene);
        if let Some(choice) = choice {
            let mut library = app.world_mut().resource_mut::<AnimationLibrary>();
            library.select(choice).unwrap();
        }
        app.world_mut().resource_mut::<FrameClock>().frame = frame;
        app.update();
        triangles_of(&app, &spawned)
    };
    let (all, only_b, by_index) = (
        triangles_at(None, 20),
        triangles_at(Some("b"), 20),
        triangles_at(Some("1"), 20),
    );
    let rest = triangles_at(None, 0);
    assert_eq!(only_b, by_index);
    // The box (the first 12 triangles) moves in clip a only; the skinned strip in b.
    assert_eq!(only_b[..12], rest[..12], "clip a does not play");
    assert_ne!(all[..12], rest[..12]);
    assert_eq!(only_b[30..44], all[30..44], "clip b plays");
    assert_ne!(only_b[30..44], rest[30..44]);
    let mut library = scene.animation_library();
    let error = library.select("c").unwrap_err().to_string();
    assert!(error.contains("0 \"a\", 1 \"b\""), "{error}");
}
