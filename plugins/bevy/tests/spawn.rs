//! A glTF file spawned as Bevy components and assets (`spawn_as_bevy`) and traced through the
//! bridge gives the frames the same file gives through kinetrace's own components, frame by
//! frame, pixel by pixel: the rigid toys, the fox as a Bevy `SkinnedMesh` posed by kinetrace's
//! skinning, the robot's skins and morphing heads, explode's and marbles' morph targets on
//! Bevy meshes morphed by kinetrace (their weights driven by kinetrace's clips).

use std::collections::HashMap;

mod common;

use bevy_app::App;
use bevy_camera::Camera3d;
use bevy_ecs::prelude::*;
use bevy_light::PointLight;
use bevy_mesh::Mesh3d;
use bevy_mesh::skinning::SkinnedMesh;
use kinetrace::prelude::*;
use kinetrace_bevy::{FromMorphTargets, spawn_as_bevy};

/// The app and, per mesh entity, its primitive's index in the scene.
fn native(scene: &str) -> (App, HashMap<Entity, usize>) {
    let loaded = kinetrace::gltf::load(&common::asset(scene)).unwrap();
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.insert_resource(common::settings());
    let spawned = loaded.spawn(app.world_mut());
    (app, common::primitive_index(&spawned))
}

fn bridged(scene: &str) -> (App, HashMap<Entity, usize>) {
    let loaded = kinetrace::gltf::load(&common::asset(scene)).unwrap();
    let mut app = common::headless(common::settings(), |_| {});
    let spawned = spawn_as_bevy(&loaded, app.world_mut());
    (app, common::primitive_index(&spawned))
}

fn frame(app: &mut App, f: u64) -> TraceResult {
    let mut clock = app.world_mut().resource_mut::<FrameClock>();
    clock.source = ClockSource::Fixed;
    clock.frame = f;
    app.update();
    app.world().resource::<TraceResult>().clone()
}

/// `skinned`: Bevy `SkinnedMesh`es expected; `morphed`: Bevy meshes with morph targets.
fn same_frames(scene: &str, frames: &[u64], skinned: bool, morphed: bool) {
    let (mut a, ia) = native(scene);
    let (mut b, ib) = bridged(scene);
    {
        let world = b.world_mut();
        let meshes = world.query::<&Mesh3d>().iter(world).count();
        assert!(meshes > 0, "{scene}: no Mesh3d");
        let own = world
            .query_filtered::<(), (With<TraceMesh>, Without<Mesh3d>)>()
            .iter(world)
            .count();
        assert_eq!(own, 0, "{scene}: {own} meshes left as kinetrace's");
        let skins = world.query::<&SkinnedMesh>().iter(world).count();
        assert_eq!(skins > 0, skinned, "{scene}: {skins} SkinnedMesh");
        assert_eq!(world.query::<&Camera3d>().iter(world).count(), 1, "{scene}");
        assert_eq!(
            world.query::<&PointLight>().iter(world).count(),
            1,
            "{scene}"
        );
    }
    for &f in frames {
        let (want, got) = (frame(&mut a, f), frame(&mut b, f));
        let world = b.world_mut();
        let morphs = world
            .query_filtered::<(), (With<Mesh3d>, With<FromMorphTargets>)>()
            .iter(world)
            .count();
        assert_eq!(morphs > 0, morphed, "{scene}: {morphs} morphing Mesh3d");
        let hits = common::same_hits(
            &format!("{scene} frame {f}"),
            &want,
            &got,
            1e-5,
            |h| (ia[&h.entity], h.prim),
            |h| (ib[&h.entity], h.prim),
        );
        assert!(hits > 0, "{scene} frame {f}");
        assert_eq!(want.occluded, got.occluded, "{scene} frame {f}");
        let (wf, gf) = (
            a.world().resource::<Framebuffer>().pixels.clone(),
            b.world().resource::<Framebuffer>().pixels.clone(),
        );
        let off = wf
            .iter()
            .zip(&gf)
            .filter(|(p, q)| p.iter().zip(q.iter()).any(|(u, v)| u.abs_diff(*v) > 1))
            .count();
        assert_eq!(off, 0, "{scene} frame {f}: {off} pixels shaded differently");
    }
}

#[test]
fn toys_spawned_as_bevy_assets_trace_as_kinetrace_components_do() {
    same_frames("toys.glb", &[0, 17, 45], false, false);
}

#[test]
fn the_fox_as_a_bevy_skinned_mesh_traces_the_same() {
    same_frames("fox.glb", &[0, 9, 20], true, false);
}

#[test]
fn the_robot_with_bevy_skins_and_morph_targets_traces_the_same() {
    same_frames("robot.glb", &[0, 25, 70], true, true);
}

#[test]
fn morph_targets_on_bevy_meshes_trace_the_same() {
    same_frames("explode.glb", &[0, 8, 21, 40], false, true);
    same_frames("marbles.glb", &[0, 13, 37], false, true);
}
