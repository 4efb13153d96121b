//! A glTF built piece by piece for the texture tests: a unit quad whose buffer is written as a
//! data URI, to which tests add attributes, images, textures, samplers and materials; and
//! encoders for the test images.

#![allow(
    dead_code,
    reason = "a module of textures.rs, also compiled alone by cargo"
)]

use std::io::Cursor;
use std::path::{Path, PathBuf};

use image::{DynamicImage, ImageFormat};
use kinetrace_gltf::{GltfScene, load};
use serde_json::{Value, json};

/// `FLOAT`, `UNSIGNED_BYTE` and `UNSIGNED_SHORT` accessor component types.
pub const FLOAT: u32 = 5126;
/// `UNSIGNED_BYTE`.
pub const UBYTE: u32 = 5121;
/// `UNSIGNED_SHORT`.
pub const USHORT: u32 = 5123;

/// The file's JSON and its one buffer.
pub struct Doc {
    /// The JSON; `buffers` is filled in when written.
    pub root: Value,
    /// The buffer's bytes.
    pub bin: Vec<u8>,
}

impl Doc {
    /// A unit quad of 4 vertices and 2 triangles with `TEXCOORD_0` (the image upright on it;
    /// mesh 0, primitive 0) drawn by node 0.
    pub fn quad() -> Self {
        let mut doc = Self {
            root: json!({
                "asset": { "version": "2.0", "generator": "kinetrace texture tests" },
                "scene": 0,
                "scenes": [{ "nodes": [0] }],
                "nodes": [{ "name": "quad", "mesh": 0 }],
                "meshes": [{ "name": "quad", "primitives": [] }],
                "bufferViews": [], "accessors": [], "images": [], "textures": [],
                "samplers": [], "materials": []
            }),
            bin: Vec::new(),
        };
        let positions = floats(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
        let position = doc.accessor(&positions, FLOAT, false, 4, "VEC3");
        let indices: Vec<u8> = [0u16, 1, 2, 0, 2, 3]
            .iter()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let indices = doc.accessor(&indices, USHORT, false, 6, "SCALAR");
        let uv = floats(&[0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        let uv = doc.accessor(&uv, FLOAT, false, 4, "VEC2");
        doc.root["meshes"][0]["primitives"] = json!([
            { "attributes": { "POSITION": position, "TEXCOORD_0": uv }, "indices": indices }
        ]);
        doc
    }

    /// Appends `value` to the top-level array `array`; its index.
    pub fn push(&mut self, array: &str, value: Value) -> usize {
        let list = self.root[array].as_array_mut().expect("a top-level array");
        list.push(value);
        list.len() - 1
    }

    /// `bytes` as a new buffer view (4-byte aligned); its index.
    pub fn view(&mut self, bytes: &[u8]) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.push(
            "bufferViews",
            json!({ "buffer": 0, "byteOffset": offset, "byteLength": bytes.len() }),
        )
    }

    /// `bytes` as an accessor of `count` `kind`s of `component`; its index.
    pub fn accessor(
        &mut self,
        bytes: &[u8],
        component: u32,
        normalized: bool,
        count: usize,
        kind: &str,
    ) -> usize {
        let view = self.view(bytes);
        self.push(
            "accessors",
            json!({ "bufferView": view, "componentType": component, "normalized": normalized,
                    "count": count, "type": kind }),
        )
    }

    /// Sets primitive `primitive`'s attribute `name` to `accessor`.
    pub fn attribute(&mut self, primitive: usize, name: &str, accessor: usize) {
        self.root["meshes"][0]["primitives"][primitive]["attributes"][name] = json!(accessor);
    }

    /// A second (third, ...) primitive of mesh 0, a copy of primitive 0; its index.
    pub fn copy_primitive(&mut self) -> usize {
        let primitives = self.root["meshes"][0]["primitives"].as_array_mut().unwrap();
        primitives.push(primitives[0].clone());
        primitives.len() - 1
    }

    /// Gives primitive `primitive` material `material`.
    pub fn material_of(&mut self, primitive: usize, material: usize) {
        self.root["meshes"][0]["primitives"][primitive]["material"] = json!(material);
    }

    /// An image from `bytes` in a buffer view (as in a GLB); its index.
    pub fn image_in_view(&mut self, bytes: &[u8], mime: &str) -> usize {
        let view = self.view(bytes);
        self.push("images", json!({ "bufferView": view, "mimeType": mime }))
    }

    /// A texture of image `image` with sampler `sampler`; its index.
    pub fn texture(&mut self, image: usize, sampler: Option<usize>) -> usize {
        let mut texture = json!({ "source": image });
        if let Some(s) = sampler {
            texture["sampler"] = json!(s);
        }
        self.push("textures", texture)
    }

    /// A material whose base colour texture is `texture`; its index.
    pub fn textured(&mut self, texture: usize) -> usize {
        self.push(
            "materials",
            json!({ "pbrMetallicRoughness": { "baseColorTexture": { "index": texture } } }),
        )
    }

    /// Writes `textures.gltf` into `dir`, its buffer as a data URI.
    pub fn write(&self, dir: &Path) -> PathBuf {
        let mut root = self.root.clone();
        root["buffers"] = json!([{
            "uri": data_uri("application/octet-stream", &self.bin),
            "byteLength": self.bin.len()
        }]);
        let path = dir.join("textures.gltf");
        std::fs::write(&path, serde_json::to_vec_pretty(&root).unwrap()).unwrap();
        path
    }

    /// Writes `textures.glb` into `dir`: the same document as a binary glTF, its buffer the
    /// BIN chunk.
    pub fn write_glb(&self, dir: &Path) -> PathBuf {
        let mut root = self.root.clone();
        root["buffers"] = json!([{ "byteLength": self.bin.len() }]);
        let mut json = serde_json::to_vec(&root).unwrap();
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let mut bin = self.bin.clone();
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut out = Vec::with_capacity(total);
        for chunk in [
            &b"glTF"[..],
            &2u32.to_le_bytes(),
            &(total as u32).to_le_bytes(),
            &(json.len() as u32).to_le_bytes(),
            b"JSON",
            &json,
            &(bin.len() as u32).to_le_bytes(),
            b"BIN\0",
            &bin,
        ] {
            out.extend_from_slice(chunk);
        }
        let path = dir.join("textures.glb");
        std::fs::write(&path, out).unwrap();
        path
    }

    /// Writes the file into `dir` and loads it.
    pub fn load_in(&self, dir: &Path) -> GltfScene {
        load(&self.write(dir)).unwrap_or_else(|e| panic!("{e}"))
    }

    /// Writes the file into a fresh temporary folder and loads it.
    pub fn load(&self) -> GltfScene {
        self.load_in(tempfile::tempdir().unwrap().path())
    }
}

/// Little-endian bytes of `values`.
pub fn floats(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// Little-endian bytes of `values`.
pub fn shorts(values: &[u16]) -> Vec<u8> {
    values.iter().flat_map(|f| f.to_le_bytes()).collect()
}

/// `image` encoded as `format`.
pub fn encode(image: &DynamicImage, format: ImageFormat) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), format)
        .unwrap();
    bytes
}

/// A `data:` URI of `bytes`, base64.
pub fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!("data:{mime};base64,{}", base64(bytes))
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const DIGITS: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let n = chunk
            .iter()
            .enumerate()
            .fold(0u32, |n, (i, &b)| n | u32::from(b) << (16 - 8 * i));
        for k in 0..4 {
            if k <= chunk.len() {
                out.push(DIGITS[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[test]
fn base64_of_the_rfc_examples() {
    assert_eq!(base64(b""), "");
    assert_eq!(base64(b"f"), "Zg==");
    assert_eq!(base64(b"fo"), "Zm8=");
    assert_eq!(base64(b"foo"), "Zm9v");
    assert_eq!(base64(b"foobar"), "Zm9vYmFy");
}
