//! Morphing and skinning against values computed by hand.

use glam::{Mat3, Vec3};

use super::*;

fn mesh(positions: Vec<Vec3>, normals: Option<Vec<Vec3>>) -> TriangleMesh {
    TriangleMesh {
        name: "test".into(),
        positions,
        normals,
        indices: Vec::new(),
        ..Default::default()
    }
}

fn one_set(joints: Vec<[u16; 4]>, weights: Vec<[f32; 4]>) -> JointInfluences {
    JointInfluences::new(vec![(joints, weights)]).unwrap()
}

fn assert_near(a: Vec3, b: Vec3) {
    assert!(a.abs_diff_eq(b, 1e-6), "{a} vs {b}");
}

/// Joint 1 turns 90° about Z and lifts by 2: `(1, 0, 0)` goes to `(0, 3, 0)`.
fn two_joints() -> [Affine3A; 2] {
    let turn = Affine3A::from_mat3_translation(
        Mat3::from_cols(Vec3::Y, -Vec3::X, Vec3::Z),
        Vec3::new(0.0, 2.0, 0.0),
    );
    [Affine3A::IDENTITY, turn]
}

#[test]
fn two_joint_skin_with_weights_summing_to_one() {
    let base = mesh(vec![Vec3::X, Vec3::ZERO], Some(vec![Vec3::X, Vec3::Z]));
    let influences = one_set(
        vec![[0, 1, 0, 0], [1, 0, 0, 0]],
        vec![[0.25, 0.75, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]],
    );
    let mut out = PosedVertices::default();
    skin_vertices(&base, &influences, &two_joints(), &mut out).unwrap();
    // 0.25 (1, 0, 0) + 0.75 (0, 3, 0); the second vertex follows joint 1 alone.
    assert_near(out.positions[0], Vec3::new(0.25, 2.25, 0.0));
    assert_near(out.positions[1], Vec3::new(0.0, 2.0, 0.0));
    // 0.25 I + 0.75 Rz(90°) is a scaled rotation by atan(3): the normal turns with it.
    let normals = out.normals.unwrap();
    assert_near(normals[0], Vec3::new(0.25, 0.75, 0.0).normalize());
    assert_near(normals[1], Vec3::Z);
}

#[test]
fn normals_take_the_inverse_transpose() {
    let n = Vec3::new(1.0, 1.0, 0.0).normalize();
    let base = mesh(vec![Vec3::new(1.0, 1.0, 0.0)], Some(vec![n, n]));
    let base = TriangleMesh {
        positions: vec![base.positions[0]; 2],
        ..base
    };
    let influences = one_set(vec![[0; 4], [1, 0, 0, 0]], vec![[1.0, 0.0, 0.0, 0.0]; 2]);
    let stretch = Affine3A::from_scale(Vec3::new(2.0, 1.0, 1.0));
    let mirror = Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let mut out = PosedVertices::default();
    skin_vertices(&base, &influences, &[stretch, mirror], &mut out).unwrap();
    assert_near(out.positions[0], Vec3::new(2.0, 1.0, 0.0));
    let normals = out.normals.unwrap();
    // diag(1/2, 1, 1) (1, 1, 0), normalised; a mirror flips the normal with the surface.
    assert_near(normals[0], Vec3::new(0.5, 1.0, 0.0).normalize());
    assert_near(normals[1], Vec3::new(-1.0, 1.0, 0.0).normalize());
}

#[test]
fn u8_normalised_weights_blend_exactly() {
    // WEIGHTS_0 as UNSIGNED_BYTE normalised: 128 / 255 and 127 / 255 sum to 1.
    let weights = [128.0 / 255.0, 127.0 / 255.0, 0.0, 0.0];
    let influences = one_set(vec![[0, 1, 0, 0]], vec![weights]);
    let joints = [
        Affine3A::IDENTITY,
        Affine3A::from_translation(Vec3::new(255.0, 0.0, 0.0)),
    ];
    let mut out = PosedVertices::default();
    skin_vertices(&mesh(vec![Vec3::Y], None), &influences, &joints, &mut out).unwrap();
    assert!(out.positions[0].abs_diff_eq(Vec3::new(127.0, 1.0, 0.0), 1e-4));
    assert_eq!(out.normals, None);
}

