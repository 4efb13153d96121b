//! glTF images to textures. Each image that a material kinetrace uses refers to (base colour
//! or emission) is read from its buffer view (GLB), its data URI (base64) or a file beside the
//! glTF (a relative URI, percent-decoded); decoded once, as PNG or JPEG by its bytes'
//! signature, under `image::Limits` and a texel bound so that a huge declared size allocates
//! nothing; and converted to linear RGBA (both uses are sRGB: colour channels through the
//! exact sRGB curve, alpha unchanged). Every material that uses an image shares its
//! `Arc<Texture>`.
//!
//! A missing or undecodable image does not fail the load (the issue allowed a clear error
//! naming the image, or the factor with a warning; the warning keeps the geometry drawable):
//! the image is left out, the materials that use it fall back to their factors, and one
//! warning names the file, the image (index, name or URI) and what is wrong (file not found,
//! not PNG or JPEG, a decode error, too large).

use std::borrow::Cow;
use std::io::Cursor;
use std::path::Path;
use std::sync::Arc;

use glam::Vec4;
use gltf::{Document, buffer, json};
use image::{ColorType, DynamicImage, ImageDecoder, ImageError, ImageFormat, ImageReader, Limits};
use kinetrace_engine::material::{Texture, srgb_to_linear};

use crate::document::percent_decode;

/// Longest side decoded, in texels.
const MAX_SIDE: u32 = 16_384;
/// Most texels decoded: 32 Mi, 512 MiB as linear RGBA floats.
const MAX_TEXELS: u64 = 1 << 25;
/// Largest image file read beside the glTF.
const MAX_FILE_BYTES: u64 = 1 << 30;
/// Most bytes the decoder may allocate.
const MAX_DECODER_BYTES: u64 = 512 << 20;

/// The images of one document, decoded on first use.
pub(crate) struct Images<'s> {
    path: &'s Path,
    document: &'s Document,
    buffers: &'s [buffer::Data],
    /// Per image: `None` until asked for, then its texture, or `None` when it failed.
    decoded: Vec<Option<Option<Arc<Texture>>>>,
}

impl<'s> Images<'s> {
    /// The images of `document` (loaded from `path`, with `buffers`), none decoded yet.
    pub fn new(path: &'s Path, document: &'s Document, buffers: &'s [buffer::Data]) -> Self {
        Self {
            path,
            document,
            buffers,
            decoded: vec![None; document.images().len()],
        }
    }

    /// Image `image` as a texture, decoded the first time it is asked for; `None` when it
    /// cannot be, with one warning (the first time) in `warnings`.
    pub fn get(&mut self, image: usize, warnings: &mut Vec<String>) -> Option<Arc<Texture>> {
        if let Some(done) = self.decoded.get(image)?.as_ref() {
            return done.clone();
        }
        let json = &self.document.as_json().images[image];
        let texture = match self
            .bytes(json)
            .and_then(|b| decode(&name(image, json), &b))
        {
            Ok(texture) => Some(Arc::new(texture)),
            Err(problem) => {
                warnings.push(format!(
                    "{}: {}: {problem}; the materials that use it fall back to their factors",
                    self.path.display(),
                    label(image, json)
                ));
                None
            }
        };
        self.decoded[image] = Some(texture.clone());
        texture
    }

