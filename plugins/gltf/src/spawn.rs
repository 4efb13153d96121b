//! A [`GltfScene`] into a bevy `World`: one entity per scene node (bevy_transform `Transform`
//! and `ChildOf`), one child entity per mesh primitive (`TraceMesh`, `TraceMaterial`; and for skinned or
//! morphed primitives [`Skin`], [`SkinWeights`], [`MorphTargets`] and a [`PosedVertices`]
//! holding the bind pose until the first update poses it), the camera and point light (made
//! up, with a warning, when the file has none), the animation components and the
//! [`AnimationLibrary`](kinetrace_animation::AnimationLibrary) resource.

use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Affine3A, Vec3};
use kinetrace_animation::{AnimatedNode, MorphTargets, MorphWeights, Skin, SkinWeights};
use kinetrace_engine::{Diagnostics, Headlight, PosedVertices, TraceCamera, TraceLight, TraceMesh};

use crate::{GltfScene, PrimitiveData};

/// Field of view of the camera made for a scene that has none.
const DEFAULT_YFOV: f32 = 0.8;

/// A node's (or a made-up entity's) name, for messages and tools.
#[derive(Component, Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct NodeName(pub String);

/// The entities [`GltfScene::spawn`] made.
#[derive(Clone, Debug)]
pub struct SpawnedScene {
    /// The entity with the `TraceCamera`.
    pub camera: Entity,
    /// The entities with a `TraceLight`, depth-first, or the made-up headlight alone.
    pub lights: Vec<Entity>,
    /// The scene's root nodes.
    pub roots: Vec<Entity>,
    /// Per glTF node, its entity (`None` for nodes outside the scene).
    pub nodes: Vec<Option<Entity>>,
    /// The mesh entities, depth-first from the roots, primitives in mesh order.
    pub primitives: Vec<Entity>,
    /// True when the camera was made up because the file has none.
    pub default_camera: bool,
    /// True when the light is a made-up [`Headlight`].
    pub headlight: bool,
}

impl GltfScene {
    /// Spawns the scene into `world` and inserts its `AnimationLibrary` (all clips playing).
    /// Load warnings and the made-up camera or light are reported in the `Diagnostics`
    /// resource when the world has it.
    pub fn spawn(&self, world: &mut World) -> SpawnedScene {
        let mut warnings = self.warnings.clone();
        let (nodes, primitives) = self.spawn_nodes(world);
        let roots = self.roots.iter().filter_map(|&r| nodes[r]).collect();
        let (camera, camera_world) = self.spawn_camera(world, &nodes, &mut warnings);
        let default_camera = camera_world.is_none();
        let camera_world = camera_world.unwrap_or_else(|| {
            world
                .get::<Transform>(camera)
                .map_or(Affine3A::IDENTITY, Transform::compute_affine)
        });
        let mut lights = Vec::new();
        for n in self.light_nodes() {
            if let (Some(entity), Some(light)) = (nodes[n], self.nodes[n].light) {
                world.entity_mut(entity).insert(light);
                lights.push(entity);
            }
        }
        let headlight = lights.is_empty();
        if headlight {
            warnings.push(format!(
                "{}: no light; a headlight follows the camera",
                self.file_name()
            ));
            lights.push(self.spawn_headlight(world, camera, &camera_world));
        } else if let Some(mut cam) = world.get_mut::<TraceCamera>(camera) {
            cam.exposure = self.rest_exposure();
        }
        world.insert_resource(self.animation_library());
        if let Some(mut diagnostics) = world.get_resource_mut::<Diagnostics>() {
            diagnostics.warnings.extend(warnings);
        }
        SpawnedScene {
            camera,
            lights,
            roots,
            nodes,
            primitives,
            default_camera,
            headlight,
        }
    }

