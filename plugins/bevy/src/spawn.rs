//! A glTF file spawned as Bevy holds it: kinetrace's loader reads the file and spawns its
//! nodes (hierarchy, `Transform`s, kinetrace's animation tracks), then each mesh primitive
//! becomes a `Mesh3d` of a Bevy `Mesh` asset (one asset per glTF mesh primitive, shared by
//! its instances; a skinned one with its joint attributes and a `SkinnedMesh`), the camera a `Camera3d` with its perspective `Projection`, the
//! lights `PointLight`, `SpotLight` or `DirectionalLight` (candela x 4π = lumens; lux), the
//! camera's exposure an `Exposure` ([`bevy_exposure`]), so that Bevy's renderer would expose
//! the file as kinetrace does. The bridge then traces them as it
//! traces any Bevy scene, so a file loaded either way is traced the same.
//!
//! A morphing primitive's asset carries its morph targets; its weights stay kinetrace's
//! `MorphWeights` on its node while kinetrace's clips drive them (the bridge then morphs it
//! with those), and become Bevy's `MorphWeights` with `MeshMorphWeights` references when
//! [`crate::play_clips_with_bevy`] hands the clips to Bevy's player. Skinned primitives with
//! more than four influences a vertex stay kinetrace's own (`TraceMesh` with kinetrace's
//! skin). The clips stay kinetrace's (its `AnimatedNode` tracks drive the nodes'
//! `Transform`s and weights) unless [`crate::play_clips_with_bevy`] hands them to Bevy.

use std::collections::HashMap;

use bevy_asset::{Assets, Handle, RenderAssetUsages};
use bevy_camera::{Camera3d, Exposure, PerspectiveProjection, Projection};
use bevy_color::{Color, LinearRgba};
use bevy_ecs::prelude::*;
use bevy_light::{DirectionalLight, PointLight, SpotLight};
use bevy_mesh::skinning::{SkinnedMesh, SkinnedMeshInverseBindposes};
use bevy_mesh::{Indices, Mesh, Mesh3d, PrimitiveTopology, VertexAttributeValues};
use kinetrace_animation::{MorphTargets, PoseCache, Skin, SkinWeights};
use kinetrace_engine::{
    Headlight, LightKind, PosedVertices, TraceCamera, TraceLight, TraceMesh, TriangleMesh,
};
use kinetrace_gltf::{GltfScene, SpawnedScene};

use crate::bevy_morph_targets;

/// Spawns `scene` into `world` as Bevy components and assets (see the module); `world` must
/// hold `Assets<Mesh>` and `Assets<SkinnedMeshInverseBindposes>`.
pub fn spawn_as_bevy(scene: &GltfScene, world: &mut World) -> SpawnedScene {
    let spawned = scene.spawn(world);
    // One asset per primitive's mesh, shared by its instances (their skin data and morph
    // targets are the primitive's, so the same too).
    let mut handles: HashMap<usize, Handle<Mesh>> = HashMap::new();
    for &entity in &spawned.primitives {
        let e = world.entity(entity);
        let Some(mesh) = e.get::<TraceMesh>().cloned() else {
            continue;
        };
        let targets = e.get::<MorphTargets>().cloned();
        let skin = match (e.get::<Skin>(), e.get::<SkinWeights>()) {
            (Some(skin), Some(w)) if w.0.sets() == 1 => Some((skin.clone(), w.0.clone())),
            (None, None) if targets.is_some() || !e.contains::<PosedVertices>() => None,
            _ => continue, // More than four influences a vertex: kinetrace's own.
        };
        let handle = handles
            .entry(mesh.key())
            .or_insert_with(|| {
                let mut m = bevy_mesh(&mesh.0);
                if let Some((_, influences)) = &skin {
                    m.insert_attribute(
                        Mesh::ATTRIBUTE_JOINT_INDEX,
                        VertexAttributeValues::Uint16x4(influences.joints().to_vec()),
                    );
                    m.insert_attribute(Mesh::ATTRIBUTE_JOINT_WEIGHT, influences.weights().to_vec());
                }
                if let Some(targets) = &targets {
                    m.set_morph_targets(bevy_morph_targets(&targets.0, mesh.0.positions.len()));
                }
                world.resource_mut::<Assets<Mesh>>().add(m)
            })
            .clone();
        let mut e = world.entity_mut(entity);
        e.remove::<(
            TraceMesh,
            Skin,
            SkinWeights,
            MorphTargets,
            PosedVertices,
            PoseCache,
        )>()
        .insert(Mesh3d(handle));
        if let Some((skin, _)) = skin {
            let inverse_bindposes = e.world_scope(|world| {
                world
                    .resource_mut::<Assets<SkinnedMeshInverseBindposes>>()
                    .add(SkinnedMeshInverseBindposes::from(skin.inverse_bind.clone()))
            });
            e.insert(SkinnedMesh {
                inverse_bindposes,
                joints: skin.joints,
            });
        }
    }
    let camera = world.entity_mut(spawned.camera).take::<TraceCamera>();
    if let Some(camera) = camera {
        world.entity_mut(spawned.camera).insert((
            Camera3d::default(),
            Projection::Perspective(PerspectiveProjection {
                fov: camera.yfov,
                ..PerspectiveProjection::default()
            }),
            bevy_exposure(camera.exposure),
        ));
    }
    for &entity in &spawned.lights {
        if world.entity(entity).contains::<Headlight>() {
            continue; // Made up by kinetrace: stays its own.
        }
        if let Some(light) = world.entity_mut(entity).take::<TraceLight>() {
            insert_bevy_light(&mut world.entity_mut(entity), &light);
        }
    }
    spawned
}

