//! Helpers shared by the system-level tests.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use std::path::PathBuf;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec2, Vec3};
use kinetrace::prelude::*;

/// A file in the repository's `assets/`.
pub fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets")
        .join(name)
}

/// A unit square in the z = 0 plane, centred on the origin, as two triangles.
pub fn square() -> TraceMesh {
    TraceMesh::new(TriangleMesh {
        name: "square".into(),
        positions: vec![
            Vec3::new(-0.5, -0.5, 0.0),
            Vec3::new(0.5, -0.5, 0.0),
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(-0.5, 0.5, 0.0),
        ],
        normals: None,
        indices: vec![[0, 1, 2], [0, 2, 3]],
        ..Default::default()
    })
}

/// A quad over `[-1, 1]^2` at z = 0 facing +Z, corners top left, top right, bottom right,
/// bottom left, with texture coordinate set 0 `uvs` at those corners.
pub fn quad(uvs: [Vec2; 4]) -> TriangleMesh {
    TriangleMesh {
        name: "quad".into(),
        positions: vec![
            Vec3::new(-1.0, 1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(-1.0, -1.0, 0.0),
        ],
        indices: vec![[0, 3, 2], [0, 2, 1]],
        tex_coords: vec![uvs.to_vec()],
        ..Default::default()
    }
}

/// Every ordered pair of structure kinds once, on consecutive frames, from the BVH back to it.
pub const SWITCHES: [AccelKind; 7] = [
    AccelKind::Bvh,
    AccelKind::Grid,
    AccelKind::KdTree,
    AccelKind::Bvh,
    AccelKind::KdTree,
    AccelKind::Grid,
    AccelKind::Bvh,
];

/// The bundled `scene` in an app with every plugin but shading, a 40 x 32 image, structures
/// chosen by `mode`.
pub fn scene_app(scene: &str, mode: AccelMode) -> App {
    let settings = RenderSettings {
        width: 40,
        height: 32,
        tile: 8,
        ..RenderSettings::default()
    };
    let mut sa =
        kinetrace::scene_app(&asset(scene), settings, kinetrace::Stages::TraceOnly).unwrap();
    sa.app.world_mut().resource_mut::<AccelSettings>().mode = mode;
    sa.app
}

/// Runs animation frame `f` and returns what it traced and counted.
pub fn frame(app: &mut App, f: u64) -> (TraceResult, FrameStats) {
    app.world_mut().resource_mut::<FrameClock>().frame = f;
    app.update();
    let w = app.world();
    (
        w.resource::<TraceResult>().clone(),
        w.resource::<FrameStats>().clone(),
    )
}

/// An app with every plugin, a small image, a camera at z = 5 looking down -Z and a light
/// beside it.
pub fn small_app(size: u32) -> App {
    let mut app = App::new();
    app.add_plugins(kinetrace::KinetracePlugins);
    app.insert_resource(RenderSettings {
        width: size,
        height: size,
        tile: 4,
        shadows: true,
        ..RenderSettings::default()
    });
    app.world_mut().spawn((
        TraceCamera {
            yfov: 0.9,
            ..TraceCamera::default()
        },
        Transform::from_xyz(0.0, 0.0, 5.0),
    ));
    app.world_mut()
        .spawn((TraceLight::default(), Transform::from_xyz(1.0, 2.0, 5.0)));
    app
}

/// Spawns a square at `at`, facing the camera.
pub fn spawn_square(app: &mut App, at: Vec3) -> Entity {
    app.world_mut()
        .spawn((
            square(),
            TraceMaterial::default(),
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

/// Same triangle and entity per pixel, distances within 1e-4 relative, the same lights and
/// each light's shadow answers on all but `shadow_slack` pixels (a shadow ray starts where its primary hit is, so a last-bit
/// difference in `t` can flip a grazing one). Panics naming `what` and the first pixel that
/// differs; returns the pixels hit.
pub fn agree(what: &str, want: &TraceResult, got: &TraceResult, shadow_slack: usize) -> usize {
    assert_eq!(
        (want.width, want.height),
        (got.width, got.height),
        "{what}: image size"
    );
    let mut hits = 0;
    for (i, (x, y)) in want.primary.iter().zip(&got.primary).enumerate() {
        match (x, y) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                hits += 1;
                assert_eq!(
                    (x.prim, x.entity),
                    (y.prim, y.entity),
                    "{what}: pixel {i}: triangle and entity"
                );
                assert!(
                    (x.t - y.t).abs() <= 1e-4 * x.t.abs().max(1.0),
                    "{what}: pixel {i}: t {} vs {}",
                    x.t,
                    y.t
                );
            }
            _ => panic!("{what}: pixel {i}: {x:?} vs {y:?}"),
        }
    }
    assert_eq!(want.lights.len(), got.lights.len(), "{what}: lights");
    for k in 0..want.lights.len().max(1) {
        let (w, g) = (want.occluded_by(k), got.occluded_by(k));
        assert_eq!(w.len(), g.len(), "{what}: light {k}: shadow answers");
        let flips = w.iter().zip(g).filter(|(x, y)| x != y).count();
        assert!(
            flips <= shadow_slack,
            "{what}: light {k}: {flips} shadow answers differ (of {} occluded)",
            w.iter().filter(|&&o| o).count()
        );
    }
    hits
}

/// Every mesh entity's world-space triangles as one brute-force soup, with which entity each
/// triangle comes from.
pub struct WorldSoup {
    /// The triangles, entity after entity.
    pub triangles: BruteForce,
    /// (first triangle, entity) of each entity, in soup order.
    pub owners: Vec<(u32, Entity)>,
    /// The box around every vertex placed (the protocol's shadow offset is taken from it).
    pub vertex_bounds: Aabb,
}

impl WorldSoup {
    /// The world's mesh entities placed by their `GlobalTransform`s: posed as drawn this
    /// frame, or (`posed` false) in their meshes' own positions.
    pub fn of(world: &mut World, posed: bool) -> Self {
        use bevy_transform::components::GlobalTransform;
        let mut soup = Self {
            triangles: BruteForce::default(),
            owners: Vec::new(),
            vertex_bounds: Aabb::EMPTY,
        };
        let mut q = world.query::<(Entity, &TraceMesh, Option<&PosedVertices>, &GlobalTransform)>();
        for (entity, mesh, pose, g) in q.iter(world) {
            let m = &mesh.0;
            let pose = pose.filter(|p| posed && p.positions.len() == m.positions.len());
            let (triangles, positions) = match pose {
                Some(p) => (p.triangles(m), &p.positions),
                None => (m.triangles(), &m.positions),
            };
            let affine = g.affine();
            soup.vertex_bounds = soup.vertex_bounds.union(Aabb::from_points(
                positions.iter().map(|&p| affine.transform_point3(p)),
            ));
            soup.owners
                .push((soup.triangles.triangles().len() as u32, entity));
            soup.triangles.push_transformed(&triangles, &affine);
        }
        soup
    }

    /// The entity soup triangle `prim` comes from, and its index in that entity's mesh.
    pub fn owner(&self, prim: u32) -> (Entity, u32) {
        let k = self.owners.partition_point(|&(first, _)| first <= prim) - 1;
        (self.owners[k].1, prim - self.owners[k].0)
    }
}

/// The frame the app's trace stage saw, traced again by brute force over every mesh entity's
/// world-space triangles (its posed ones where it deforms), with the protocol's primary and
/// shadow rays at the app's image size. Hits name the entity and its own triangle, as the
/// structures' do. Call it after `app.update()`: it reads the world as that frame left it.
pub fn brute_force_frame(app: &mut App) -> TraceResult {
    use bevy_transform::components::GlobalTransform;
    use kinetrace::trace::{ShadowSource, View, shadow_tnear};

    let settings = app.world().resource::<RenderSettings>().clone();
    let world = app.world_mut();
    let soup = WorldSoup::of(world, true);
    let (reference, bounds) = (&soup.triangles, soup.vertex_bounds);
    let owner = |hit: Hit| {
        let (entity, prim) = soup.owner(hit.prim);
        Hit {
            prim,
            entity,
            ..hit
        }
    };
    let (w, h) = (settings.width, settings.height);
    let mut out = TraceResult {
        width: w,
        height: h,
        primary: vec![None; (w * h) as usize],
        occluded: vec![false; (w * h) as usize],
        lights: Vec::new(),
        occluded_more: Vec::new(),
        eye: Vec3::ZERO,
        exposure: 1.0,
        spp_edge: 1,
    };
    let mut cams = world.query::<(&TraceCamera, &GlobalTransform)>();
    let Some((cam, g)) = cams.iter(world).next() else {
        return out;
    };
    let view = View::new(&g.affine(), cam.yfov, w, h);
    out.eye = view.origin;
    out.exposure = cam.exposure;
    let mut lights = world.query::<(Entity, &TraceLight, &GlobalTransform)>();
    let mut placed: Vec<_> = lights
        .iter(world)
        .map(|(e, l, g)| (e, l.placed(&g.affine())))
        .collect();
    placed.sort_by_key(|&(e, _)| e);
    out.lights = placed.into_iter().map(|(_, l)| l).collect();
    let more = out.lights.len().saturating_sub(1);
    out.occluded_more = vec![vec![false; (w * h) as usize]; more];
    let sources: Vec<ShadowSource> = out
        .lights
        .iter()
        .map(|l| ShadowSource::of(l, &bounds))
        .collect();
    let tnear = shadow_tnear(&bounds);
    let mut stats = TraversalStats::default();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let Some(hit) = reference.intersect(&view.ray(x, y), &mut stats) else {
                continue;
            };
            out.primary[i] = Some(owner(hit));
            if !settings.shadows {
                continue;
            }
            for (k, source) in sources.iter().enumerate() {
                let ray = source.ray(view.origin, view.dir(x, y), hit.t, tnear);
                let o = reference.occluded(&ray, &mut stats);
                match k {
                    0 => out.occluded[i] = o,
                    k => out.occluded_more[k - 1][i] = o,
                }
            }
        }
    }
    out
}

/// The names of the files in `dir`, sorted.
pub fn files_in(dir: &std::path::Path) -> Vec<String> {
    let mut names: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A command's standard output and error, together.
pub fn text(o: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}
