//! What kinetrace's criterion benches share: the bundled scenes (loaded through
//! `kinetrace_gltf`, as the product loads them) and the protocol's primary rays.
//!
//! ```text
//! cargo bench -p kinetrace_benches                 # build, refit, traverse, frame, shade
//! cargo bench -p kinetrace_benches --bench traverse -- bunny
//! ```
//!
//! The benches answer "did this change make X faster or slower" on one machine; the
//! comparisons with Embree and the published tables come from `kinetrace bench` and
//! `scripts/` (BENCHMARKS.md).

use std::path::PathBuf;

use glam::Vec3;
use kinetrace_engine::{PACKET_RAYS, Ray, RayPacket, Triangle};
use kinetrace_gltf::{GltfScene, View};

/// A file of the repository's `assets/`.
pub fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../assets")
        .join(name)
}

/// An app over the bundled scene `name` (`name.glb`) with every plugin up to tracing,
/// shadows on and the clock fixed, its first frame (which builds every structure) done.
///
/// # Panics
///
/// If the file does not load.
pub fn traced_app(name: &str) -> kinetrace::SceneApp {
    use kinetrace::engine::{ClockSource, FrameClock, RenderSettings};
    let path = asset(&format!("{name}.glb"));
    let settings = RenderSettings {
        shadows: true,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(&path, settings, kinetrace::Stages::TraceOnly)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    sa.app.world_mut().resource_mut::<FrameClock>().source = ClockSource::Fixed;
    sa.app.update();
    sa
}

/// A bundled scene, loaded.
///
/// # Panics
///
/// If the file does not load (the benches run on the repository's own assets).
pub fn scene(name: &str) -> GltfScene {
    let path = asset(name);
    kinetrace_gltf::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A scene's world-space triangles at `frame` and its camera and light.
///
/// # Panics
///
/// If the scene does not load, draws nothing, or has no camera or light (every bundled
/// protocol scene has both).
pub fn soup(name: &str, frame: u64) -> (Vec<Triangle>, View) {
    let (s, tris) =
        kinetrace_gltf::load_soup(&asset(name), frame).unwrap_or_else(|e| panic!("{e}"));
    let view = s.view().unwrap_or_else(|e| panic!("{e}"));
    (tris, view)
}

/// The protocol's primary rays of a `size x size` image, one [`RayPacket`] per `edge x edge`
/// tile (row-major inside the tile), as the trace stage makes them.
pub fn primary_packets(view: &View, size: u32, edge: u32) -> Vec<Box<RayPacket>> {
    assert!(
        (edge * edge) as usize <= PACKET_RAYS,
        "a tile fits a packet"
    );
    let tan = (0.5 * view.yfov).tan();
    let eye: Vec3 = view.camera.translation.into();
    let mut out = Vec::new();
    for ty in (0..size).step_by(edge as usize) {
        for tx in (0..size).step_by(edge as usize) {
            let mut rays = Vec::new();
            for y in ty..(ty + edge).min(size) {
                for x in tx..(tx + edge).min(size) {
                    let u = (2.0 * (x as f32 + 0.5) / size as f32 - 1.0) * tan;
                    let v = (1.0 - 2.0 * (y as f32 + 0.5) / size as f32) * tan;
                    let d = view.camera.transform_vector3(Vec3::new(u, v, -1.0));
                    rays.push(Ray::infinite(eye, d.normalize()));
                }
            }
            out.push(RayPacket::from_rays(&rays));
        }
    }
    out
}
