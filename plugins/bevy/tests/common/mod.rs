//! The headless Bevy app the bridge's tests run in, and what they compare frames with.

#![allow(dead_code, reason = "each test binary uses a different subset")]

use bevy_app::{App, PluginsState, TaskPoolPlugin};
use bevy_asset::{AssetApp, AssetPlugin, Assets, Handle};
use bevy_camera::Camera3d;
use bevy_ecs::prelude::*;
use bevy_image::Image;
use bevy_light::PointLight;
use bevy_mesh::morph::{MeshMorphWeights, MorphWeights};
use bevy_mesh::skinning::SkinnedMeshInverseBindposes;
use bevy_mesh::{Mesh, Mesh3d, VertexAttributeValues};
use bevy_transform::TransformPlugin;
use bevy_transform::components::GlobalTransform;
use glam::Vec3;
use kinetrace::prelude::*;
use kinetrace::trace::{View, shadow_ray, shadow_tnear};
use kinetrace_bevy::BevyBridgePlugin;

/// A Bevy app without a window: Bevy's task pools, assets (meshes, images, skins' bind poses)
/// and transforms, `more` (Bevy's time and animation, a game's systems), kinetrace's plugins
/// and the bridge, rendering at `settings`; finished as Bevy's runner finishes an app.
pub fn headless(settings: RenderSettings, more: impl FnOnce(&mut App)) -> App {
    let mut app = App::new();
    app.add_plugins((
        TaskPoolPlugin::default(),
        AssetPlugin::default(),
        TransformPlugin,
    ));
    app.init_asset::<Mesh>()
        .init_asset::<Image>()
        .init_asset::<SkinnedMeshInverseBindposes>();
    more(&mut app);
    app.add_plugins((kinetrace::KinetracePlugins, BevyBridgePlugin));
    app.insert_resource(settings);
    while app.plugins_state() == PluginsState::Adding {}
    app.finish();
    app.cleanup();
    app
}

/// A bundled scene of the repository's `assets/`.
pub fn asset(name: &str) -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets")
        .join(name)
}

/// The small image the scene tests trace.
pub fn settings() -> RenderSettings {
    RenderSettings {
        width: 48,
        height: 40,
        tile: 8,
        ..RenderSettings::default()
    }
}

/// Per mesh entity of `spawned`, its primitive's index in the scene (entities differ between
/// two apps that spawn the same file; primitives do not).
pub fn primitive_index(
    spawned: &kinetrace::gltf::SpawnedScene,
) -> std::collections::HashMap<bevy_ecs::entity::Entity, usize> {
    spawned
        .primitives
        .iter()
        .enumerate()
        .map(|(i, &e)| (e, i))
        .collect()
}

/// Checks that `got` hits what `want` hits, pixel by pixel: the same `key` (which object and
/// triangle, as each app names them) and distances within `rel_t`. Returns the pixels hit.
pub fn same_hits<K: PartialEq + std::fmt::Debug>(
    what: &str,
    want: &TraceResult,
    got: &TraceResult,
    rel_t: f32,
    key_want: impl Fn(&Hit) -> K,
    key_got: impl Fn(&Hit) -> K,
) -> usize {
    let mut hits = 0;
    for (i, (x, y)) in want.primary.iter().zip(&got.primary).enumerate() {
        match (x, y) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                hits += 1;
                assert_eq!(key_want(x), key_got(y), "{what} pixel {i}");
                assert!(
                    (x.t - y.t).abs() <= rel_t * x.t,
                    "{what} pixel {i}: t {} vs {}",
                    x.t,
                    y.t
                );
            }
            _ => panic!("{what} pixel {i}: {x:?} vs {y:?}"),
        }
    }
    hits
}

