//! A glTF file spawned as Bevy holds it: kinetrace's loader reads the file and spawns its
//! nodes (hierarchy, `Transform`s, kinetrace's animation tracks), then each rigid mesh
//! primitive becomes a `Mesh3d` of a Bevy `Mesh` asset (one asset per glTF mesh primitive,
//! shared by its instances), the camera a `Camera3d` with its perspective `Projection`, the
//! point light a `PointLight` (candela x 4π = lumens). The bridge then traces them as it
//! traces any Bevy scene, so a file loaded either way is traced the same.
//!
//! Skinned and morphing primitives stay kinetrace's own (`TraceMesh` with kinetrace's skin or
//! morph targets, posed by kinetrace's skinning): Bevy's `SkinnedMesh` and morph weights are
//! not bridged yet.

use std::collections::HashMap;

use bevy_asset::{Assets, Handle, RenderAssetUsages};
use bevy_camera::{Camera3d, PerspectiveProjection, Projection};
use bevy_color::{Color, LinearRgba};
use bevy_ecs::prelude::*;
use bevy_light::PointLight;
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology};
use kinetrace_animation::{MorphTargets, Skin};
use kinetrace_engine::{
    Headlight, PosedVertices, TraceCamera, TraceMesh, TracePointLight, TriangleMesh,
};
use kinetrace_gltf::{GltfScene, SpawnedScene};

/// Spawns `scene` into `world` as Bevy components and assets (see the module); `world` must
/// hold `Assets<Mesh>`.
pub fn spawn_as_bevy(scene: &GltfScene, world: &mut World) -> SpawnedScene {
    let spawned = scene.spawn(world);
    let mut handles: HashMap<usize, Handle<Mesh>> = HashMap::new();
    for &entity in &spawned.primitives {
        let e = world.entity(entity);
        let deforms =
            e.contains::<Skin>() || e.contains::<MorphTargets>() || e.contains::<PosedVertices>();
        let Some(mesh) = e.get::<TraceMesh>().cloned().filter(|_| !deforms) else {
            continue;
        };
        let handle = handles
            .entry(mesh.key())
            .or_insert_with(|| world.resource_mut::<Assets<Mesh>>().add(bevy_mesh(&mesh.0)))
            .clone();
        world
            .entity_mut(entity)
            .remove::<TraceMesh>()
            .insert(Mesh3d(handle));
    }
    let camera = world.entity_mut(spawned.camera).take::<TraceCamera>();
    if let Some(camera) = camera {
        world.entity_mut(spawned.camera).insert((
            Camera3d::default(),
            Projection::Perspective(PerspectiveProjection {
                fov: camera.yfov,
                ..PerspectiveProjection::default()
            }),
        ));
    }
    if !world.entity(spawned.light).contains::<Headlight>()
        && let Some(light) = world.entity_mut(spawned.light).take::<TracePointLight>()
    {
        world.entity_mut(spawned.light).insert(PointLight {
            color: Color::LinearRgba(LinearRgba::rgb(light.color.x, light.color.y, light.color.z)),
            intensity: light.intensity * 4.0 * std::f32::consts::PI,
            range: light.range.unwrap_or(f32::INFINITY),
            ..PointLight::default()
        });
    }
    spawned
}

/// A Bevy triangle-list mesh of `mesh` (positions, normals when it has them, u32 indices).
pub fn bevy_mesh(mesh: &TriangleMesh) -> Mesh {
    let mut m = Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    );
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    m.insert_attribute(Mesh::ATTRIBUTE_POSITION, positions);
    if let Some(normals) = &mesh.normals {
        let normals: Vec<[f32; 3]> = normals.iter().map(|n| n.to_array()).collect();
        m.insert_attribute(Mesh::ATTRIBUTE_NORMAL, normals);
    }
    m.insert_indices(Indices::U32(
        mesh.indices.iter().flatten().copied().collect(),
    ));
    m
}