/// Bevy's `Exposure` for kinetrace's `exposure`: the `ev100` at which Bevy's
/// `2^-ev100 / 1.2 / π` (see [`crate::exposure`]) is `exposure`.
pub fn bevy_exposure(exposure: f32) -> Exposure {
    Exposure {
        ev100: -(1.2 * std::f32::consts::PI * exposure).log2(),
    }
}

/// Bevy's light for kinetrace's `light` (candela x 4π = lumens; lux as it is), on `entity`.
fn insert_bevy_light(entity: &mut EntityWorldMut, light: &TraceLight) {
    let color = Color::LinearRgba(LinearRgba::rgb(light.color.x, light.color.y, light.color.z));
    let lumens = light.intensity * 4.0 * std::f32::consts::PI;
    let range = light.range.unwrap_or(f32::INFINITY);
    match light.kind {
        LightKind::Point => entity.insert(PointLight {
            color,
            intensity: lumens,
            range,
            ..PointLight::default()
        }),
        LightKind::Spot {
            inner_cone,
            outer_cone,
        } => entity.insert(SpotLight {
            color,
            intensity: lumens,
            range,
            inner_angle: inner_cone,
            outer_angle: outer_cone,
            ..SpotLight::default()
        }),
        LightKind::Directional => entity.insert(DirectionalLight {
            color,
            illuminance: light.intensity,
            ..DirectionalLight::default()
        }),
    };
}

/// A Bevy triangle-list mesh of `mesh` (positions, normals, the first two texture
/// coordinate sets and the vertex colours when it has them, u32 indices).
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
    for (set, attribute) in mesh
        .tex_coords
        .iter()
        .zip([Mesh::ATTRIBUTE_UV_0, Mesh::ATTRIBUTE_UV_1])
    {
        let uvs: Vec<[f32; 2]> = set.iter().map(|t| t.to_array()).collect();
        m.insert_attribute(attribute, uvs);
    }
    if let Some(colors) = &mesh.colors {
        let colors: Vec<[f32; 4]> = colors.iter().map(|c| c.to_array()).collect();
        m.insert_attribute(Mesh::ATTRIBUTE_COLOR, colors);
    }
    m.insert_indices(Indices::U32(
        mesh.indices.iter().flatten().copied().collect(),
    ));
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{directional_light, point_light, spot_light};

    /// Each kind of kinetrace light, given to Bevy and read back by the bridge, is itself.
    #[test]
    fn lights_go_to_bevy_and_come_back_the_same() {
        let mut world = World::new();
        let mut spot = TraceLight::spot(25.0, 0.1, 0.4);
        spot.color = glam::Vec3::new(1.0, 0.5, 0.25);
        spot.range = Some(9.0);
        for light in [TraceLight::point(40.0), spot, TraceLight::directional(3.5)] {
            let mut e = world.spawn_empty();
            insert_bevy_light(&mut e, &light);
            let back = if let Some(p) = e.get::<PointLight>() {
                point_light(p)
            } else if let Some(s) = e.get::<SpotLight>() {
                spot_light(s)
            } else {
                directional_light(e.get::<DirectionalLight>().unwrap())
            };
            assert_eq!(back.kind, light.kind);
            assert_eq!((back.color, back.range), (light.color, light.range));
            assert!((back.intensity - light.intensity).abs() <= 1e-6 * light.intensity);
        }
    }

    /// kinetrace's exposure, as Bevy's and back, is itself.
    #[test]
    fn exposures_go_to_bevy_and_come_back_the_same() {
        for e in [1.0, 0.086, 3.5e-4, 20.0] {
            let back = crate::exposure(Some(&bevy_exposure(e)));
            assert!((back - e).abs() <= 1e-5 * e, "{e}: {back}");
        }
    }
}