    /// The image's encoded bytes.
    fn bytes(&self, json: &json::Image) -> Result<Cow<'s, [u8]>, String> {
        match (&json.buffer_view, &json.uri) {
            (Some(view), _) => self.view_bytes(view.value()).map(Cow::Borrowed),
            (None, Some(uri)) => self.uri_bytes(uri).map(Cow::Owned),
            (None, None) => Err("has neither a uri nor a bufferView".to_owned()),
        }
    }

    fn view_bytes(&self, view: usize) -> Result<&'s [u8], String> {
        let buffers = self.buffers;
        let found = self
            .document
            .views()
            .nth(view)
            .ok_or_else(|| format!("buffer view {view} does not exist"))?;
        let buffer = found.buffer().index();
        let start = found.offset();
        let end = start.checked_add(found.length());
        buffers
            .get(buffer)
            .zip(end)
            .and_then(|(data, end)| data.0.get(start..end))
            .ok_or_else(|| format!("buffer view {view} reads past the end of buffer {buffer}"))
    }

    fn uri_bytes(&self, uri: &str) -> Result<Vec<u8>, String> {
        if uri.starts_with("data:") {
            return buffer::Data::from_source(buffer::Source::Uri(uri), None)
                .map(|data| data.0)
                .map_err(|e| format!("bad data URI: {e}"));
        }
        if uri.contains(':') {
            return Err(format!(
                "URI {uri:?}: only data URIs and paths relative to the glTF are read"
            ));
        }
        let relative =
            percent_decode(uri).ok_or_else(|| format!("URI {uri:?} does not decode to UTF-8"))?;
        let file = self.path.parent().unwrap_or(Path::new(".")).join(relative);
        let unreadable = |e: std::io::Error| match e.kind() {
            std::io::ErrorKind::NotFound => format!("file {} not found", file.display()),
            _ => format!("cannot read {}: {e}", file.display()),
        };
        let size = std::fs::metadata(&file).map_err(unreadable)?.len();
        if size > MAX_FILE_BYTES {
            return Err(format!(
                "file {} is too large ({size} bytes, at most {MAX_FILE_BYTES})",
                file.display()
            ));
        }
        std::fs::read(&file).map_err(unreadable)
    }
}

/// What the texture is called: the image's name, else its URI (but a data URI), else
/// `image N`.
fn name(index: usize, json: &json::Image) -> String {
    let named = json.name.as_deref().filter(|n| !n.is_empty());
    let uri = json.uri.as_deref().filter(|u| !u.starts_with("data:"));
    named
        .or(uri)
        .map_or_else(|| format!("image {index}"), str::to_owned)
}

/// How warnings name the image: `image 2 "bricks" (textures/bricks.png)`.
fn label(index: usize, json: &json::Image) -> String {
    let mut label = format!("image {index}");
    if let Some(name) = json.name.as_deref().filter(|n| !n.is_empty()) {
        label += &format!(" {name:?}");
    }
    if let Some(uri) = json.uri.as_deref().filter(|u| !u.starts_with("data:")) {
        label += &format!(" ({uri})");
    }
    label
}

/// PNG or JPEG `bytes` decoded to a linear texture called `name`.
pub(crate) fn decode(name: &str, bytes: &[u8]) -> Result<Texture, String> {
    let format = match image::guess_format(bytes) {
        Ok(format @ (ImageFormat::Png | ImageFormat::Jpeg)) => format,
        Ok(other) => return Err(format!("is {other:?}, not PNG or JPEG")),
        Err(_) => return Err("is not PNG or JPEG data".to_owned()),
    };
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    reader.limits(limits());
    let decoder = reader.into_decoder().map_err(decode_problem)?;
    let (width, height) = decoder.dimensions();
    check_size(width, height)?;
    let image = DynamicImage::from_decoder(decoder).map_err(decode_problem)?;
    texture(name, &image).ok_or_else(|| format!("has no texels ({width} x {height})"))
}

fn limits() -> Limits {
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    limits.max_alloc = Some(MAX_DECODER_BYTES);
    limits
}

/// A `width x height` image is within the sides' and the texel count's bounds.
fn check_size(width: u32, height: u32) -> Result<(), String> {
    let texels = u64::from(width) * u64::from(height);
    if width > MAX_SIDE || height > MAX_SIDE || texels > MAX_TEXELS {
        return Err(format!(
            "is {width} x {height}: too large (at most {MAX_SIDE} a side and {MAX_TEXELS} texels)"
        ));
    }
    Ok(())
}

