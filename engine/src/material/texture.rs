//! Textures as glTF samples them: RGBA texels (8-bit sRGB images kept as their bytes and
//! decoded exactly on lookup, others as linear floats), a sampler's wrap modes and filters,
//! and the `KHR_texture_transform` of the texture coordinates.

mod lanes;

use std::sync::LazyLock;

use glam::{Affine2, Mat2, Vec2, Vec4};

/// An image, row 0 at the top: texture coordinate `(0, 0)` is the first texel's outer
/// corner. Lookups give linear RGBA (colour channels of sRGB images converted by the exact
/// curve).
#[derive(Debug, Clone, PartialEq)]
pub struct Texture {
    /// What it is called in messages (the glTF image's name, URI or index).
    pub name: String,
    /// Width in texels, at least 1.
    pub width: u32,
    /// Height in texels, at least 1.
    pub height: u32,
    texels: Texels,
}

/// How a texture's texels are stored.
#[derive(Debug, Clone, PartialEq)]
enum Texels {
    /// Linear RGBA, row-major.
    Linear(Vec<Vec4>),
    /// 8-bit RGBA, colour sRGB-encoded and alpha linear, in blocks of 4 x 4 texels (a
    /// block is one 64-byte cache line, so a bilinear lookup's four texels are mostly one
    /// line), blocks row-major, `blocks_wide` to a row.
    ///
    /// PERF: a quarter of the linear floats' memory, and the blocks' locality: an image as
    /// large as the fox's made the float texels' cache misses most of its shading (measured
    /// in this commit's parent).
    Srgb8 {
        blocks: Vec<[u8; 4]>,
        blocks_wide: u32,
    },
}

/// An 8-bit sRGB code as linear light, by the exact curve (IEC 61966-2-1), for every code.
static SRGB8_LINEAR: LazyLock<[f32; 256]> =
    LazyLock::new(|| std::array::from_fn(|c| srgb_to_linear(c as f64 / 255.0)));

/// An sRGB-encoded value in `[0, 1]` as linear light (IEC 61966-2-1's exact curve, in
/// `f64`, rounded once to `f32`).
pub fn srgb_to_linear(c: f64) -> f32 {
    let linear = if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    };
    linear as f32
}

impl Texture {
    /// A texture of `width x height` linear texels (row-major), or `None` when the counts
    /// do not match or a side is zero.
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
                texels: Texels::Linear(texels),
            }
        })
    }

    /// A texture of `width x height` 8-bit texels (row-major; red, green and blue
    /// sRGB-encoded, alpha linear, as glTF's colour textures are), or `None` when the counts
    /// do not match or a side is zero. Lookups give what decoding each texel to linear
    /// first would (`srgb_to_linear(code / 255)`, alpha `code / 255`), with a quarter of
    /// the memory.
    pub fn from_srgb8(
        name: impl Into<String>,
        width: u32,
        height: u32,
        texels: &[[u8; 4]],
    ) -> Option<Self> {
        if width == 0 || height == 0 || texels.len() != width as usize * height as usize {
            return None;
        }
        let blocks_wide = width.div_ceil(4);
        let mut blocks = vec![[0u8; 4]; blocks_wide as usize * height.div_ceil(4) as usize * 16];
        for (y, row) in texels.chunks_exact(width as usize).enumerate() {
            for (x, &t) in row.iter().enumerate() {
                blocks[block_index(blocks_wide, x as u32, y as u32)] = t;
            }
        }
        Some(Self {
            name: name.into(),
            width,
            height,
            texels: Texels::Srgb8 {
                blocks,
                blocks_wide,
            },
        })
    }

    /// The linear RGBA texel at column `x`, row `y` (both in range).
    #[inline(always)]
    pub fn texel(&self, x: u32, y: u32) -> Vec4 {
        match &self.texels {
            Texels::Linear(t) => t[(y * self.width + x) as usize],
            Texels::Srgb8 {
                blocks,
                blocks_wide,
            } => {
                let [r, g, b, a] = blocks[block_index(*blocks_wide, x, y)];
                let lin = &*SRGB8_LINEAR;
                Vec4::new(
                    lin[usize::from(r)],
                    lin[usize::from(g)],
                    lin[usize::from(b)],
                    f32::from(a) / 255.0,
                )
            }
        }
    }

    /// Every texel as linear RGBA, row-major.
    pub fn to_linear(&self) -> Vec<Vec4> {
        (0..self.height)
            .flat_map(|y| (0..self.width).map(move |x| self.texel(x, y)))
            .collect()
    }
}

