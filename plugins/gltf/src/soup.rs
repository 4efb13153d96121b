//! A loaded scene as one world-space triangle soup at a frame, with its camera and first
//! light: what a structure's own measurements and the benches trace, without the ECS
//! frame around them. The triangles come in the benchmark harness's dump order (depth-first
//! from the roots, primitives in mesh order, triangles in index order) and equal its
//! `--dump-tris` output (the loader's `tests/embree.rs` compares them).

use bevy_app::App;
use bevy_transform::components::GlobalTransform;
use glam::{Affine3A, Vec3};
use kinetrace_animation::AnimationPlugin;
use kinetrace_engine::{EnginePlugin, FrameClock, PosedVertices, TraceMesh, Triangle};

use crate::{GltfScene, SpawnedScene};

/// The scene's camera (world transform at rest, looking down its `-z`, and vertical field
/// of view) and the world position of its first light at rest.
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// Camera world transform.
    pub camera: Affine3A,
    /// Vertical field of view, radians.
    pub yfov: f32,
    /// The first light's position (the origin for a directional light's node).
    pub light: Vec3,
}

/// Why [`load_soup`] has no triangles to give.
#[derive(Debug, thiserror::Error)]
pub enum SoupError {
    /// The file did not load.
    #[error(transparent)]
    Load(#[from] crate::GltfError),
    /// It loaded but draws no triangle at that frame.
    #[error("{file}: no triangles at frame {frame}")]
    Empty {
        /// The file.
        file: String,
        /// The frame asked for.
        frame: u64,
    },
}

/// Loads the glTF file at `path` and its world-space triangles at `frame`
/// ([`GltfScene::world_triangles`]), refusing a scene that draws none.
pub fn load_soup(
    path: &std::path::Path,
    frame: u64,
) -> Result<(GltfScene, Vec<Triangle>), SoupError> {
    let scene = crate::load(path)?;
    let tris = scene.world_triangles(frame);
    if tris.is_empty() {
        return Err(SoupError::Empty {
            file: path.display().to_string(),
            frame,
        });
    }
    Ok((scene, tris))
}

/// Why a scene has no [`View`]: the file and what it lacks.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {what}; it is traced from the file's camera and lit by its first light")]
pub struct MissingView {
    /// The file.
    pub file: String,
    /// What it lacks.
    pub what: &'static str,
}

impl GltfScene {
    /// World-space triangles of `frame` (at the file's frame rate, the protocol's 60 fps):
    /// the scene spawned into an app with the engine's and animation's plugins, posed, and
    /// every primitive's posed vertices (or mesh) moved by its `GlobalTransform`.
    pub fn world_triangles(&self, frame: u64) -> Vec<Triangle> {
        let mut app = App::new();
        app.add_plugins((EnginePlugin, AnimationPlugin));
        app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
        let spawned = self.spawn(app.world_mut());
        app.world_mut().resource_mut::<FrameClock>().frame = frame;
        app.update();
        triangles_of(&app, &spawned)
    }

    /// The camera and first light at rest, or what the file lacks.
    pub fn view(&self) -> Result<View, MissingView> {
        let missing = |what| MissingView {
            file: self.path.display().to_string(),
            what,
        };
        let world = self.rest_world();
        let cam = self.camera_node().ok_or(missing("has no camera"))?;
        let light = *self.light_nodes().first().ok_or(missing("has no light"))?;
        let outside = || missing("has its camera or light outside the scene");
        Ok(View {
            camera: world[cam].ok_or_else(outside)?,
            yfov: self.nodes[cam].camera.ok_or_else(outside)?,
            light: world[light].ok_or_else(outside)?.translation.into(),
        })
    }
}

/// The drawn world-space triangles of `spawned` as `app` holds them now: posed vertices
/// where an entity has them, else its mesh, times its `GlobalTransform`.
pub fn triangles_of(app: &App, spawned: &SpawnedScene) -> Vec<Triangle> {
    let world = app.world();
    let mut out = Vec::new();
    for &entity in &spawned.primitives {
        let (Some(mesh), Some(at)) = (
            world.get::<TraceMesh>(entity),
            world.get::<GlobalTransform>(entity),
        ) else {
            continue;
        };
        let affine = at.affine();
        let triangles = match world.get::<PosedVertices>(entity) {
            Some(posed) => posed.triangles(&mesh.0),
            None => mesh.0.triangles(),
        };
        out.extend(
            triangles
                .into_iter()
                .map(|t| t.map(|p| affine.transform_point3(p))),
        );
    }
    out
}