fn decode_problem(error: ImageError) -> String {
    match error {
        ImageError::Limits(e) => format!("too large to decode: {e}"),
        e => format!("decode error: {e}"),
    }
}

/// The image as a texture: 16-bit images as linear floats (keeping their precision), others
/// as their 8-bit sRGB texels (decoded exactly on lookup), row 0 at the top.
fn texture(name: &str, image: &DynamicImage) -> Option<Texture> {
    let (width, height) = (image.width(), image.height());
    let wide = matches!(
        image.color(),
        ColorType::L16 | ColorType::La16 | ColorType::Rgb16 | ColorType::Rgba16
    );
    if wide {
        let linear = |c: u16| srgb_to_linear(f64::from(c) / 65535.0);
        let texels = image
            .to_rgba16()
            .pixels()
            .map(|p| {
                let [r, g, b, a] = p.0;
                Vec4::new(linear(r), linear(g), linear(b), f32::from(a) / 65535.0)
            })
            .collect();
        return Texture::new(name, width, height, texels);
    }
    let rgba = match image.as_rgba8() {
        Some(rgba) => Cow::Borrowed(rgba),
        None => Cow::Owned(image.to_rgba8()),
    };
    let (texels, _) = rgba.as_raw().as_chunks::<4>();
    Texture::from_srgb8(name, width, height, texels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{ImageBuffer, Rgba};

    fn png(image: &DynamicImage) -> Vec<u8> {
        let mut bytes = Vec::new();
        image
            .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
            .unwrap();
        bytes
    }

    #[test]
    fn srgb_curve() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert_eq!(srgb_to_linear(1.0), 1.0);
        assert!((srgb_to_linear(128.0 / 255.0) - 0.215_860_5).abs() < 1e-7);
        assert!((srgb_to_linear(10.0 / 255.0) - 10.0 / 255.0 / 12.92).abs() < 1e-9);
    }

    #[test]
    fn sixteen_bit_pngs_keep_their_precision() {
        let image = ImageBuffer::from_pixel(2, 1, Rgba([32768u16, 0, 65535, 32768]));
        let texture = decode("wide", &png(&DynamicImage::ImageRgba16(image))).unwrap();
        let t = texture.texel(1, 0);
        assert!(
            (t.x - srgb_to_linear(32768.0 / 65535.0)).abs() < 1e-7,
            "{t}"
        );
        assert_eq!((t.y, t.z, t.w), (0.0, 1.0, 32768.0 / 65535.0));
    }

    #[test]
    fn grey_images_become_rgba() {
        let image = DynamicImage::ImageLuma8(ImageBuffer::from_pixel(1, 2, image::Luma([128u8])));
        let texture = decode("grey", &png(&image)).unwrap();
        let v = srgb_to_linear(128.0 / 255.0);
        assert_eq!(texture.to_linear(), vec![Vec4::new(v, v, v, 1.0); 2]);
    }

    #[test]
    fn oversized_images_are_refused_before_decoding() {
        let image = DynamicImage::ImageLuma8(ImageBuffer::new(MAX_SIDE + 1, 1));
        let error = decode("wide", &png(&image)).unwrap_err();
        assert!(error.contains("too large"), "{error}");
        assert!(check_size(MAX_SIDE, MAX_SIDE).is_err(), "2^28 texels");
        assert!(check_size(8192, 4096).is_ok());
    }

    #[test]
    fn other_formats_and_junk_are_named() {
        assert_eq!(
            decode("x", b"GIF89a......").unwrap_err(),
            "is Gif, not PNG or JPEG"
        );
        assert_eq!(
            decode("x", b"hello").unwrap_err(),
            "is not PNG or JPEG data"
        );
        let truncated = &png(&DynamicImage::ImageLuma8(ImageBuffer::new(4, 4)))[..40];
        assert!(
            decode("x", truncated)
                .unwrap_err()
                .starts_with("decode error")
        );
    }
}
