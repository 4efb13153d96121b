//! kinetrace inside a Bevy game: [`BevyBridgePlugin`] traces what the Bevy app already holds.
//!
//! | Bevy | kinetrace | when |
//! | --- | --- | --- |
//! | `Mesh3d` + `Assets<Mesh>` | [`TraceMesh`](kinetrace_engine::TraceMesh), one per asset (shared by the entities of a handle) | new or changed `Mesh3d`, an asset's `Modified` event |
//! | `Camera3d` + perspective `Projection` + `Exposure` | [`TraceCamera`](kinetrace_engine::TraceCamera) (same vertical fov; exposure `2^-ev100 / 1.2 / π`, Bevy's default without one) | new, or a changed `Projection`, `Camera` or `Exposure` |
//! | `SkinnedMesh` + `SkinnedMeshInverseBindposes` | kinetrace's `Skin`, `SkinWeights`, `PosedVertices`: posed on the CPU by kinetrace's skinning from the joints' transforms | new or changed |
//! | a `Mesh`'s morph targets, `MeshMorphWeights` / `MorphWeights` | kinetrace's `MorphTargets` (per asset) and `MorphWeights` (per entity): morphed on the CPU with the skin | new or changed asset; weights when they differ |
//! | `PointLight`, `SpotLight`, `DirectionalLight` | [`TraceLight`](kinetrace_engine::TraceLight) (lumens / 4π = candela; lux) | new or changed |
//! | `Transform`, `GlobalTransform`, `ChildOf` | used as they are (Bevy's `AnimationPlayer` runs before kinetrace's `Stage::Animate`) | |
//!
//! The frame traced and shaded is copied into an `Image` asset, [`TracedImage`], which the
//! game can show or save. The bridge runs in `PostUpdate` after Bevy's asset events and
//! before kinetrace's `Stage::Animate`, so that a mesh spawned, changed or despawned by a game
//! system shows in that same frame. What it does not bring in yet: Bevy's materials (`StandardMaterial` lives in
//! bevy_pbr, which this toolchain cannot build: meshes are traced with
//! [`TraceMaterial`](kinetrace_engine::TraceMaterial)'s default unless the game adds one).

mod clips;
mod error;
mod image;
mod mesh;
mod morph;
mod skin;
mod spawn;
mod view;

pub use clips::play_clips_with_bevy;
pub use error::BridgeError;
pub use image::{TracedImage, image_of};
pub use mesh::{BridgedMeshes, FromMesh3d, triangle_mesh};
pub use morph::{BridgedMorphs, FromMorphTargets, bevy_morph_targets, morph_targets};
pub use skin::{BridgedSkins, joint_influences};
pub use spawn::{bevy_exposure, bevy_mesh, spawn_as_bevy};
pub use view::{FromBevy, directional_light, exposure, point_light, spot_light};

use bevy_app::prelude::*;
use bevy_asset::{AssetEvent, AssetEventSystems};
use bevy_ecs::prelude::*;
use kinetrace_engine::{Diagnostics, Stage};

/// The bridge's systems, in `PostUpdate` between Bevy's asset events and `Stage::Animate`
/// (kinetrace's skinning poses what they bring in, in that frame).
#[derive(SystemSet, Clone, Debug, PartialEq, Eq, Hash)]
pub struct BridgeSystems;

/// Traces the `Mesh3d`s, `Camera3d` and lights of a Bevy app and writes the frame into
/// [`TracedImage`]. Add it beside kinetrace's plugins; it adds no Bevy plugin (the app's
/// `AssetPlugin` and its mesh and image assets are the game's).
pub struct BevyBridgePlugin;

impl Plugin for BevyBridgePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<BridgedMeshes>()
            .init_resource::<BridgedSkins>()
            .init_resource::<BridgedMorphs>()
            .init_resource::<Diagnostics>()
            .add_message::<AssetEvent<bevy_mesh::Mesh>>()
            .configure_sets(
                PostUpdate,
                BridgeSystems
                    .after(AssetEventSystems)
                    // Bevy's morph weights as its animation left them this frame.
                    .after(bevy_app::AnimationSystems)
                    .before(Stage::Animate),
            )
            .add_systems(
                PostUpdate,
                (
                    mesh::sync_meshes,
                    skin::sync_skins,
                    morph::sync_morph_targets,
                    morph::sync_morph_weights,
                    view::sync_cameras,
                    view::sync_lights,
                )
                    .chain()
                    .in_set(BridgeSystems),
            )
            .add_systems(Startup, image::make_traced_image)
            .add_systems(PostUpdate, image::write_traced_image.in_set(Stage::Output));
    }
}