    /// The camera entity, and its rest world transform when it is a scene node (`None` when
    /// it was made up, with a warning).
    fn spawn_camera(
        &self,
        world: &mut World,
        nodes: &[Option<Entity>],
        warnings: &mut Vec<String>,
    ) -> (Entity, Option<Affine3A>) {
        if let Some((n, entity)) = self.camera_node().and_then(|n| Some((n, nodes[n]?))) {
            let yfov = self.nodes[n].camera.unwrap_or(DEFAULT_YFOV);
            world.entity_mut(entity).insert(TraceCamera {
                yfov,
                ..TraceCamera::default()
            });
            let rest = self.rest_world()[n].unwrap_or_default();
            return (entity, Some(rest));
        }
        warnings.push(format!(
            "{}: no perspective camera; a default camera frames the scene",
            self.file_name()
        ));
        (self.spawn_default_camera(world), None)
    }

    /// Node entities (parents first) and their mesh children, depth-first; then the joints
    /// outside the scene, and the skin and morph components of deforming primitives.
    fn spawn_nodes(&self, world: &mut World) -> (Vec<Option<Entity>>, Vec<Entity>) {
        let mut entities = vec![None; self.nodes.len()];
        let mut primitives = Vec::new();
        let mut deforming = Vec::new();
        for (n, parent) in self.depth_first() {
            let id = self.spawn_node(world, n, parent.and_then(|p| entities[p]));
            entities[n] = Some(id);
            let node = &self.nodes[n];
            for primitive in node
                .mesh
                .and_then(|m| self.meshes.get(m))
                .into_iter()
                .flatten()
            {
                let child = world.spawn((
                    TraceMesh(primitive.mesh.clone()),
                    primitive.material.clone(),
                    Transform::IDENTITY,
                    NodeName(primitive.mesh.name.clone()),
                    ChildOf(id),
                ));
                primitives.push(child.id());
                let skinned = node.skin.is_some() && primitive.is_skinned();
                if skinned || primitive.morph_targets() > 0 {
                    deforming.push((child.id(), n, primitive));
                }
            }
        }
        self.spawn_outside_joints(world, &mut entities);
        for (entity, n, primitive) in deforming {
            self.insert_deformation(world, entity, n, primitive, &entities);
        }
        (entities, primitives)
    }

    /// A node's entity: its transform, name, parent, tracks and morph weights.
    fn spawn_node(&self, world: &mut World, n: usize, parent: Option<Entity>) -> Entity {
        let node = &self.nodes[n];
        let mut entity = world.spawn((node.transform, NodeName(node.name.clone())));
        if let Some(parent) = parent {
            entity.insert(ChildOf(parent));
        }
        if !node.tracks.is_empty() {
            entity.insert(AnimatedNode {
                tracks: node.tracks.clone(),
                rest: node.transform,
                rest_weights: node.weights.clone(),
            });
        }
        if !node.weights.is_empty() {
            entity.insert(MorphWeights(node.weights.clone()));
        }
        entity.id()
    }

    /// Joints of drawn skins may lie outside the scene's trees (glTF does not forbid it): their
    /// whole trees are spawned too, without meshes, so that their world matrices exist.
    fn spawn_outside_joints(&self, world: &mut World, entities: &mut [Option<Entity>]) {
        let mut parent = vec![None; self.nodes.len()];
        for (n, node) in self.nodes.iter().enumerate() {
            for &c in &node.children {
                parent[c] = Some(n);
            }
        }
        let used_skins = entities
            .iter()
            .zip(&self.nodes)
            .filter_map(|(e, node)| e.and(node.skin));
        let mut roots: Vec<usize> = used_skins
            .filter_map(|s| self.skins.get(s))
            .flat_map(|skin| skin.joints.iter().copied())
            .filter(|&j| entities.get(j).is_some_and(Option::is_none))
            .filter_map(|j| tree_root(&parent, j))
            .collect();
        roots.sort_unstable();
        roots.dedup();
        for (n, p) in self.depth_first_from(&roots) {
            let id = self.spawn_node(world, n, p.and_then(|p| entities[p]));
            entities[n] = Some(id);
        }
    }

