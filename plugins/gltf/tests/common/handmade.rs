//! A small glTF written by hand, covering what the benchmark scenes lack: a `matrix` node,
//! STEP and CUBICSPLINE samplers, a non-indexed primitive, a mesh used twice, and no camera
//! and no light. Tests break one thing in it at a time.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};

/// Out-tangent of the first rotation key (z component); the second key's tangents are zero.
pub const SPIN_TANGENT: f32 = 0.4;

/// The binary buffer: positions, indices, key times and outputs.
pub fn bin() -> Vec<u8> {
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let floats = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let mut b = Vec::new();
    // 0: triangle positions (36 bytes)
    b.extend(floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]));
    // 36: u16 indices (6 bytes + 2 padding)
    b.extend([0u16, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
    b.extend([0, 0]);
    // 44: non-indexed quad, two triangles (72 bytes)
    b.extend(floats(&[
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, //
        0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0,
    ]));
    // 116: STEP times (12 bytes)
    b.extend(floats(&[0.0, 1.0, 2.0]));
    // 128: STEP translations (36 bytes)
    b.extend(floats(&[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0]));
    // 164: CUBICSPLINE times (8 bytes)
    b.extend(floats(&[0.0, 2.0]));
    // 172: CUBICSPLINE rotations: per key in-tangent, value, out-tangent (96 bytes)
    b.extend(floats(&[
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        0.0,
        SPIN_TANGENT,
        0.0, //
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        s,
        s,
        0.0,
        0.0,
        0.0,
        0.0,
    ]));
    assert_eq!(b.len(), 268);
    b
}

/// The JSON, with its buffer at `uri`.
pub fn json(uri: &str) -> Value {
    let view = |offset: usize, length: usize| json!({ "buffer": 0, "byteOffset": offset, "byteLength": length });
    json!({
        "asset": { "version": "2.0", "generator": "kinetrace tests" },
        "scene": 0,
        "scenes": [{ "nodes": [0, 3] }],
        "nodes": [
            { "name": "frame", "children": [1, 2],
              "matrix": [2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 1.0, 2.0, 3.0, 1.0] },
            { "name": "stepper", "mesh": 0 },
            { "name": "spinner", "mesh": 1, "translation": [5.0, 0.0, 0.0] },
            { "name": "instance", "mesh": 0, "translation": [0.0, 0.0, -4.0] }
        ],
        "meshes": [
            { "name": "triangle", "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] },
            { "name": "quad", "primitives": [{ "attributes": { "POSITION": 2 },
              "material": 0 }] }
        ],
        "materials": [{ "pbrMetallicRoughness": { "baseColorFactor": [0.5, 0.25, 1.0, 1.0] } }],
        "animations": [{
            "name": "moves",
            "samplers": [
                { "input": 3, "output": 4, "interpolation": "STEP" },
                { "input": 5, "output": 6, "interpolation": "CUBICSPLINE" }
            ],
            "channels": [
                { "sampler": 0, "target": { "node": 1, "path": "translation" } },
                { "sampler": 1, "target": { "node": 2, "path": "rotation" } }
            ]
        }],
        "buffers": [{ "uri": uri, "byteLength": 268 }],
        "bufferViews": [view(0, 36), view(36, 6), view(44, 72), view(116, 12), view(128, 36), view(164, 8), view(172, 96)],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" },
            { "bufferView": 2, "componentType": 5126, "count": 6, "type": "VEC3", "min": [0.0, 0.0, 0.0], "max": [1.0, 1.0, 0.0] },
            { "bufferView": 3, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0.0], "max": [2.0] },
            { "bufferView": 4, "componentType": 5126, "count": 3, "type": "VEC3" },
            { "bufferView": 5, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [2.0] },
            { "bufferView": 6, "componentType": 5126, "count": 6, "type": "VEC4" }
        ]
    })
}

/// Writes `handmade.gltf` (from `json`) and `handmade.bin` (from `bin`) into `dir`.
pub fn write(dir: &Path, json: &Value, bin: &[u8]) -> PathBuf {
    let path = dir.join("handmade.gltf");
    std::fs::write(&path, serde_json::to_vec_pretty(json).unwrap()).unwrap();
    std::fs::write(dir.join("handmade.bin"), bin).unwrap();
    path
}

/// `json` with the value at the JSON pointer `at` set to `value` (an object key is added
/// when missing).
pub fn with(mut json: Value, at: &str, value: Value) -> Value {
    let (parent, key) = at.rsplit_once('/').expect("a JSON pointer");
    match json.pointer_mut(parent) {
        Some(Value::Object(object)) => {
            object.insert(key.to_owned(), value);
        }
        Some(Value::Array(array)) => array[key.parse::<usize>().unwrap()] = value,
        _ => panic!("no {parent} in the test file"),
    }
    json
}
