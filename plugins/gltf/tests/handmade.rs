//! The hand-made glTF (`common::handmade`): what it loads to, how it animates, and one test
//! per error it can be broken into.

mod common;

use std::sync::Arc;

use bevy_transform::components::{GlobalTransform, Transform};
use common::app_with;
use common::handmade::{self, SPIN_TANGENT, with};
use glam::{Quat, Vec3, Vec4};
use kinetrace_animation::{AnimatedNode, Interpolation, Property};
use kinetrace_engine::{
    Diagnostics, FrameClock, Headlight, TraceCamera, TraceLight, TraceMaterial,
};
use kinetrace_gltf::{GltfError, GltfScene, load};
use serde_json::json;

fn load_json(json: &serde_json::Value) -> Result<GltfScene, GltfError> {
    let dir = tempfile::tempdir().unwrap();
    load(&handmade::write(dir.path(), json, &handmade::bin()))
}

fn good() -> GltfScene {
    load_json(&handmade::json("handmade.bin")).expect("the hand-made file loads")
}

#[test]
fn nodes_meshes_and_matrix() {
    let scene = good();
    assert_eq!(scene.roots, vec![0, 3]);
    let frame = &scene.nodes[0];
    assert!(frame.has_matrix);
    assert_eq!(frame.transform.translation, Vec3::new(1.0, 2.0, 3.0));
    assert!(frame.transform.scale.abs_diff_eq(Vec3::splat(2.0), 1e-6));
    assert!(frame.transform.rotation.abs_diff_eq(Quat::IDENTITY, 1e-6));
    assert_eq!(scene.meshes[0][0].mesh.indices, vec![[0, 1, 2]]);
    assert_eq!(
        scene.meshes[1][0].mesh.indices,
        vec![[0, 1, 2], [3, 4, 5]],
        "non-indexed: 0..n"
    );
    assert_eq!(
        scene.meshes[1][0].material,
        TraceMaterial::color(Vec4::new(0.5, 0.25, 1.0, 1.0))
    );
    assert_eq!(scene.meshes[0][0].material, TraceMaterial::default());
    let order: Vec<usize> = scene.depth_first().into_iter().map(|(n, _)| n).collect();
    assert_eq!(order, vec![0, 1, 2, 3]);
    let s = scene.summary();
    assert_eq!((s.meshes, s.primitives, s.instances), (2, 2, 3));
    assert_eq!((s.unique_triangles, s.drawn_triangles), (3, 4));
    assert_eq!(s.clips.len(), 1);
    assert_eq!(
        (s.clips[0].name.as_str(), s.clips[0].duration),
        ("moves", 2.0)
    );
    assert!(s.camera.is_none() && s.lights.is_empty());
    let text = s.to_string();
    assert!(
        text.contains("handmade.gltf") && text.contains("3 unique, 4 drawn"),
        "{text}"
    );
}

#[test]
fn samplers_keep_their_interpolation() {
    let scene = good();
    let [stepper, spinner] = [&scene.nodes[1], &scene.nodes[2]];
    match &stepper.tracks[..] {
        [track] => match &track.property {
            Property::Translation(s) => assert_eq!(s.interpolation(), Interpolation::Step),
            other => panic!("{other:?}"),
        },
        other => panic!("{other:?}"),
    }
    match &spinner.tracks[..] {
        [track] => match &track.property {
            Property::Rotation(s) => assert_eq!(s.interpolation(), Interpolation::CubicSpline),
            other => panic!("{other:?}"),
        },
        other => panic!("{other:?}"),
    }
    assert!(scene.nodes[0].tracks.is_empty() && scene.nodes[3].tracks.is_empty());
}

/// The spinner's rotation at t = 1 s (u = 0.5 of a 2 s interval), by hand: Hermite basis
/// h00 = h01 = 0.5, h10 = 0.125, h11 = -0.125, tangents times dt = 2.
fn spinner_at_one_second() -> Quat {
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let q = 0.5 * Vec4::new(0.0, 0.0, 0.0, 1.0)
        + 0.125 * 2.0 * Vec4::new(0.0, 0.0, SPIN_TANGENT, 0.0)
        + 0.5 * Vec4::new(0.0, 0.0, s, s);
    Quat::from_vec4(q.normalize())
}

