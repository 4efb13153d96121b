//! glTF materials to [`TraceMaterial`]s: the base colour factor and `baseColorTexture`, the
//! emission (`emissiveFactor` times `KHR_materials_emissive_strength`, and
//! `emissiveTexture`) and the alpha mode. Each texture keeps its sampler (wrap modes and
//! filters; mipmapped minification as its base filter; no sampler or no filter is repeat and
//! linear), its `texCoord` and its `KHR_texture_transform` (whose `texCoord` overrides). glTF
//! `BLEND` is drawn as a mask at 0.5, with a warning: kinetrace traces no transparency.
//!
//! Each material is made once, when a primitive first uses it, so only the images of used
//! materials are decoded ([`Images`]), and every material that uses an image shares it.

use std::path::Path;

use glam::{Affine2, Vec2, Vec3, Vec4};
use gltf::material::AlphaMode as GltfAlphaMode;
use gltf::texture::{self, MagFilter, MinFilter, WrappingMode};
use gltf::{Document, Material, buffer};
use kinetrace_engine::material::{Filter, Sampler, UvTransform, Wrap};
use kinetrace_engine::{AlphaMode, TextureRef, TraceMaterial};

use crate::image::Images;

/// The materials of one document, made on first use.
pub(crate) struct Materials<'s> {
    path: &'s Path,
    images: Images<'s>,
    /// Per glTF material: `None` until a primitive uses it.
    made: Vec<Option<TraceMaterial>>,
}

impl<'s> Materials<'s> {
    /// The materials of `document` (loaded from `path`, with `buffers`), none made yet.
    pub fn new(path: &'s Path, document: &'s Document, buffers: &'s [buffer::Data]) -> Self {
        Self {
            path,
            images: Images::new(path, document, buffers),
            made: vec![None; document.materials().len()],
        }
    }

    /// `material` as kinetrace draws it (the default material for a primitive without one);
    /// what was tolerated goes to `warnings`, once per material.
    pub fn get(&mut self, material: &Material<'_>, warnings: &mut Vec<String>) -> TraceMaterial {
        let Some(index) = material.index() else {
            return TraceMaterial::default();
        };
        if let Some(Some(made)) = self.made.get(index) {
            return made.clone();
        }
        let made = self.make(material, warnings);
        if let Some(slot) = self.made.get_mut(index) {
            *slot = Some(made.clone());
        }
        made
    }

    fn make(&mut self, material: &Material<'_>, warnings: &mut Vec<String>) -> TraceMaterial {
        let pbr = material.pbr_metallic_roughness();
        let base_color_texture = pbr
            .base_color_texture()
            .and_then(|info| self.texture(material, &info, "baseColorTexture", warnings));
        let emissive_texture = material
            .emissive_texture()
            .and_then(|info| self.texture(material, &info, "emissiveTexture", warnings));
        let strength = material.emissive_strength().unwrap_or(1.0);
        let mut emissive = Vec3::from(material.emissive_factor()) * strength;
        if !emissive.is_finite() {
            self.warn(material, "emission is not finite; none is drawn", warnings);
            emissive = Vec3::ZERO;
        }
        let cutoff = material.alpha_cutoff().unwrap_or(0.5);
        let alpha = match material.alpha_mode() {
            GltfAlphaMode::Opaque => AlphaMode::Opaque,
            GltfAlphaMode::Mask => AlphaMode::Mask { cutoff },
            GltfAlphaMode::Blend => {
                self.warn(
                    material,
                    "alphaMode BLEND is drawn as MASK at 0.5",
                    warnings,
                );
                AlphaMode::Mask { cutoff: 0.5 }
            }
        };
        TraceMaterial {
            base_color: Vec4::from(pbr.base_color_factor()),
            base_color_texture,
            emissive,
            emissive_texture,
            alpha,
        }
    }

    /// The texture `info` refers to, as material `material`'s `what`; `None` when its image
    /// cannot be decoded (with a warning).
    fn texture(
        &mut self,
        material: &Material<'_>,
        info: &texture::Info<'_>,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Option<TextureRef> {
        let texture = self.images.get(info.texture().source().index(), warnings)?;
        let (transform, tex_coord) = match info.texture_transform() {
            Some(t) => {
                let uv = UvTransform {
                    offset: Vec2::from(t.offset()),
                    rotation: t.rotation(),
                    scale: Vec2::from(t.scale()),
                };
                let matrix = uv.matrix();
                let tex_coord = t.tex_coord().unwrap_or(info.tex_coord());
                if matrix.is_finite() {
                    (matrix, tex_coord)
                } else {
                    let problem = format!("{what} KHR_texture_transform is not finite; ignored");
                    self.warn(material, &problem, warnings);
                    (Affine2::IDENTITY, tex_coord)
                }
            }
            None => (Affine2::IDENTITY, info.tex_coord()),
        };
        Some(TextureRef {
            texture,
            sampler: sampler(&info.texture().sampler()),
            tex_coord,
            transform,
        })
    }

