//! Helpers shared by the system-level tests.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::PathBuf;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace::prelude::*;

/// A file in the repository's `assets/`.
pub fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

/// A unit square in the z = 0 plane, centred on the origin, as two triangles.
pub fn square() -> Mesh {
    Mesh::new(TriangleMesh {
        name: "square".into(),
        positions: vec![
            Vec3::new(-0.5, -0.5, 0.0),
            Vec3::new(0.5, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(-0.5, 0.5, 0.0),
        ],
        normals: None,
        indices: vec![[0, 1, 2], [0, 2, 3]],
    })
}

/// An app with every plugin, a small image, a camera at z = 5 looking down -Z and a light
/// beside it.
pub fn small_app(size: u32) -> App {
    let mut app = App::new();
    app.add_plugins(kinetrace::DefaultPlugins);
    app.insert_resource(RenderSettings {
        width: size,
        height: size,
        tile: 4,
        shadows: true,
        ..RenderSettings::default()
    });
    app.world_mut()
        .spawn((Camera { yfov: 0.9 }, Transform::from_xyz(0.0, 0.0, 5.0)));
    app.world_mut()
        .spawn((PointLight::default(), Transform::from_xyz(1.0, 2.0, 5.0)));
    app
}

/// Spawns a square at `at`, facing the camera.
pub fn spawn_square(app: &mut App, at: Vec3) -> Entity {
    app.world_mut()
        .spawn((
            square(),
            Material::default(),
            Transform::from_translation(at).with_rotation(Quat::IDENTITY),
        ))
        .id()
}

/// The primary hit of the centre pixel of the last frame.
pub fn centre_hit(app: &App) -> Option<Hit> {
    let r = app.world().resource::<TraceResult>();
    r.primary[(r.height / 2 * r.width + r.width / 2) as usize]
}

/// A glTF binary (.glb) from its JSON chunk and binary chunk.
pub fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut b = bin.to_vec();
    while !b.len().is_multiple_of(4) {
        b.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + b.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(b.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b);
    out
}

/// A one-triangle scene with the given positions and indices; with a camera and a point
/// light when asked.
pub fn triangle_glb(
    positions: [[f32; 3]; 3],
    indices: [u16; 3],
    camera: bool,
    light: bool,
) -> Vec<u8> {
    let mut bin = Vec::new();
    for p in positions.iter().flatten() {
        bin.extend_from_slice(&p.to_le_bytes());
    }
    for i in indices {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    bin.extend_from_slice(&[0, 0]);
    let finite: Vec<[f32; 3]> = positions
        .iter()
        .map(|p| p.map(|c| if c.is_finite() { c } else { 0.0 }))
        .collect();
    let min: Vec<f32> = (0..3)
        .map(|k| finite.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min))
        .collect();
    let max: Vec<f32> = (0..3)
        .map(|k| {
            finite
                .iter()
                .map(|p| p[k])
                .fold(f32::NEG_INFINITY, f32::max)
        })
        .collect();
    let mut nodes = vec![serde_json::json!({ "mesh": 0 })];
    let mut roots = vec![0];
    if camera {
        nodes.push(serde_json::json!({ "camera": 0, "translation": [0.25, 0.25, 3.0] }));
        roots.push(nodes.len() - 1);
    }
    if light {
        nodes.push(serde_json::json!({ "translation": [0.0, 2.0, 3.0], "extensions": { "KHR_lights_punctual": { "light": 0 } } }));
        roots.push(nodes.len() - 1);
    }
    let json = serde_json::json!({
        "asset": { "version": "2.0" },
        "extensionsUsed": ["KHR_lights_punctual"],
        "extensions": { "KHR_lights_punctual": { "lights": [{ "type": "point", "intensity": 10.0 }] } },
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "cameras": [{ "type": "perspective", "perspective": { "yfov": 0.8, "aspectRatio": 1.0, "znear": 0.01 } }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1 }] }],
        "buffers": [{ "byteLength": bin.len() }],
        "bufferViews": [
            { "buffer": 0, "byteOffset": 0, "byteLength": 36 },
            { "buffer": 0, "byteOffset": 36, "byteLength": 6 }
        ],
        "accessors": [
            { "bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": min, "max": max },
            { "bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR" }
        ]
    });
    glb(&json, &bin)
}