/// Brute force over Bevy's own triangles of every `Mesh3d` (morphed by [`morphed`]), placed by
/// their `GlobalTransform`s, with the protocol's rays from the `Camera3d` at Bevy's default
/// field of view and shadow rays to the `PointLight`: per pixel the entity hit and t, and
/// whether it is in shadow.
pub fn reference(app: &mut App, size: u32) -> (Vec<Option<(Entity, f32)>>, Vec<bool>) {
    let world = app.world_mut();
    let mut soup = BruteForce::default();
    let mut owners: Vec<(u32, Entity)> = Vec::new();
    let mut q = world.query::<(Entity, &Mesh3d, &GlobalTransform)>();
    let rows: Vec<(Entity, Handle<Mesh>, GlobalTransform)> = q
        .iter(world)
        .map(|(e, m, g)| (e, m.0.clone(), *g))
        .collect();
    let mut cams = world.query_filtered::<&GlobalTransform, With<Camera3d>>();
    let cam = cams.single(world).unwrap().affine();
    let mut lights = world.query_filtered::<&GlobalTransform, With<PointLight>>();
    let light = lights.single(world).unwrap().translation();
    let world = &*world;
    let meshes = world.resource::<Assets<Mesh>>();
    let mut points = Vec::new();
    for (entity, handle, g) in rows {
        let mesh = meshes.get(&handle).expect("the mesh asset");
        let triangles = morphed(world, entity, mesh);
        owners.push((soup.triangles().len() as u32, entity));
        soup.push_transformed(&triangles, &g.affine());
        points.extend(
            triangles
                .iter()
                .flatten()
                .map(|&p| g.affine().transform_point3(p)),
        );
    }
    let tnear = shadow_tnear(&Aabb::from_points(points));
    let view = View::new(
        &cam,
        bevy_camera::PerspectiveProjection::default().fov,
        size,
        size,
    );
    let mut stats = TraversalStats::default();
    let mut primary = Vec::new();
    let mut occluded = Vec::new();
    for y in 0..size {
        for x in 0..size {
            let hit = soup.intersect(&view.ray(x, y), &mut stats);
            primary.push(hit.map(|h| {
                let k = owners.partition_point(|&(first, _)| first <= h.prim) - 1;
                (owners[k].1, h.t)
            }));
            occluded.push(hit.is_some_and(|h| {
                soup.occluded(&shadow_ray(&view, x, y, h.t, light, tnear), &mut stats)
            }));
        }
    }
    (primary, occluded)
}

/// The triangles of a `Mesh3d` entity's `mesh` as Bevy draws them: Bevy's own `triangles`,
/// or, for a mesh with morph targets and a `MeshMorphWeights`, its positions plus the weighted
/// deltas (Bevy's list holds target after target, a delta per vertex), indexed as a list.
pub fn morphed(world: &World, entity: Entity, mesh: &Mesh) -> Vec<[Vec3; 3]> {
    let weights = match world.get::<MeshMorphWeights>(entity) {
        Some(MeshMorphWeights::Value { weights }) => Some(weights.clone()),
        Some(MeshMorphWeights::Reference(e)) => {
            world.get::<MorphWeights>(*e).map(|w| w.weights().to_vec())
        }
        None => None,
    };
    let (Some(targets), Some(weights)) = (mesh.get_morph_targets(), weights) else {
        return mesh
            .triangles()
            .expect("a triangle mesh")
            .map(|t| t.vertices)
            .collect();
    };
    let Some(VertexAttributeValues::Float32x3(base)) = mesh.attribute(Mesh::ATTRIBUTE_POSITION)
    else {
        panic!("positions");
    };
    let n = base.len();
    let posed: Vec<Vec3> = (0..n)
        .map(|v| {
            let deltas = weights
                .iter()
                .enumerate()
                .map(|(k, w)| *w * targets[k * n + v].position);
            Vec3::from(base[v]) + deltas.sum::<Vec3>()
        })
        .collect();
    let indices: Vec<usize> = mesh.indices().expect("indexed").iter().collect();
    indices
        .chunks_exact(3)
        .map(|t| [posed[t[0]], posed[t[1]], posed[t[2]]])
        .collect()
}

/// This frame (`size` x `size`) against [`reference`]: the same entity and distance on every
/// pixel, shadows on all but one. Returns the pixels each entity covers.
pub fn check_frame(
    app: &mut App,
    size: u32,
    what: &str,
) -> std::collections::HashMap<Entity, usize> {
    let (want, want_occ) = reference(app, size);
    let got = app.world().resource::<TraceResult>().clone();
    let mut covered = std::collections::HashMap::new();
    for (i, (w, g)) in want.iter().zip(&got.primary).enumerate() {
        match (w, g) {
            (None, None) => {}
            (Some((e, t)), Some(h)) => {
                assert_eq!(*e, h.entity, "{what}: pixel {i}");
                assert!(
                    (t - h.t).abs() <= 1e-4 * t.max(1.0),
                    "{what}: pixel {i}: t {t} vs {}",
                    h.t
                );
                *covered.entry(*e).or_default() += 1;
            }
            _ => panic!("{what}: pixel {i}: {w:?} vs {g:?}"),
        }
    }
    let flips = want_occ
        .iter()
        .zip(&got.occluded)
        .filter(|(a, b)| a != b)
        .count();
    assert!(flips <= 1, "{what}: {flips} shadow answers differ");
    covered
}
