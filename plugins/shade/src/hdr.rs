//! Float images from [`Framebuffer::hdr`] (linear RGB, exposure applied, unclamped): Radiance
//! RGBE (`.hdr`, 8-bit mantissas sharing an exponent: about 1 % relative precision, no
//! negative values) and OpenEXR (`.exr`, 32-bit float channels, exact). Both are written
//! atomically, like the PNGs.

use std::io::{Seek, Write};
use std::path::Path;

use image::codecs::hdr::HdrEncoder;
use image::codecs::openexr::OpenExrEncoder;
use image::{ImageEncoder, Rgb};
use kinetrace_engine::Framebuffer;

use crate::ShadeError;
use crate::output::write_atomically;

/// Writes `fb`'s linear pixels to `path` as a Radiance RGBE image, atomically. Negative and
/// not-a-number channels, which RGBE cannot hold, are written as 0. Fails, naming the file,
/// when the framebuffer holds no linear pixels (the shading keeps them only when
/// `ShadingParams::hdr` is set).
pub fn write_hdr(fb: &Framebuffer, path: &Path) -> Result<(), ShadeError> {
    check(fb, path)?;
    let rgb: Vec<Rgb<f32>> = fb
        .hdr
        .iter()
        .map(|p| Rgb(p.map(|c| if c > 0.0 { c } else { 0.0 })))
        .collect();
    let (w, h) = (fb.width as usize, fb.height as usize);
    write_atomically(path, |out| {
        HdrEncoder::new(out)
            .encode(&rgb, w, h)
            .map_err(std::io::Error::other)
    })
}

/// Writes `fb`'s linear pixels to `path` as an OpenEXR image of 32-bit float RGB channels,
/// atomically. Fails, naming the file, when the framebuffer holds no linear pixels.
pub fn write_exr(fb: &Framebuffer, path: &Path) -> Result<(), ShadeError> {
    check(fb, path)?;
    let bytes: Vec<u8> = fb
        .hdr
        .as_flattened()
        .iter()
        .flat_map(|c| c.to_ne_bytes())
        .collect();
    write_atomically(path, |out| encode_exr(out, &bytes, fb.width, fb.height))
}

fn encode_exr(
    out: &mut (impl Write + Seek),
    bytes: &[u8],
    width: u32,
    height: u32,
) -> std::io::Result<()> {
    OpenExrEncoder::new(out)
        .write_image(bytes, width, height, image::ExtendedColorType::Rgb32F)
        .map_err(std::io::Error::other)
}

/// The framebuffer's linear pixels must be there, `width * height` of them.
fn check(fb: &Framebuffer, path: &Path) -> Result<(), ShadeError> {
    let n = fb.width as usize * fb.height as usize;
    if n == 0 || fb.hdr.len() != n {
        return Err(ShadeError::NoLinearPixels {
            path: path.to_owned(),
            width: fb.width,
            height: fb.height,
            hdr: fb.hdr.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 4x2 linear colours from dark to well above 1 (HDR), and a saturated one.
    fn frame() -> Framebuffer {
        let hdr = vec![
            [0.0, 0.0, 0.0],
            [0.01, 0.02, 0.03],
            [0.18, 0.18, 0.18],
            [0.5, 0.25, 0.125],
            [1.0, 1.0, 1.0],
            [2.5, 1.5, 0.75],
            [16.0, 8.0, 4.0],
            [100.0, 90.0, 80.0],
        ];
        Framebuffer {
            width: 4,
            height: 2,
            pixels: vec![[0, 0, 0, 255]; 8],
            hdr,
        }
    }

    fn read_back(path: &Path) -> Vec<[f32; 3]> {
        let img = image::open(path).unwrap();
        assert_eq!((img.width(), img.height()), (4, 2));
        assert!(
            matches!(
                img.color(),
                image::ColorType::Rgb32F | image::ColorType::Rgba32F
            ),
            "float pixels: {:?}",
            img.color()
        );
        img.to_rgb32f().pixels().map(|p| p.0).collect()
    }

    #[test]
    fn radiance_hdr_round_trips_within_rgbe_precision() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.hdr");
        let fb = frame();
        write_hdr(&fb, &path).unwrap();
        for (got, want) in read_back(&path).iter().zip(&fb.hdr) {
            // The shared exponent is the largest channel's: each channel is within 1/128 of
            // that channel (the mantissa's 8 bits, truncated), relative.
            let max = want.iter().copied().fold(0.0, f32::max);
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() <= max / 128.0 + 1e-6,
                    "{got:?} vs {want:?}"
                );
            }
        }
    }

    #[test]
    fn openexr_round_trips_f32_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.exr");
        let fb = frame();
        write_exr(&fb, &path).unwrap();
        assert_eq!(read_back(&path), fb.hdr);
    }

    #[test]
    fn refuses_a_framebuffer_without_linear_pixels() {
        let dir = tempfile::tempdir().unwrap();
        let fb = Framebuffer {
            hdr: Vec::new(),
            ..frame()
        };
        for name in ["a.hdr", "a.exr"] {
            let path = dir.path().join(name);
            let write = if name.ends_with("hdr") {
                write_hdr
            } else {
                write_exr
            };
            let err = write(&fb, &path).unwrap_err().to_string();
            assert!(
                err.contains(name) && err.contains("ShadingParams::hdr"),
                "{err}"
            );
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn a_missing_folder_fails_naming_the_file_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["m.hdr", "m.exr"] {
            let path = dir.path().join("no/such").join(name);
            let err = if name.ends_with("hdr") {
                write_hdr(&frame(), &path)
            } else {
                write_exr(&frame(), &path)
            }
            .unwrap_err()
            .to_string();
            assert!(err.contains(name), "{err}");
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn negative_channels_become_zero_in_rgbe() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("n.hdr");
        let mut fb = frame();
        fb.hdr[0] = [-1.0, f32::NAN, 0.5];
        write_hdr(&fb, &path).unwrap();
        let got = read_back(&path)[0];
        assert_eq!(got[0], 0.0);
        assert_eq!(got[1], 0.0);
        assert!((got[2] - 0.5).abs() < 0.5 / 128.0, "{got:?}");
    }
}
