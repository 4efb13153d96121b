//! Helpers the examples share: reading `embree-bench --dump-tris` files and the camera and
//! light of a protocol scene.

use glam::{Mat4, Vec3};
use kinetrace_engine::Triangle;

/// Reads a triangle dump: a little-endian `u32` count, then `count * 9` `f32`s.
pub fn read_tris(path: &str) -> Vec<Triangle> {
    let bytes = std::fs::read(path).expect("reading the triangle dump");
    let n = u32::from_le_bytes(bytes[0..4].try_into().unwrap()) as usize;
    let f: Vec<f32> = bytes[4..4 + n * 36]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    f.chunks_exact(9)
        .map(|c| {
            [
                Vec3::new(c[0], c[1], c[2]),
                Vec3::new(c[3], c[4], c[5]),
                Vec3::new(c[6], c[7], c[8]),
            ]
        })
        .collect()
}

/// Camera world matrix, yfov, and light world position.
pub fn camera_and_light(path: &str) -> (Mat4, f32, Vec3) {
    let (doc, _, _) = gltf::import(path).expect("reading the glb");
    let mut cam = None;
    let mut light = None;
    let mut stack: Vec<(gltf::Node, Mat4)> = doc
        .default_scene()
        .or_else(|| doc.scenes().next())
        .unwrap()
        .nodes()
        .map(|n| (n, Mat4::IDENTITY))
        .collect();
    while let Some((node, parent)) = stack.pop() {
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(c) = node.camera()
            && let gltf::camera::Projection::Perspective(p) = c.projection()
        {
            cam = Some((world, p.yfov()));
        }
        if node.light().is_some() {
            light = Some(world.w_axis.truncate());
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    let (m, yfov) = cam.expect("a camera");
    (m, yfov, light.expect("a light"))
}
