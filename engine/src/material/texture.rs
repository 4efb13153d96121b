//! Textures as glTF samples them: linear RGBA texels, a sampler's wrap modes and filters, and
//! the `KHR_texture_transform` of the texture coordinates.

use glam::{Affine2, Mat2, Vec2, Vec4};

/// An image decoded to linear RGBA (colour channels of sRGB images already converted), row 0
/// at the top: texture coordinate `(0, 0)` is the first texel's outer corner.
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// What it is called in messages (the glTF image's name, URI or index).
    pub name: String,
    /// Width in texels, at least 1.
    pub width: u32,
    /// Height in texels, at least 1.
    pub height: u32,
    /// `width * height` texels, row-major.
    pub texels: Vec<Vec4>,
}

impl Texture {
    /// A texture of `width x height` texels, or `None` when the counts do not match or a side
    /// is zero.
    pub fn new(
        name: impl Into<String>,
        width: u32,
        height: u32,
        texels: Vec<Vec4>,
    ) -> Option<Self> {
        (width > 0 && height > 0 && texels.len() == width as usize * height as usize).then(|| {
            Self {
                name: name.into(),
                width,
                height,
                texels,
            }
        })
    }

    /// The texel at column `x`, row `y` (both in range).
    #[inline(always)]
    fn texel(&self, x: u32, y: u32) -> Vec4 {
        self.texels[(y * self.width + x) as usize]
    }
}

/// How texture coordinates outside `[0, 1]` map back into the image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Wrap {
    /// The image tiles the plane (glTF's default).
    #[default]
    Repeat,
    /// The edge texels continue outward.
    ClampToEdge,
    /// Every other tile is mirrored.
    MirroredRepeat,
}

impl Wrap {
    /// Texel index `i` (any integer) of a row or column of `n` texels, wrapped into `0..n`.
    #[inline(always)]
    pub fn index(self, i: i64, n: u32) -> u32 {
        let n = i64::from(n);
        let k = match self {
            Self::Repeat => i.rem_euclid(n),
            Self::ClampToEdge => i.clamp(0, n - 1),
            Self::MirroredRepeat => {
                let k = i.rem_euclid(2 * n);
                if k < n { k } else { 2 * n - 1 - k }
            }
        };
        k as u32
    }
}

/// How a texture is looked up between its texels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Filter {
    /// The texel the point falls in.
    Nearest,
    /// The four texels around the point, weighted by distance (bilinear; glTF's usual).
    #[default]
    Linear,
}

/// A glTF sampler. kinetrace keeps no mipmaps: a minification filter with mipmaps is taken
/// as its base filter (`LINEAR_MIPMAP_*` as linear, `NEAREST_MIPMAP_*` as nearest).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sampler {
    /// Wrap along `u`.
    pub wrap_u: Wrap,
    /// Wrap along `v`.
    pub wrap_v: Wrap,
    /// Filter when a texel covers more than a pixel.
    pub mag: Filter,
    /// Filter when a pixel covers several texels.
    pub min: Filter,
}

impl Sampler {
    /// `texture` at texture coordinate `uv`. A primary ray's footprint is not tracked, so
    /// the magnification filter is used throughout (a texel never smaller than a pixel is
    /// the common case at the resolutions kinetrace renders).
    #[inline]
    pub fn sample(&self, texture: &Texture, uv: Vec2) -> Vec4 {
        let (w, h) = (texture.width, texture.height);
        let x = uv.x * w as f32;
        let y = uv.y * h as f32;
        if !(x.is_finite() && y.is_finite()) {
            return texture.texel(0, 0);
        }
        match self.mag {
            Filter::Nearest => {
                let i = self.wrap_u.index(x.floor() as i64, w);
                let j = self.wrap_v.index(y.floor() as i64, h);
                texture.texel(i, j)
            }
            Filter::Linear => {
                // Texel centres sit at half-integers.
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let (x0, y0) = (x0 as i64, y0 as i64);
                let (i0, i1) = (self.wrap_u.index(x0, w), self.wrap_u.index(x0 + 1, w));
                let (j0, j1) = (self.wrap_v.index(y0, h), self.wrap_v.index(y0 + 1, h));
                let top = texture.texel(i0, j0).lerp(texture.texel(i1, j0), fx);
                let bottom = texture.texel(i0, j1).lerp(texture.texel(i1, j1), fx);
                top.lerp(bottom, fy)
            }
        }
    }
}

/// `KHR_texture_transform`: texture coordinates are scaled, then rotated by `rotation`
/// radians, then offset, in that order (the extension's `T * R * S`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UvTransform {
    /// Added last.
    pub offset: Vec2,
    /// Radians, counter-clockwise in the image (the extension's sense).
    pub rotation: f32,
    /// Applied first.
    pub scale: Vec2,
}

impl Default for UvTransform {
    fn default() -> Self {
        Self {
            offset: Vec2::ZERO,
            rotation: 0.0,
            scale: Vec2::ONE,
        }
    }
}

impl UvTransform {
    /// The transform as a matrix: `uv' = matrix * uv`. The extension's rotation matrix has
    /// columns `(cos r, -sin r)` and `(sin r, cos r)`.
    pub fn matrix(&self) -> Affine2 {
        let (s, c) = self.rotation.sin_cos();
        let rotation = Mat2::from_cols(Vec2::new(c, -s), Vec2::new(s, c));
        Affine2::from_mat2_translation(rotation * Mat2::from_diagonal(self.scale), self.offset)
    }
}
