//! glTF 2.0 for kinetrace: [`load()`] reads a `.gltf`/`.glb` into a [`GltfScene`] (plain data:
//! shared triangle meshes, the node forest, clips and tracks, camera and point light), and
//! [`GltfScene::spawn`] turns it into entities with bevy_transform hierarchies, engine
//! components and the animation crate's [`AnimatedNode`](kinetrace_animation::AnimatedNode)s.
//!
//! Skinned and morphed primitives get the animation crate's [`Skin`], [`SkinWeights`] and
//! [`MorphTargets`] and a [`PosedVertices`], which its pose system writes each frame in the
//! primitive entity's object space (`world = GlobalTransform · posed`).
//!
//! [`Skin`]: kinetrace_animation::Skin
//! [`SkinWeights`]: kinetrace_animation::SkinWeights
//! [`MorphTargets`]: kinetrace_animation::MorphTargets
//! [`PosedVertices`]: kinetrace_engine::PosedVertices
//!
//! Materials bring their base colour and emissive textures (PNG or JPEG, from the GLB, a data
//! URI or a file beside the glTF, decoded once and shared), samplers and
//! `KHR_texture_transform`, and their alpha mode; meshes their texture coordinate sets and
//! vertex colours. An image that is missing or cannot be decoded is a warning, not an error.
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
mod image;
mod load;
mod material;
mod mesh;
mod scene;
mod skins_morphs;
mod soup;
mod spawn;
mod summary;

pub use error::GltfError;
pub use load::load;
pub use mesh::{PrimitiveData, triangulate};
pub use scene::{GltfScene, NodeData, SkinData};
pub use soup::{MissingView, SoupError, View, load_soup, triangles_of};
pub use spawn::{NodeName, SpawnedScene};
pub use summary::SceneSummary;
