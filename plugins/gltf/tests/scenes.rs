//! The project's scenes in `assets/` load to the counts `shared/bench/scenes/README.md` and
//! `shared/assets/SOURCES.md` give, and spawn with shared meshes, a camera and a light.

mod common;

use std::collections::HashSet;

use common::{app_with, asset};
use kinetrace_engine::{Diagnostics, TraceCamera, TraceLight, TraceMesh};
use kinetrace_gltf::{SceneSummary, load};

fn summary(name: &str) -> SceneSummary {
    load(&asset(name))
        .unwrap_or_else(|e| panic!("{e}"))
        .summary()
}

#[test]
fn bunny_counts() {
    let s = summary("bunny.glb");
    assert_eq!((s.unique_triangles, s.drawn_triangles), (28_578, 28_578));
    assert!(s.clips.is_empty());
    assert_eq!((s.skins, s.morph_targets), (0, 0));
    assert_eq!(s.camera.as_ref().map(|c| c.0.as_str()), Some("camera"));
    assert_eq!(s.lights.first().map(|l| l.0.as_str()), Some("light"));
}

#[test]
fn toys_counts() {
    let s = summary("toys.glb");
    assert_eq!((s.unique_triangles, s.drawn_triangles), (66_594, 399_554));
    // 30 toys of 5 meshes and the table they stand on.
    assert_eq!((s.meshes, s.instances), (6, 31));
    assert_eq!(s.clips.len(), 1);
    assert_eq!(s.clips[0].duration, 4.0);
    let text = s.to_string();
    assert!(text.contains("66,594 unique, 399,554 drawn"), "{text}");
}

#[test]
fn fox_counts() {
    let s = summary("fox.glb");
    assert_eq!((s.unique_triangles, s.drawn_triangles), (578, 578));
    assert_eq!(s.skins, 1);
    assert_eq!(
        s.clips.iter().map(|c| c.name.as_str()).collect::<Vec<_>>(),
        ["Walk"]
    );
    assert!(
        s.to_string()
            .contains("skins:         1 (posed each frame: linear blend skinning)")
    );
}

#[test]
fn simple_skin_counts() {
    let scene = load(&asset("SimpleSkin.gltf")).unwrap();
    let s = scene.summary();
    assert_eq!((s.unique_triangles, s.skins, s.clips.len()), (8, 1, 1));
    assert!(s.camera.is_none() && s.lights.is_empty());
    assert!(scene.meshes[0][0].is_skinned());
}

#[test]
fn toys_instances_share_their_meshes() {
    let scene = load(&asset("toys.glb")).unwrap();
    let (app, spawned) = app_with(&scene);
    let keys: Vec<usize> = spawned
        .primitives
        .iter()
        .map(|&e| app.world().get::<TraceMesh>(e).unwrap().key())
        .collect();
    let distinct: HashSet<usize> = keys.iter().copied().collect();
    assert_eq!((keys.len(), distinct.len()), (31, 6));
}

#[test]
fn toys_spawns_its_camera_and_light_without_warnings() {
    let scene = load(&asset("toys.glb")).unwrap();
    let (mut app, spawned) = app_with(&scene);
    app.update();
    let world = app.world();
    assert!(!spawned.default_camera && !spawned.headlight);
    let camera = world.get::<TraceCamera>(spawned.camera).unwrap();
    assert!((camera.yfov - std::f32::consts::FRAC_PI_4).abs() < 1e-6);
    assert!(
        world
            .get::<TraceLight>(spawned.lights[0])
            .unwrap()
            .intensity
            > 0.0
    );
    assert!(world.resource::<Diagnostics>().warnings.is_empty());
    assert_eq!(spawned.nodes.iter().flatten().count(), scene.nodes.len());
}

/// The camera's exposure shows the scene's centre as irradiance 1 is shown: for toys' one
/// white point light, 1 / (candela / squared distance to the centre of the bounds).
#[test]
fn the_camera_is_exposed_for_the_lights_at_the_scene_centre() {
    let scene = load(&asset("toys.glb")).unwrap();
    let (mut app, spawned) = app_with(&scene);
    app.update();
    let world = app.world();
    let light_at = world
        .get::<bevy_transform::components::GlobalTransform>(spawned.lights[0])
        .unwrap()
        .translation();
    let light = world.get::<TraceLight>(spawned.lights[0]).unwrap();
    let e = light.intensity / light_at.distance_squared(scene.bounds.center());
    let exposure = world.get::<TraceCamera>(spawned.camera).unwrap().exposure;
    assert!((exposure * e - 1.0).abs() < 1e-5, "{exposure} vs 1 / {e}");
}