/// Where texel `(x, y)` sits in 4 x 4 blocks, `blocks_wide` blocks to a row.
#[inline(always)]
fn block_index(blocks_wide: u32, x: u32, y: u32) -> usize {
    (((y >> 2) * blocks_wide + (x >> 2)) * 16 + ((y & 3) << 2) + (x & 3)) as usize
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
    /// Coordinate `t` (in tiles) brought into the image's own tile, `[0, 1]`.
    #[inline(always)]
    fn fold(self, t: f32) -> f32 {
        match self {
            Self::Repeat => t - t.floor(),
            Self::ClampToEdge => t.clamp(0.0, 1.0),
            Self::MirroredRepeat => {
                let m = t - 2.0 * (0.5 * t).floor();
                if m > 1.0 { 2.0 - m } else { m }
            }
        }
    }

    /// A texel index one step outside `0..n` (or inside it) brought back: across the edge to
    /// the other side for `Repeat`, onto the edge texel otherwise (a mirrored tile's first
    /// texel is the edge one again).
    #[inline(always)]
    fn edge(self, i: i32, n: u32) -> u32 {
        let last = n as i32 - 1;
        match self {
            Self::Repeat if i < 0 => last as u32,
            Self::Repeat if i > last => 0,
            _ => i.clamp(0, last) as u32,
        }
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
    /// the common case at the resolutions kinetrace renders). Coordinates are wrapped into
    /// the image's tile before the texels are found (no integer division per lookup).
    #[inline(always)]
    pub fn sample(&self, texture: &Texture, uv: Vec2) -> Vec4 {
        let (w, h) = (texture.width, texture.height);
        if !(uv.x.is_finite() && uv.y.is_finite()) {
            return texture.texel(0, 0);
        }
        let x = self.wrap_u.fold(uv.x) * w as f32;
        let y = self.wrap_v.fold(uv.y) * h as f32;
        match self.mag {
            Filter::Nearest => {
                let i = (x as u32).min(w - 1);
                let j = (y as u32).min(h - 1);
                texture.texel(i, j)
            }
            Filter::Linear => {
                // Texel centres sit at half-integers.
                let (x, y) = (x - 0.5, y - 0.5);
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let (x0, y0) = (x0 as i32, y0 as i32);
                let (i0, i1) = (self.wrap_u.edge(x0, w), self.wrap_u.edge(x0 + 1, w));
                let (j0, j1) = (self.wrap_v.edge(y0, h), self.wrap_v.edge(y0 + 1, h));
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 x 2 checker: texel `(x, y)` is white when `x + y` is even, else black, with the
    /// column index in green so that neighbours can be told apart.
    fn checker() -> Texture {
        let texels = (0..2)
            .flat_map(|y| {
                (0..4).map(move |x| {
                    let c = if (x + y) % 2 == 0 { 1.0 } else { 0.0 };
                    Vec4::new(c, x as f32 / 4.0, y as f32, 1.0)
                })
            })
            .collect();
        Texture::new("checker", 4, 2, texels).unwrap()
    }

    fn sampler(wrap: Wrap, filter: Filter) -> Sampler {
        Sampler {
            wrap_u: wrap,
            wrap_v: wrap,
            mag: filter,
            min: filter,
        }
    }

    fn close(a: Vec4, b: Vec4) -> bool {
        (a - b).abs().max_element() < 1e-6
    }

    #[test]
    fn nearest_picks_the_texel_the_point_falls_in() {
        let t = checker();
        let s = sampler(Wrap::Repeat, Filter::Nearest);
        // Texel (2, 1): u in [0.5, 0.75), v in [0.5, 1).
        assert_eq!(s.sample(&t, Vec2::new(0.6, 0.7)), t.texel(2, 1));
        assert_eq!(s.sample(&t, Vec2::new(0.0, 0.0)), t.texel(0, 0));
        // One tile over, and one tile back: the same texel.
        assert_eq!(s.sample(&t, Vec2::new(1.6, 0.7)), t.texel(2, 1));
        assert_eq!(s.sample(&t, Vec2::new(-0.4, -0.3)), t.texel(2, 1));
    }

    #[test]
    fn bilinear_weights_the_four_texels_around_the_point() {
        let t = checker();
        let s = sampler(Wrap::Repeat, Filter::Linear);
        // At a texel's centre: that texel alone.
        assert!(close(s.sample(&t, Vec2::new(0.375, 0.25)), t.texel(1, 0)));
        // Halfway between the centres of (1, 0) and (2, 0): their mean (red 0.5, green 0.375).
        let mid = s.sample(&t, Vec2::new(0.5, 0.25));
        assert!(close(mid, Vec4::new(0.5, 0.375, 0.0, 1.0)), "{mid}");
        // A quarter of the way from (1, 0)'s centre toward (2, 1)'s: weights 3/4, 1/4 on
        // each axis. u = 0.375 + 0.25 / 4, v = 0.25 + 0.5 / 4.
        let p = s.sample(&t, Vec2::new(0.4375, 0.375));
        let want = (t.texel(1, 0) * 0.75 + t.texel(2, 0) * 0.25) * 0.75
            + (t.texel(1, 1) * 0.75 + t.texel(2, 1) * 0.25) * 0.25;
        assert!(close(p, want), "{p} vs {want}");
    }

    #[test]
    fn wrap_modes_at_the_edges() {
        let t = checker();
        // At u = 0 (between the centres of texel 3 of the tile before and texel 0), v at
        // row 0's centre.
        let at = Vec2::new(0.0, 0.25);
        let repeat = sampler(Wrap::Repeat, Filter::Linear).sample(&t, at);
        assert!(
            close(repeat, (t.texel(3, 0) + t.texel(0, 0)) * 0.5),
            "{repeat}"
        );
        let clamp = sampler(Wrap::ClampToEdge, Filter::Linear).sample(&t, at);
        assert!(close(clamp, t.texel(0, 0)), "{clamp}");
        let mirror = sampler(Wrap::MirroredRepeat, Filter::Linear).sample(&t, at);
        assert!(close(mirror, t.texel(0, 0)), "{mirror}");
        // Far outside: clamp keeps the edge, mirror flips every other tile, repeat tiles.
        let n = |w| sampler(w, Filter::Nearest);
        assert_eq!(
            n(Wrap::ClampToEdge).sample(&t, Vec2::new(7.3, -2.0)),
            t.texel(3, 0)
        );
        // u = 1.1 is 0.1 into a mirrored tile: texel 3 counted from the right, i.e. 3.
        assert_eq!(
            n(Wrap::MirroredRepeat).sample(&t, Vec2::new(1.1, 0.25)),
            t.texel(3, 0)
        );
        // u = 1.9: 0.9 into the mirrored tile, 0.1 from its far end: texel 0.
        assert_eq!(
            n(Wrap::MirroredRepeat).sample(&t, Vec2::new(1.9, 0.25)),
            t.texel(0, 0)
        );
        // u = 2.1: an unmirrored tile again.
        assert_eq!(
            n(Wrap::MirroredRepeat).sample(&t, Vec2::new(2.1, 0.25)),
            t.texel(0, 0)
        );
        assert_eq!(
            n(Wrap::MirroredRepeat).sample(&t, Vec2::new(2.6, 0.25)),
            t.texel(2, 0)
        );
        assert_eq!(
            n(Wrap::Repeat).sample(&t, Vec2::new(-0.1, 0.25)),
            t.texel(3, 0)
        );
    }

    #[test]
    fn the_texture_transform_is_scale_then_rotation_then_offset() {
        // The extension's example: the lower-left quadrant, rotated 90 degrees clockwise.
        let m = UvTransform {
            offset: Vec2::new(0.0, 1.0),
            rotation: std::f32::consts::FRAC_PI_2,
            scale: Vec2::splat(0.5),
        }
        .matrix();
        let at = |u: f32, v: f32| m.transform_point2(Vec2::new(u, v));
        assert!(at(0.0, 0.0).abs_diff_eq(Vec2::new(0.0, 1.0), 1e-6));
        assert!(at(1.0, 0.0).abs_diff_eq(Vec2::new(0.0, 0.5), 1e-6));
        assert!(at(0.0, 1.0).abs_diff_eq(Vec2::new(0.5, 1.0), 1e-6));
        assert!(at(1.0, 1.0).abs_diff_eq(Vec2::new(0.5, 0.5), 1e-6));
        // Through a TextureRef: the quad's corner (1, 0) reads the texel at (0, 0.5).
        let t = std::sync::Arc::new(checker());
        let r = crate::material::TextureRef {
            transform: m,
            ..crate::material::TextureRef::new(
                t.clone(),
                sampler(Wrap::ClampToEdge, Filter::Nearest),
            )
        };
        assert_eq!(r.sample(Vec2::new(0.9, 0.1)), t.texel(0, 1));
        assert_eq!(r.sample(Vec2::new(0.1, 0.9)), t.texel(1, 1));
    }

    #[test]
    fn odd_inputs_do_not_panic() {
        let t = checker();
        for filter in [Filter::Nearest, Filter::Linear] {
            for wrap in [Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat] {
                let s = sampler(wrap, filter);
                for uv in [
                    Vec2::NAN,
                    Vec2::INFINITY,
                    Vec2::new(-1e30, 1e30),
                    Vec2::new(-0.0, 1.0),
                    Vec2::new(1.0 - f32::EPSILON / 4.0, -f32::MIN_POSITIVE),
                ] {
                    let c = s.sample(&t, uv);
                    assert!(c.is_finite(), "{wrap:?} {filter:?} {uv}: {c}");
                }
            }
        }
        assert!(Texture::new("x", 0, 1, vec![]).is_none());
        assert!(Texture::from_srgb8("x", 1, 0, &[]).is_none());
        assert!(Texture::from_srgb8("x", 2, 1, &[[0; 4]]).is_none());
        assert!(Texture::new("x", 2, 1, vec![Vec4::ONE]).is_none());
    }

    /// 8-bit texels of a `w x h` image, each channel's codes spread over the range.
    pub(super) fn coded_bytes(w: u32, h: u32) -> Vec<[u8; 4]> {
        (0..w * h)
            .map(|i| {
                let i = i as usize;
                [
                    (i * 37 % 256) as u8,
                    (i * 91 + 3) as u8,
                    (255 - i * 7) as u8,
                    (i * 53) as u8,
                ]
            })
            .collect()
    }

    #[test]
    fn srgb8_texels_sample_as_their_linear_decoding() {
        // 7 x 5: blocks cut at both edges; every code in some channel.
        let (w, h) = (7u32, 5u32);
        let bytes = coded_bytes(w, h);
        let linear: Vec<Vec4> = bytes
            .iter()
            .map(|&[r, g, b, a]| {
                let c = |v: u8| srgb_to_linear(f64::from(v) / 255.0);
                Vec4::new(c(r), c(g), c(b), f32::from(a) / 255.0)
            })
            .collect();
        let packed = Texture::from_srgb8("s", w, h, &bytes).unwrap();
        let floats = Texture::new("f", w, h, linear.clone()).unwrap();
        assert_eq!(packed.to_linear(), linear);
        for code in 0..=255u8 {
            let t = Texture::from_srgb8("c", 1, 1, &[[code, code, code, code]]).unwrap();
            let want = srgb_to_linear(f64::from(code) / 255.0);
            assert_eq!(
                t.texel(0, 0),
                Vec4::new(want, want, want, f32::from(code) / 255.0)
            );
        }
        for filter in [Filter::Nearest, Filter::Linear] {
            for wrap in [Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat] {
                let s = sampler(wrap, filter);
                for i in 0..400 {
                    let uv = Vec2::new(i as f32 * 0.0137 - 1.3, i as f32 * 0.0291 - 2.1);
                    assert_eq!(s.sample(&packed, uv), s.sample(&floats, uv), "{uv}");
                }
            }
        }
    }
}
