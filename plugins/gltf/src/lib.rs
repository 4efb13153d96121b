//! glTF 2.0 for kinetrace: [`load`] reads a `.gltf`/`.glb` into a [`GltfScene`] (plain data:
//! shared triangle meshes, the node forest, clips and tracks, camera and point light), and
//! [`GltfScene::spawn`] turns it into entities with bevy_transform hierarchies, engine
//! components and the animation crate's [`AnimatedNode`](kinetrace_animation::AnimatedNode)s.
//!
//! Skins and morph targets are counted but not applied yet: such meshes are drawn in bind
//! pose (base positions, the node's own transform).
//!
//! ```no_run
//! use bevy_app::App;
//! use kinetrace_animation::AnimationPlugin;
//! use kinetrace_engine::EnginePlugin;
//!
//! let scene = kinetrace_gltf::load("assets/toys.glb".as_ref()).unwrap();
//! println!("{}", scene.summary());
//! let mut app = App::new();
//! app.add_plugins((EnginePlugin, AnimationPlugin));
//! let spawned = scene.spawn(app.world_mut());
//! app.update();
//! # let _ = spawned;
//! ```

mod accessor;
mod animation;
mod document;
mod error;
mod load;
mod mesh;
mod scene;
mod spawn;
mod summary;

pub use error::GltfError;
pub use load::load;
pub use mesh::{PrimitiveData, triangulate};
pub use scene::{GltfScene, NodeData};
pub use spawn::{NodeName, SpawnedScene};
pub use summary::SceneSummary;
