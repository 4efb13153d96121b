//! A small skinned and morphed glTF written by hand, covering what the benchmark scenes lack:
//! `UNSIGNED_BYTE` joints with normalised `UNSIGNED_BYTE` weights, a second set
//! (`JOINTS_1`/`WEIGHTS_1` as shorts), a sparse morph target without a buffer view,
//! `node.weights` overriding `mesh.weights`, a joint outside the scene, and a skinned node
//! whose own translation must be ignored. Tests break one thing in it at a time.
//!
//! At rest: joint 0 is at the origin, joint 1 (outside the scene) at (0, 0, 5), both with
//! identity inverse bind matrices. The triangle (0,0,0), (1,0,0), (0,1,0) has vertex 0 on
//! joints 0/1 with weights 128/255 and 127/255, vertex 1 on joint 1 (set 0), vertex 2 on
//! joint 1 through set 1; the morph target lifts vertex 2 by (0, 0, 1) with weight 0.5
//! (`node.weights`; `mesh.weights` says 0.25).

use serde_json::{Value, json};

/// Posed world positions at rest, as computed by hand.
pub const POSED: [[f32; 3]; 3] = [
    [0.0, 0.0, 5.0 * 127.0 / 255.0],
    [1.0, 0.0, 5.0],
    [0.0, 1.0, 5.5],
];

/// Byte offsets in [`bin`].
pub const JOINTS_0_AT: usize = 44;
/// Where the inverse bind matrices start.
pub const INVERSE_BIND_AT: usize = 116;
/// Where the sparse morph value starts.
pub const SPARSE_VALUE_AT: usize = 248;

/// The binary buffer.
pub fn bin() -> Vec<u8> {
    let floats = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let mut b = Vec::new();
    b.extend(floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])); // 0: positions
    b.extend([0u16, 1, 2].iter().flat_map(|i| i.to_le_bytes())); // 36: indices
    b.extend([0, 0]);
    b.extend([0u8, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]); // 44: JOINTS_0, u8
    b.extend([128u8, 127, 0, 0, 255, 0, 0, 0, 0, 0, 0, 0]); // 56: WEIGHTS_0, u8 normalised
    let shorts = |v: &[u16]| v.iter().flat_map(|s| s.to_le_bytes()).collect::<Vec<u8>>();
    b.extend(shorts(&[0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0])); // 68: JOINTS_1, u16
    b.extend(shorts(&[0, 0, 0, 0, 0, 0, 0, 0, 65535, 0, 0, 0])); // 92: WEIGHTS_1, u16 normalised
    let identity = glam::Mat4::IDENTITY.to_cols_array();
    b.extend(floats(&identity)); // 116: inverse bind matrices
    b.extend(floats(&identity));
    b.extend([2u8, 0, 0, 0]); // 244: sparse index (u8) and padding
    b.extend(floats(&[0.0, 0.0, 1.0])); // 248: sparse value
    assert_eq!(b.len(), 260);
    b
}

/// The JSON, with its buffer at `uri`.
pub fn json(uri: &str) -> Value {
    let view = |offset: usize, length: usize| json!({ "buffer": 0, "byteOffset": offset, "byteLength": length });
    json!({
        "asset": { "version": "2.0", "generator": "kinetrace tests" },
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [
            { "name": "root", "children": [1, 2] },
            { "name": "joint0" },
            { "name": "skinned", "mesh": 0, "skin": 0, "translation": [10.0, 0.0, 0.0], "weights": [0.5] },
            { "name": "unused" },
            { "name": "outside joint", "translation": [0.0, 0.0, 5.0] }
        ],
        "meshes": [{
            "name": "bent",
            "weights": [0.25],
            "primitives": [{
                "attributes": { "POSITION": 0, "JOINTS_0": 2, "WEIGHTS_0": 3, "JOINTS_1": 4, "WEIGHTS_1": 5 },
                "indices": 1,
                "targets": [{ "POSITION": 7 }]
            }]
        }],
        "skins": [{ "joints": [1, 4], "inverseBindMatrices": 6 }],
        "buffers": [{ "uri": uri, "byteLength": 260 }],
        "bufferViews": [view(0, 36), view(36, 6), view(44, 12), view(56, 12), view(68, 24),
                        view(92, 24), view(116, 128), view(244, 1), view(248, 12)],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" },
            { "bufferView": 2, "componentType": 5121, "count": 3, "type": "VEC4" },
            { "bufferView": 3, "componentType": 5121, "normalized": true, "count": 3, "type": "VEC4" },
            { "bufferView": 4, "componentType": 5123, "count": 3, "type": "VEC4" },
            { "bufferView": 5, "componentType": 5123, "normalized": true, "count": 3, "type": "VEC4" },
            { "bufferView": 6, "componentType": 5126, "count": 2, "type": "MAT4" },
            { "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [0.0, 0.0, 1.0],
              "sparse": { "count": 1, "indices": { "bufferView": 7, "componentType": 5121 },
                          "values": { "bufferView": 8 } } }
        ]
    })
}