    fn warn(&self, material: &Material<'_>, problem: &str, warnings: &mut Vec<String>) {
        warnings.push(format!(
            "{}: {}: {problem}",
            self.path.display(),
            label(material)
        ));
    }
}

/// How messages name a material: `material 2 "leaves"`, `material 2`, or `the default
/// material`.
pub(crate) fn label(material: &Material<'_>) -> String {
    match (material.index(), material.name().filter(|n| !n.is_empty())) {
        (Some(i), Some(name)) => format!("material {i} {name:?}"),
        (Some(i), None) => format!("material {i}"),
        (None, _) => "the default material".to_owned(),
    }
}

/// What a primitive's `info` calls its material: its name, `material N`, or `default`.
pub(crate) fn name(material: &Material<'_>) -> String {
    match (material.index(), material.name().filter(|n| !n.is_empty())) {
        (_, Some(name)) => name.to_owned(),
        (Some(i), None) => format!("material {i}"),
        (None, None) => "default".to_owned(),
    }
}

/// Each texture of `made` (material `material`) that reads a texture coordinate set the
/// primitive `at` lacks (it has `sets`): kept, but the shading leaves it out; a warning says
/// so.
pub(crate) fn check_tex_coords(
    at: &str,
    material: &Material<'_>,
    made: &TraceMaterial,
    sets: usize,
    warnings: &mut Vec<String>,
) {
    let textures = [
        ("baseColorTexture", &made.base_color_texture),
        ("emissiveTexture", &made.emissive_texture),
    ];
    for (what, texture) in textures {
        if let Some(t) = texture
            && t.tex_coord as usize >= sets
        {
            warnings.push(format!(
                "{at}: {} {what} reads TEXCOORD_{}, which the primitive lacks; it is drawn \
                 without the texture",
                label(material),
                t.tex_coord
            ));
        }
    }
}

/// A glTF sampler as kinetrace's (no mipmaps: a mipmapped minification filter is taken as
/// its base filter).
pub(crate) fn sampler(sampler: &texture::Sampler<'_>) -> Sampler {
    let wrap = |mode| match mode {
        WrappingMode::Repeat => Wrap::Repeat,
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
    };
    let mag = match sampler.mag_filter() {
        Some(MagFilter::Nearest) => Filter::Nearest,
        Some(MagFilter::Linear) | None => Filter::Linear,
    };
    let min = match sampler.min_filter() {
        Some(
            MinFilter::Nearest | MinFilter::NearestMipmapNearest | MinFilter::NearestMipmapLinear,
        ) => Filter::Nearest,
        _ => Filter::Linear,
    };
    Sampler {
        wrap_u: wrap(sampler.wrap_s()),
        wrap_v: wrap(sampler.wrap_t()),
        mag,
        min,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn document(json: &str) -> Document {
        gltf::Gltf::from_slice(json.as_bytes()).unwrap().document
    }

    #[test]
    fn every_sampler_enum() {
        let doc = document(
            r#"{ "asset": { "version": "2.0" }, "samplers": [
                { "wrapS": 10497, "wrapT": 33071, "magFilter": 9728, "minFilter": 9728 },
                { "wrapS": 33648, "wrapT": 33648, "magFilter": 9729, "minFilter": 9729 },
                { "minFilter": 9984 }, { "minFilter": 9985 }, { "minFilter": 9986 },
                { "minFilter": 9987 }, {} ] }"#,
        );
        let got: Vec<Sampler> = doc.samplers().map(|s| sampler(&s)).collect();
        let s = |wrap_u, wrap_v, mag, min| Sampler {
            wrap_u,
            wrap_v,
            mag,
            min,
        };
        use Filter::{Linear, Nearest};
        use Wrap::{ClampToEdge, MirroredRepeat, Repeat};
        let default = Sampler::default();
        assert_eq!(
            got,
            [
                s(Repeat, ClampToEdge, Nearest, Nearest),
                s(MirroredRepeat, MirroredRepeat, Linear, Linear),
                s(Repeat, Repeat, Linear, Nearest),
                s(Repeat, Repeat, Linear, Linear),
                s(Repeat, Repeat, Linear, Nearest),
                s(Repeat, Repeat, Linear, Linear),
                default,
            ]
        );
        assert_eq!(default, s(Repeat, Repeat, Linear, Linear));
    }

    #[test]
    fn materials_are_named_for_messages() {
        let doc = document(
            r#"{ "asset": { "version": "2.0" },
                 "materials": [{ "name": "leaves" }, {}, { "name": "" }] }"#,
        );
        let labels: Vec<String> = doc.materials().map(|m| label(&m)).collect();
        assert_eq!(
            labels,
            ["material 0 \"leaves\"", "material 1", "material 2"]
        );
        let names: Vec<String> = doc.materials().map(|m| name(&m)).collect();
        assert_eq!(names, ["leaves", "material 1", "material 2"]);
    }
}