#[test]
fn second_joint_set_adds_its_influences() {
    let set0 = (vec![[0, 0, 0, 0]], vec![[0.5, 0.0, 0.0, 0.0]]);
    let set1 = (vec![[1, 0, 0, 0]], vec![[0.5, 0.0, 0.0, 0.0]]);
    let influences = JointInfluences::new(vec![set0, set1]).unwrap();
    assert_eq!((influences.sets(), influences.vertex_count()), (2, 1));
    let mut out = PosedVertices::default();
    let base = mesh(vec![Vec3::X], None);
    skin_vertices(&base, &influences, &two_joints(), &mut out).unwrap();
    assert_near(out.positions[0], Vec3::new(0.5, 1.5, 0.0));
}

#[test]
fn morph_with_two_targets() {
    let base = mesh(vec![Vec3::ONE], Some(vec![Vec3::Z]));
    let targets = [
        MorphTarget {
            positions: Some(vec![Vec3::X]),
            normals: Some(vec![Vec3::new(1.0, 0.0, -1.0)]),
            ..Default::default()
        },
        MorphTarget {
            positions: Some(vec![Vec3::new(0.0, 2.0, 0.0)]),
            normals: None,
            ..Default::default()
        },
    ];
    let mut out = PosedVertices::default();
    morph_vertices(&base, &targets, &[0.5, 0.25], &mut out).unwrap();
    assert_near(out.positions[0], Vec3::new(1.5, 1.5, 1.0));
    // (0, 0, 1) + 0.5 (1, 0, -1) = (0.5, 0, 0.5), normalised.
    assert_near(
        out.normals.as_ref().unwrap()[0],
        Vec3::new(1.0, 0.0, 1.0).normalize(),
    );
    // Weights past the targets are ignored; zero weights leave the base.
    morph_vertices(&base, &targets, &[0.0, 0.0, 7.0], &mut out).unwrap();
    assert_eq!(out.positions[0], Vec3::ONE);
}

#[test]
fn morph_then_skin() {
    let base = mesh(vec![Vec3::ZERO], None);
    let targets = [MorphTarget {
        positions: Some(vec![Vec3::X]),
        normals: None,
        ..Default::default()
    }];
    let influences = one_set(vec![[1, 0, 0, 0]], vec![[1.0, 0.0, 0.0, 0.0]]);
    let joints = two_joints();
    let deformation = Deformation {
        morph: Some(Morph {
            targets: &targets,
            weights: &[1.0],
        }),
        skin: Some(Skinning {
            influences: &influences,
            joint_matrices: &joints,
        }),
    };
    let mut out = PosedVertices::default();
    deformation.apply(&base, &mut out).unwrap();
    assert_near(out.positions[0], Vec3::new(0.0, 3.0, 0.0));
}

#[test]
fn parallel_chunks_pose_every_vertex() {
    let n = 3 * POSE_CHUNK + 5;
    let positions: Vec<Vec3> = (0..n).map(|i| Vec3::new(i as f32, 1.0, 0.0)).collect();
    let normals = vec![Vec3::Y; n];
    let base = mesh(positions.clone(), Some(normals));
    let influences = one_set(vec![[1, 0, 0, 0]; n], vec![[1.0, 0.0, 0.0, 0.0]; n]);
    let mut out = PosedVertices::default();
    skin_vertices(&base, &influences, &two_joints(), &mut out).unwrap();
    for (p, q) in positions.iter().zip(&out.positions) {
        assert_near(*q, Vec3::new(-p.y, p.x + 2.0, 0.0));
    }
    assert!(
        out.normals
            .unwrap()
            .iter()
            .all(|n| n.abs_diff_eq(-Vec3::X, 1e-6))
    );
}

#[test]
fn inputs_that_do_not_fit_are_errors() {
    let base = mesh(vec![Vec3::ZERO; 2], None);
    let influences = one_set(vec![[0, 2, 0, 0]; 2], vec![[1.0, 0.0, 0.0, 0.0]; 2]);
    let mut out = PosedVertices::default();
    let error = skin_vertices(&base, &influences, &two_joints(), &mut out).unwrap_err();
    assert_eq!(
        error,
        AnimationError::JointOutOfRange {
            joint: 2,
            joints: 2
        }
    );
    assert_eq!(out, PosedVertices::default(), "untouched on error");
    let short = one_set(vec![[0; 4]], vec![[1.0, 0.0, 0.0, 0.0]]);
    let error = skin_vertices(&base, &short, &two_joints(), &mut out).unwrap_err();
    assert!(matches!(
        error,
        AnimationError::VertexCount {
            found: 1,
            expected: 2,
            ..
        }
    ));
    let target = MorphTarget {
        positions: None,
        normals: Some(vec![Vec3::X; 3]),
        ..Default::default()
    };
    let error = morph_vertices(&base, &[target], &[1.0], &mut out).unwrap_err();
    assert!(matches!(
        error,
        AnimationError::MorphTargetCount {
            attribute: "NORMAL",
            count: 3,
            vertices: 2,
            ..
        }
    ));
}