    /// [`Skin`] and [`SkinWeights`] (when the node has a skin), [`MorphTargets`] (when the
    /// primitive has targets), and the bind pose as the initial [`PosedVertices`].
    fn insert_deformation(
        &self,
        world: &mut World,
        entity: Entity,
        n: usize,
        primitive: &PrimitiveData,
        entities: &[Option<Entity>],
    ) {
        let mut e = world.entity_mut(entity);
        let skin = self.nodes[n].skin.and_then(|s| self.skins.get(s));
        if let (Some(skin), Some(influences)) = (skin, &primitive.influences) {
            let joints: Option<Vec<Entity>> = skin
                .joints
                .iter()
                .map(|&j| entities.get(j).copied().flatten())
                .collect();
            if let Some(joints) = joints {
                e.insert((
                    Skin {
                        joints,
                        inverse_bind: skin.inverse_bind.clone(),
                    },
                    SkinWeights(influences.clone()),
                ));
            }
        }
        if primitive.morph_targets() > 0 {
            e.insert(MorphTargets(primitive.targets.clone()));
        }
        e.insert(PosedVertices {
            positions: primitive.mesh.positions.clone(),
            normals: primitive.mesh.normals.clone(),
            tex_coords: Vec::new(),
        });
    }

    /// A camera on the +Z side of the rest bounds, looking at their centre (down -Z), far
    /// enough that their bounding sphere fills the vertical field of view.
    fn spawn_default_camera(&self, world: &mut World) -> Entity {
        let (center, radius) = if self.bounds.is_empty() {
            (Vec3::ZERO, 1.0)
        } else {
            let radius = 0.5 * self.bounds.diagonal();
            (
                self.bounds.center(),
                if radius > 0.0 { radius } else { 1.0 },
            )
        };
        let distance = radius / (0.5 * DEFAULT_YFOV).sin();
        let transform = Transform::from_translation(center + Vec3::Z * distance);
        world
            .spawn((
                transform,
                TraceCamera {
                    yfov: DEFAULT_YFOV,
                    ..TraceCamera::default()
                },
                NodeName("default camera".to_owned()),
            ))
            .id()
    }

    /// The exposure that shows the scene's centre, lit by every light at rest, as a light of
    /// irradiance 1 is shown: 1 / that irradiance (its mean over red, green and blue), or 1
    /// when nothing lights it.
    pub fn rest_exposure(&self) -> f32 {
        let center = if self.bounds.is_empty() {
            Vec3::ZERO
        } else {
            self.bounds.center()
        };
        let rest = self.rest_world();
        let e: Vec3 = self
            .light_nodes()
            .into_iter()
            .filter_map(|n| Some(self.nodes[n].light?.placed(&rest[n]?).toward(center).1))
            .sum();
        let mean = (e.x + e.y + e.z) / 3.0;
        if mean.is_finite() && mean > 0.0 {
            1.0 / mean
        } else {
            1.0
        }
    }

    /// A white point light at the camera, as its child, bright enough to give irradiance 1 at
    /// the centre of the scene (intensity = distance², inverse-square falloff).
    fn spawn_headlight(
        &self,
        world: &mut World,
        camera: Entity,
        camera_world: &Affine3A,
    ) -> Entity {
        let center = if self.bounds.is_empty() {
            Vec3::ZERO
        } else {
            self.bounds.center()
        };
        let distance = Vec3::from(camera_world.translation)
            .distance(center)
            .max(1e-3);
        world
            .spawn((
                TraceLight::point(distance * distance),
                Headlight,
                Transform::IDENTITY,
                NodeName("headlight".to_owned()),
                ChildOf(camera),
            ))
            .id()
    }
}

/// The root of `node`'s tree, `None` when its parents form a cycle (which no scene root
/// reaches, so the loader lets it through).
fn tree_root(parent: &[Option<usize>], mut node: usize) -> Option<usize> {
    for _ in 0..parent.len() {
        match parent[node] {
            Some(p) => node = p,
            None => return Some(node),
        }
    }
    None
}
