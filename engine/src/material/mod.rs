//! Materials as glTF's metallic-roughness describes them, of which kinetrace uses the base
//! colour (factor, texture, vertex colours), the emission and the alpha mode; the textures
//! they sample; and the alpha mask that rays pass through.

mod mask;
mod texture;

use std::sync::Arc;

use bevy_ecs::prelude::*;
use glam::{Affine2, Vec2, Vec3, Vec4};

pub use mask::AlphaMask;
pub use texture::{Filter, Sampler, Texture, UvTransform, Wrap, srgb_to_linear};

/// A texture as a material uses it: the image, how it is sampled, which texture
/// coordinate set of the mesh it reads (`TEXCOORD_n`) and how those coordinates are
/// transformed first (`KHR_texture_transform`).
#[derive(Debug, Clone, PartialEq)]
pub struct TextureRef {
    /// The image, shared by every material that uses it.
    pub texture: Arc<Texture>,
    /// Wrap modes and filters.
    pub sampler: Sampler,
    /// The mesh's texture coordinate set `n` (`TEXCOORD_n`).
    pub tex_coord: u32,
    /// `KHR_texture_transform`, as a matrix (the identity without the extension).
    pub transform: Affine2,
}

impl TextureRef {
    /// `texture` sampled by `sampler` at untransformed coordinates, from set 0.
    pub fn new(texture: Arc<Texture>, sampler: Sampler) -> Self {
        Self {
            texture,
            sampler,
            tex_coord: 0,
            transform: Affine2::IDENTITY,
        }
    }

    /// The texture at the mesh's texture coordinate `uv` (before the transform).
    #[inline(always)]
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        self.sampler
            .sample(&self.texture, self.transform.transform_point2(uv))
    }
}

/// How a material's alpha is used.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha is ignored: every hit counts.
    #[default]
    Opaque,
    /// Points whose alpha is below `cutoff` are holes: primary and shadow rays pass
    /// through them. (glTF's `BLEND` is loaded as a mask at 0.5, with a warning.)
    Mask {
        /// glTF's `alphaCutoff` (0.5 by default).
        cutoff: f32,
    },
}

/// Surface description (glTF metallic-roughness): the base colour (factor times texture
/// times vertex colour), the emission, and the alpha mode.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct TraceMaterial {
    /// Linear RGBA base colour factor.
    pub base_color: Vec4,
    /// `baseColorTexture`, multiplied into the factor (sRGB texels already made linear).
    pub base_color_texture: Option<TextureRef>,
    /// Linear RGB emission factor (`emissiveFactor`, times `KHR_materials_emissive_strength`).
    pub emissive: Vec3,
    /// `emissiveTexture`, multiplied into the emission factor.
    pub emissive_texture: Option<TextureRef>,
    /// Opaque, or a mask that rays pass through.
    pub alpha: AlphaMode,
}

impl Default for TraceMaterial {
    fn default() -> Self {
        Self {
            base_color: Vec4::ONE,
            base_color_texture: None,
            emissive: Vec3::ZERO,
            emissive_texture: None,
            alpha: AlphaMode::Opaque,
        }
    }
}

impl TraceMaterial {
    /// A plain material of linear RGBA `base_color`.
    pub fn color(base_color: Vec4) -> Self {
        Self {
            base_color,
            ..Self::default()
        }
    }

    /// True when the material has anything that varies over the surface (a texture) and so
    /// needs the hit's texture coordinates.
    pub fn is_textured(&self) -> bool {
        self.base_color_texture.is_some() || self.emissive_texture.is_some()
    }

    /// The mask's cutoff, when the material is masked.
    pub fn cutoff(&self) -> Option<f32> {
        match self.alpha {
            AlphaMode::Opaque => None,
            AlphaMode::Mask { cutoff } => Some(cutoff),
        }
    }
}

/// The alpha mask of a mesh entity whose material is masked, kept by
/// [`update_alpha_masks`] from its [`crate::TraceMesh`] and [`TraceMaterial`]: the top
/// level traces such an entity through a structure that asks the mask at each candidate hit
/// (so its holes let primary and shadow rays through); entities without one pay nothing.
#[derive(Component, Debug, Clone)]
pub struct AlphaMasked(pub Arc<AlphaMask>);

/// Mesh entities whose mesh, material or pose changed, with what a mask is made from.
type MaskInputs = (
    Entity,
    Ref<'static, crate::TraceMesh>,
    Option<Ref<'static, TraceMaterial>>,
    Option<&'static crate::PosedVertices>,
    Option<&'static AlphaMasked>,
);

/// What may make a mask stale: a new mesh, material or pose (a morph may move the texture
/// coordinates).
type MaskChanged = Or<(
    Changed<crate::TraceMesh>,
    Changed<TraceMaterial>,
    Changed<crate::PosedVertices>,
)>;

/// Keeps [`AlphaMasked`] in step with each mesh entity's material, mesh and posed texture
/// coordinates: inserted when a masked material or a new mesh appears, rebuilt when a pose
/// moves the texture coordinates (or stops moving them), removed when the material turns
/// opaque or goes. A pose that leaves the texture coordinates alone changes nothing.
pub fn update_alpha_masks(
    mut commands: Commands,
    changed: Query<MaskInputs, MaskChanged>,
    mut lost_material: RemovedComponents<TraceMaterial>,
    masked: Query<(), With<AlphaMasked>>,
) {
    for (entity, mesh, material, posed, has) in &changed {
        let uv_posed = posed.filter(|p| p.tex_coords.iter().any(Option::is_some));
        let inputs = mesh.is_changed() || material.as_ref().is_some_and(|m| m.is_changed());
        let was_posed = has.is_some_and(|m| m.0.from_pose());
        if !inputs && uv_posed.is_none() && !was_posed {
            continue;
        }
        match material.and_then(|m| AlphaMask::posed(&mesh.0, uv_posed, &m)) {
            Some(mask) => {
                commands.entity(entity).insert(AlphaMasked(Arc::new(mask)));
            }
            None if has.is_some() => {
                commands.entity(entity).remove::<AlphaMasked>();
            }
            None => {}
        }
    }
    for entity in lost_material.read() {
        if masked.contains(entity) {
            commands.entity(entity).remove::<AlphaMasked>();
        }
    }
}
