//! The hand-made skinned glTF (`common::skinned`): the component types glTF allows, two joint
//! sets, a sparse morph target, `node.weights`, a joint outside the scene, and one test per
//! error it can be broken into.

mod common;

use common::handmade::{self, with};
use common::{app_with, skinned, triangles_of};
use glam::Vec3;
use kinetrace_animation::AnimationError;
use kinetrace_engine::Diagnostics;
use kinetrace_gltf::{GltfError, GltfScene, load};
use serde_json::{Value, json};

fn load_with(json: &Value, bin: &[u8]) -> Result<GltfScene, GltfError> {
    let dir = tempfile::tempdir().unwrap();
    load(&handmade::write(dir.path(), json, bin))
}

fn good_json() -> Value {
    skinned::json("handmade.bin")
}

fn load_json(json: &Value) -> Result<GltfScene, GltfError> {
    load_with(json, &skinned::bin())
}

#[test]
fn influences_of_every_type_and_set_are_read() {
    let scene = load_json(&good_json()).unwrap_or_else(|e| panic!("{e}"));
    let primitive = &scene.meshes[0][0];
    let influences = primitive.influences.as_ref().unwrap();
    assert_eq!((influences.sets(), influences.vertex_count()), (2, 3));
    assert_eq!(influences.joints()[0], [0, 1, 0, 0]);
    assert_eq!(
        influences.joints()[5],
        [1, 0, 0, 0],
        "vertex 2, set 1 (u16)"
    );
    assert_eq!(
        influences.weights()[0],
        [128.0 / 255.0, 127.0 / 255.0, 0.0, 0.0]
    );
    assert_eq!(
        influences.weights()[5],
        [1.0, 0.0, 0.0, 0.0],
        "65535 normalised"
    );
    let target = &primitive.targets[0];
    assert_eq!(
        target.positions.as_deref(),
        Some(&[Vec3::ZERO, Vec3::ZERO, Vec3::Z][..])
    );
    assert_eq!(
        scene.nodes[2].weights,
        vec![0.5],
        "node.weights before mesh.weights"
    );
    assert_eq!(scene.skins[0].joints, vec![1, 4]);
}

#[test]
fn posed_as_computed_by_hand_ignoring_the_skinned_node() {
    let scene = load_json(&good_json()).unwrap();
    let (mut app, spawned) = app_with(&scene);
    app.update();
    let triangles = triangles_of(&app, &spawned);
    for (p, expected) in triangles[0].iter().zip(skinned::POSED) {
        assert!(p.abs_diff_eq(expected.into(), 1e-5), "{p} vs {expected:?}");
    }
    assert!(
        spawned.nodes[4].is_some(),
        "the joint outside the scene is spawned"
    );
    assert!(spawned.nodes[3].is_none(), "other nodes outside it are not");
    assert!(
        app.world().resource::<Diagnostics>().warnings.len() <= 2,
        "camera, light only"
    );
}

#[test]
fn mesh_weights_apply_when_the_node_has_none() {
    let json = good_json();
    let mut node = json.pointer("/nodes/2").unwrap().clone();
    node.as_object_mut().unwrap().remove("weights");
    let scene = load_json(&with(json, "/nodes/2", node)).unwrap();
    assert_eq!(scene.nodes[2].weights, vec![0.25]);
}

fn primitive_error(json: &Value, bin: &[u8]) -> AnimationError {
    match load_with(json, bin) {
        Err(GltfError::Primitive {
            mesh: 0,
            primitive: 0,
            source,
            ref path,
        }) => {
            assert!(path.ends_with("handmade.gltf"));
            source
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn joint_and_weight_counts_must_match_the_vertices() {
    let json = with(good_json(), "/accessors/3/count", json!(2));
    let error = primitive_error(&json, &skinned::bin());
    assert_eq!(
        error,
        AnimationError::InfluenceCount {
            set: 0,
            joints: 3,
            weights: 2,
            vertices: 3
        }
    );
    let json = without_attribute(good_json(), "WEIGHTS_1");
    let error = primitive_error(&json, &skinned::bin());
    assert_eq!(
        error,
        AnimationError::InfluenceCount {
            set: 1,
            joints: 3,
            weights: 0,
            vertices: 3
        }
    );
}

fn without_attribute(mut json: Value, name: &str) -> Value {
    let attributes = json
        .pointer_mut("/meshes/0/primitives/0/attributes")
        .unwrap();
    attributes.as_object_mut().unwrap().remove(name);
    json
}

#[test]
fn joints_past_the_skin_are_refused() {
    let mut bin = skinned::bin();
    bin[skinned::JOINTS_0_AT + 1] = 7;
    let error = load_with(&good_json(), &bin).unwrap_err();
    let text = error.to_string();
    assert!(
        matches!(
            error,
            GltfError::SkinnedPrimitive {
                node: 2,
                skin: 0,
                mesh: 0,
                primitive: 0,
                source: AnimationError::JointOutOfRange {
                    joint: 7,
                    joints: 2
                },
                ..
            }
        ),
        "{error:?}"
    );
    assert!(
        text.contains("handmade.gltf") && text.contains("joint index 7"),
        "{text}"
    );
}

#[test]
fn non_finite_deltas_and_matrices_are_refused() {
    let mut bin = skinned::bin();
    bin[skinned::SPARSE_VALUE_AT..][..4].copy_from_slice(&f32::NAN.to_le_bytes());
    let error = primitive_error(&good_json(), &bin);
    assert_eq!(
        error,
        AnimationError::NonFiniteDelta {
            target: 0,
            attribute: "POSITION",
            vertex: 2
        }
    );
    let mut bin = skinned::bin();
    bin[skinned::INVERSE_BIND_AT + 64..][..4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let error = load_with(&good_json(), &bin).unwrap_err();
    assert!(
        matches!(error, GltfError::Skin { skin: 0, .. }),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("inverse bind matrix 1"),
        "{error}"
    );
}

#[test]
fn too_few_inverse_bind_matrices_are_refused() {
    let json = with(good_json(), "/accessors/6/count", json!(1));
    let error = load_json(&json).unwrap_err();
    assert!(
        error
            .to_string()
            .contains("1 inverse bind matrices for 2 joints"),
        "{error}"
    );
}

#[test]
fn skin_attributes_of_the_wrong_type_are_refused() {
    let json = with(good_json(), "/accessors/2/componentType", json!(5126));
    let error = load_json(&json).unwrap_err();
    assert!(
        matches!(error, GltfError::Accessor { accessor: 2, .. }),
        "{error:?}"
    );
    assert!(error.to_string().contains("JOINTS_0"), "{error}");
}

#[test]
fn a_target_of_the_wrong_length_is_refused() {
    let json = with(good_json(), "/accessors/7/count", json!(2));
    let error = primitive_error(&json, &skinned::bin());
    assert_eq!(
        error,
        AnimationError::MorphTargetCount {
            target: 0,
            attribute: "POSITION",
            count: 2,
            vertices: 3
        }
    );
}