#[test]
fn influences_and_targets_validate_their_data() {
    let error = JointInfluences::new(vec![(vec![[0; 4]; 2], vec![[1.0; 4]; 1])]).unwrap_err();
    assert!(matches!(
        error,
        AnimationError::InfluenceCount {
            set: 0,
            joints: 2,
            weights: 1,
            ..
        }
    ));
    let error = JointInfluences::new(vec![
        (vec![[0; 4]], vec![[1.0, 0.0, 0.0, 0.0]]),
        (vec![[0; 4]], vec![[f32::NAN; 4]]),
    ])
    .unwrap_err();
    assert_eq!(error, AnimationError::NonFiniteWeight { set: 1, vertex: 0 });
    let target = MorphTarget {
        positions: Some(vec![Vec3::ZERO, Vec3::INFINITY]),
        normals: None,
        ..Default::default()
    };
    assert_eq!(
        target.check(3, 2),
        Err(AnimationError::NonFiniteDelta {
            target: 3,
            attribute: "POSITION",
            vertex: 1
        })
    );
    assert_eq!(JointInfluences::default().max_joint(), None);
}

#[test]
fn morphs_move_the_texture_coordinate_sets_they_have_deltas_for() {
    use glam::Vec2;
    let mut base = mesh(vec![Vec3::ZERO, Vec3::X], None);
    base.tex_coords = vec![
        vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)],
        vec![Vec2::new(0.5, 0.5), Vec2::new(0.25, 1.0)],
    ];
    // Target 0 moves set 1 and the positions; target 1 moves set 1 again.
    let targets = [
        MorphTarget {
            positions: Some(vec![Vec3::Y; 2]),
            tex_coords: vec![None, Some(vec![Vec2::new(0.5, 0.0), Vec2::new(0.0, -1.0)])],
            ..Default::default()
        },
        MorphTarget {
            tex_coords: vec![None, Some(vec![Vec2::new(0.0, 0.25); 2])],
            ..Default::default()
        },
    ];
    let mut out = PosedVertices::default();
    morph_vertices(&base, &targets, &[0.5, 2.0], &mut out).unwrap();
    assert_eq!(out.tex_coords.len(), 2);
    assert_eq!(
        out.tex_coords[0], None,
        "a set no target moves stays the mesh's"
    );
    assert_eq!(
        out.tex_coords[1].as_deref(),
        Some(&[Vec2::new(0.75, 1.0), Vec2::new(0.25, 1.0)][..]),
        "base + 0.5 d0 + 2 d1"
    );
    assert_eq!(
        PosedVertices::tex_coords_of(Some(&out), &base, 0),
        Some(&base.tex_coords[0][..])
    );
    assert_eq!(
        PosedVertices::tex_coords_of(Some(&out), &base, 1),
        out.tex_coords[1].as_deref()
    );
    assert_eq!(PosedVertices::tex_coords_of(Some(&out), &base, 2), None);
    // Weights at zero: nothing moved, the mesh's sets again.
    morph_vertices(&base, &targets, &[0.0, 0.0], &mut out).unwrap();
    assert_eq!(out.tex_coords, vec![None, None]);
    // Deltas that do not fit are errors naming the attribute.
    let short = MorphTarget {
        tex_coords: vec![Some(vec![Vec2::ZERO])],
        ..Default::default()
    };
    let e = short.check(3, 2).unwrap_err().to_string();
    assert!(e.contains("target 3") && e.contains("TEXCOORD"), "{e}");
    let nan = MorphTarget {
        tex_coords: vec![Some(vec![Vec2::ZERO, Vec2::NAN])],
        ..Default::default()
    };
    let e = nan.check(0, 2).unwrap_err().to_string();
    assert!(e.contains("TEXCOORD") && e.contains("vertex 1"), "{e}");
    assert!(morph_vertices(&base, &[short], &[1.0], &mut out).is_err());
}
