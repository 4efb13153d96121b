//! PNG output: encode to a temporary file beside the target, then rename, so a reader (or a
//! failure halfway) never sees a partial image.

use std::io::BufWriter;
use std::path::Path;

use image::{ImageEncoder, codecs::png::PngEncoder};
use kinetrace_engine::Framebuffer;

use crate::ShadeError;

/// Writes `fb` to `path` as an RGBA8 PNG, atomically.
pub fn write_png(fb: &Framebuffer, path: &Path) -> Result<(), ShadeError> {
    if fb.pixels.len() != fb.width as usize * fb.height as usize || fb.pixels.is_empty() {
        return Err(ShadeError::BadFramebuffer {
            path: path.to_owned(),
            width: fb.width,
            height: fb.height,
            pixels: fb.pixels.len(),
        });
    }
    let io = |source| ShadeError::Write {
        path: path.to_owned(),
        source,
    };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        let bytes: &[u8] = fb.pixels.as_flattened();
        PngEncoder::new(&mut w)
            .write_image(bytes, fb.width, fb.height, image::ExtendedColorType::Rgba8)
            .map_err(std::io::Error::other)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_a_readable_png_and_refuses_bad_buffers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.png");
        let fb = Framebuffer {
            width: 2,
            height: 1,
            pixels: vec![[255, 0, 0, 255], [0, 0, 255, 255]],
            ..Framebuffer::default()
        };
        write_png(&fb, &path).unwrap();
        let img = image::open(&path).unwrap().to_rgba8();
        assert_eq!(img.get_pixel(1, 0).0, [0, 0, 255, 255]);
        let bad = Framebuffer {
            width: 3,
            height: 1,
            pixels: vec![[0; 4]],
            ..Framebuffer::default()
        };
        assert!(write_png(&bad, &dir.path().join("b.png")).is_err());
        assert!(!dir.path().join("b.png").exists());
        let missing_dir = dir.path().join("no/such/dir/c.png");
        let err = write_png(&fb, &missing_dir).unwrap_err().to_string();
        assert!(err.contains("c.png"), "{err}");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "no temporary file left"
        );
    }
}