#[test]
fn spawned_scene_animates() {
    let scene = good();
    let (mut app, spawned) = app_with(&scene);
    let [frame, stepper, spinner, _] = [0, 1, 2, 3].map(|n| spawned.nodes[n].unwrap());
    assert!(app.world().get::<AnimatedNode>(stepper).is_some());
    assert!(app.world().get::<AnimatedNode>(frame).is_none());
    app.world_mut().resource_mut::<FrameClock>().frame = 30; // 1 s
    app.update();
    let world = app.world();
    let step = world.get::<Transform>(stepper).unwrap().translation;
    assert_eq!(step, Vec3::new(0.0, 1.0, 0.0), "STEP at its second key");
    let spin = world.get::<Transform>(spinner).unwrap();
    assert!(
        spin.rotation.abs_diff_eq(spinner_at_one_second(), 1e-6),
        "{spin:?}"
    );
    assert_eq!(
        spin.translation,
        Vec3::new(5.0, 0.0, 0.0),
        "rest translation kept"
    );
    let global = world.get::<GlobalTransform>(stepper).unwrap().translation();
    assert!(
        global.abs_diff_eq(Vec3::new(1.0, 4.0, 3.0), 1e-6),
        "matrix parent: {global}"
    );
    // 2.5 s wraps to 0.5 s at the clip's 2 s end: STEP holds its first key.
    app.world_mut().resource_mut::<FrameClock>().frame = 75;
    app.update();
    let step = app.world().get::<Transform>(stepper).unwrap().translation;
    assert_eq!(step, Vec3::ZERO);
}

#[test]
fn instances_share_one_mesh() {
    let scene = good();
    let (app, spawned) = app_with(&scene);
    let meshes: Vec<_> = spawned
        .primitives
        .iter()
        .map(|&e| {
            app.world()
                .get::<kinetrace_engine::TraceMesh>(e)
                .unwrap()
                .0
                .clone()
        })
        .collect();
    assert_eq!(meshes.len(), 3);
    assert!(
        Arc::ptr_eq(&meshes[0], &meshes[2]),
        "nodes 1 and 3 draw the same Arc"
    );
    assert!(!Arc::ptr_eq(&meshes[0], &meshes[1]));
}

#[test]
fn missing_camera_and_light_are_made_up_with_warnings() {
    let scene = good();
    let (mut app, spawned) = app_with(&scene);
    assert!(spawned.default_camera && spawned.headlight);
    app.update();
    let world = app.world();
    let camera = world.get::<TraceCamera>(spawned.camera).unwrap();
    assert_eq!(camera.yfov, 0.8);
    let at = world
        .get::<GlobalTransform>(spawned.camera)
        .unwrap()
        .translation();
    let (center, radius) = (scene.bounds.center(), 0.5 * scene.bounds.diagonal());
    assert!(
        (at - center).normalize().abs_diff_eq(Vec3::Z, 1e-6),
        "on the +Z side: {at}"
    );
    let distance = at.distance(center);
    assert!(
        (distance * 0.4f32.sin() - radius).abs() < 1e-4,
        "the sphere fills yfov"
    );
    assert!(world.get::<TraceLight>(spawned.lights[0]).is_some());
    assert!(world.get::<Headlight>(spawned.lights[0]).is_some());
    let light_at = world
        .get::<GlobalTransform>(spawned.lights[0])
        .unwrap()
        .translation();
    assert!(
        light_at.abs_diff_eq(at, 1e-5),
        "the headlight sits at the camera"
    );
    let warnings = &world.resource::<Diagnostics>().warnings;
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(
        warnings.iter().all(|w| w.contains("handmade.gltf")),
        "{warnings:?}"
    );
    assert!(
        warnings[0].contains("camera") && warnings[1].contains("light"),
        "{warnings:?}"
    );
}

#[test]
fn lines_are_refused() {
    let json = with(
        handmade::json("handmade.bin"),
        "/meshes/1/primitives/0/mode",
        json!(1),
    );
    let err = load_json(&json).unwrap_err();
    assert!(
        matches!(
            err,
            GltfError::NotTriangles {
                mesh: 1,
                primitive: 0,
                mode: 1,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("handmade.gltf"), "{err}");
}

#[test]
fn strips_and_fans_are_drawn() {
    for mode in [5, 6] {
        let json = with(
            handmade::json("handmade.bin"),
            "/meshes/1/primitives/0/mode",
            json!(mode),
        );
        let scene = load_json(&json).unwrap();
        assert_eq!(scene.meshes[1][0].mesh.indices.len(), 4, "mode {mode}");
    }
}

#[test]
fn indices_out_of_range_are_refused() {
    let mut bin = handmade::bin();
    bin[40..42].copy_from_slice(&7u16.to_le_bytes());
    let dir = tempfile::tempdir().unwrap();
    let err = load(&handmade::write(
        dir.path(),
        &handmade::json("handmade.bin"),
        &bin,
    ))
    .unwrap_err();
    assert!(
        matches!(
            err,
            GltfError::IndexOutOfRange {
                mesh: 0,
                primitive: 0,
                index: 7,
                vertex_count: 3,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn non_finite_positions_are_refused() {
    let mut bin = handmade::bin();
    bin[44 + 16..44 + 20].copy_from_slice(&f32::NAN.to_le_bytes()); // vertex 1, y
    let dir = tempfile::tempdir().unwrap();
    let err = load(&handmade::write(
        dir.path(),
        &handmade::json("handmade.bin"),
        &bin,
    ))
    .unwrap_err();
    assert!(
        matches!(
            err,
            GltfError::NonFinitePosition {
                mesh: 1,
                primitive: 0,
                vertex: 1,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn missing_positions_are_refused() {
    let json = with(
        handmade::json("handmade.bin"),
        "/meshes/1/primitives/0/attributes",
        json!({}),
    );
    let err = load_json(&json).unwrap_err();
    assert!(
        matches!(
            err,
            GltfError::MissingPositions {
                mesh: 1,
                primitive: 0,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_missing_buffer_file_is_named() {
    let err = load_json(&handmade::json("elsewhere.bin")).unwrap_err();
    assert!(matches!(err, GltfError::Buffer { buffer: 0, .. }), "{err}");
    assert!(err.to_string().contains("handmade.gltf"), "{err}");
}

#[test]
fn accessors_past_their_view_are_refused() {
    let json = with(
        handmade::json("handmade.bin"),
        "/accessors/2/count",
        json!(7),
    );
    let err = load_json(&json).unwrap_err();
    assert!(
        matches!(err, GltfError::Accessor { accessor: 2, .. }),
        "{err}"
    );
    let json = with(
        handmade::json("handmade.bin"),
        "/accessors/2/count",
        json!(0),
    );
    assert!(matches!(
        load_json(&json),
        Err(GltfError::Accessor { accessor: 2, .. })
    ));
    let json = with(
        handmade::json("handmade.bin"),
        "/bufferViews/2/byteStride",
        json!(4),
    );
    assert!(matches!(
        load_json(&json),
        Err(GltfError::Accessor { accessor: 2, .. })
    ));
}

#[test]
fn accessors_of_the_wrong_type_are_refused() {
    // Rotations as unsigned ints, indices as floats: the gltf crate would hit `unreachable!`.
    let json = with(
        handmade::json("handmade.bin"),
        "/accessors/6/componentType",
        json!(5125),
    );
    assert!(matches!(
        load_json(&json),
        Err(GltfError::Accessor { accessor: 6, .. })
    ));
    let json = with(
        handmade::json("handmade.bin"),
        "/accessors/1/componentType",
        json!(5126),
    );
    assert!(load_json(&json).is_err());
    let json = with(
        handmade::json("handmade.bin"),
        "/accessors/0/type",
        json!("VEC2"),
    );
    assert!(matches!(
        load_json(&json),
        Err(GltfError::Accessor { accessor: 0, .. })
    ));
}

#[test]
fn unsorted_key_times_are_refused() {
    let mut bin = handmade::bin();
    bin[116 + 4..116 + 8].copy_from_slice(&5.0f32.to_le_bytes()); // times 0, 5, 2
    let dir = tempfile::tempdir().unwrap();
    let err = load(&handmade::write(
        dir.path(),
        &handmade::json("handmade.bin"),
        &bin,
    ))
    .unwrap_err();
    assert!(
        matches!(
            err,
            GltfError::Animation {
                animation: 0,
                channel: 0,
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn broken_hierarchies_are_refused() {
    let cycle = with(
        handmade::json("handmade.bin"),
        "/nodes/1/children",
        json!([0]),
    );
    let err = load_json(&cycle).unwrap_err();
    assert!(matches!(err, GltfError::Hierarchy { .. }), "{err}");
    let two_parents = with(
        handmade::json("handmade.bin"),
        "/nodes/3/children",
        json!([1]),
    );
    assert!(matches!(
        load_json(&two_parents),
        Err(GltfError::Hierarchy { node: 1, .. })
    ));
    let self_child = with(
        handmade::json("handmade.bin"),
        "/nodes/3/children",
        json!([3]),
    );
    assert!(matches!(
        load_json(&self_child),
        Err(GltfError::Hierarchy { node: 3, .. })
    ));
    let dangling = with(
        handmade::json("handmade.bin"),
        "/nodes/3/children",
        json!([9]),
    );
    assert!(matches!(
        load_json(&dangling),
        Err(GltfError::Invalid { .. })
    ));
}

#[test]
fn a_file_without_scenes_draws_its_parentless_nodes() {
    let mut json = handmade::json("handmade.bin");
    let object = json.as_object_mut().unwrap();
    object.remove("scene");
    object.remove("scenes");
    assert_eq!(load_json(&json).unwrap().roots, vec![0, 3]);
    let object = json.as_object_mut().unwrap();
    for key in ["nodes", "animations"] {
        object.remove(key);
    }
    assert!(matches!(load_json(&json), Err(GltfError::NoScene { .. })));
}

#[test]
fn matrix_nodes_are_not_animated() {
    let json = with(
        handmade::json("handmade.bin"),
        "/animations/0/channels/0/target/node",
        json!(0),
    );
    let scene = load_json(&json).unwrap();
    assert!(scene.nodes[0].tracks.is_empty());
    assert!(
        scene.warnings.iter().any(|w| w.contains("matrix")),
        "{:?}",
        scene.warnings
    );
}

/// Every `KHR_lights_punctual` kind loads (spot cones, a directional light's range ignored),
/// each light node gets its light in depth-first order, and `info` lists them.
#[test]
fn point_spot_and_directional_lights_load_and_spawn_in_order() {
    use kinetrace_engine::LightKind;
    let mut json = handmade::json("handmade.bin");
    json = with(json, "/extensionsUsed", json!(["KHR_lights_punctual"]));
    json = with(
        json,
        "/extensions",
        json!({ "KHR_lights_punctual": { "lights": [
            { "type": "point", "intensity": 30.0, "range": 12.0 },
            { "type": "spot", "intensity": 80.0, "color": [1.0, 0.5, 0.25],
              "spot": { "innerConeAngle": 0.2, "outerConeAngle": 0.5 } },
            { "type": "directional", "intensity": 3.0 }
        ] } }),
    );
    for (node, light) in [(1, 1), (2, 0), (3, 2)] {
        json = with(
            json,
            &format!("/nodes/{node}/extensions"),
            json!({ "KHR_lights_punctual": { "light": light } }),
        );
    }
    let scene = load_json(&json).unwrap();
    assert_eq!(scene.light_nodes(), vec![1, 2, 3], "depth-first");
    let kinds: Vec<LightKind> = scene
        .light_nodes()
        .iter()
        .map(|&n| scene.nodes[n].light.unwrap().kind)
        .collect();
    assert_eq!(
        kinds,
        [
            LightKind::Spot {
                inner_cone: 0.2,
                outer_cone: 0.5
            },
            LightKind::Point,
            LightKind::Directional
        ]
    );
    let spot = scene.nodes[1].light.unwrap();
    assert_eq!(
        (spot.intensity, spot.color),
        (80.0, Vec3::new(1.0, 0.5, 0.25))
    );
    assert_eq!(scene.nodes[2].light.unwrap().range, Some(12.0));
    let (app, spawned) = app_with(&scene);
    assert!(!spawned.headlight);
    let world = app.world();
    let got: Vec<TraceLight> = spawned
        .lights
        .iter()
        .map(|&e| *world.get::<TraceLight>(e).unwrap())
        .collect();
    let want: Vec<TraceLight> = [1, 2, 3].map(|n| scene.nodes[n].light.unwrap()).to_vec();
    assert_eq!(got, want);
    let info = scene.summary().to_string();
    for line in [
        "spot light (11.5°..28.6°) at node \"stepper\", 80.0 cd",
        "point light at node \"spinner\", 30.0 cd, range 12.000",
        "directional light at node \"instance\", 3.0 lux",
    ] {
        assert!(info.contains(line), "{line} in\n{info}");
    }
}
