//! Animations: every frame of a render in one animated GIF or animated PNG (APNG) file.
//!
//! Frames are kept in memory as they come ([`Animation::push`]): a GIF's quantised to its
//! palette and compressed at once, an APNG's as RGBA8. Nothing is written until
//! [`Animation::finish`], which writes the whole file atomically (a temporary file beside it,
//! then a rename), so a failed or interrupted render never leaves a partial animation.
//! Frames are shown `1 / fps` seconds each and the animation repeats forever.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, PoisonError};

use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, RgbaImage};
use kinetrace_engine::Framebuffer;

use crate::ShadeError;
use crate::output::write_atomically;

/// The animated file formats.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AnimationFormat {
    /// Animated GIF: 256 colours a frame (quantised with NeuQuant when a frame has more),
    /// delays in hundredths of a second.
    Gif,
    /// Animated PNG: lossless RGBA8, delays as exact fractions of a second.
    Apng,
}

/// An animation being recorded: frames in memory, written to `path` by [`Animation::finish`].
pub struct Animation {
    format: AnimationFormat,
    path: PathBuf,
    fps: f64,
    /// Width and height of the first frame; every frame must match.
    size: Option<(u32, u32)>,
    frames: usize,
    store: Store,
}

/// What is kept of the frames so far.
enum Store {
    /// The GIF encoded so far (header, palette-indexed and LZW-compressed frames).
    Gif {
        encoder: Option<GifEncoder<SharedBuffer>>,
        bytes: SharedBuffer,
    },
    /// The APNG's frames, RGBA8, each `width * height * 4` bytes.
    Apng(Vec<Vec<u8>>),
}

impl std::fmt::Debug for Animation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Animation")
            .field("format", &self.format)
            .field("path", &self.path)
            .field("fps", &self.fps)
            .field("size", &self.size)
            .field("frames", &self.frames)
            .finish_non_exhaustive()
    }
}

/// A byte buffer the GIF encoder writes into and that is taken back when it is done (image's
/// `GifEncoder` does not hand its writer back; dropping it writes the GIF trailer).
#[derive(Clone, Default)]
struct SharedBuffer(Arc<Mutex<Vec<u8>>>);

impl SharedBuffer {
    fn take(&self) -> Vec<u8> {
        std::mem::take(&mut *self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }
}

impl Write for SharedBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// NeuQuant's sampling factor for frames of more than 256 colours: 1 is the best and slowest,
/// 30 the fastest; 10 is the usual compromise.
const GIF_SPEED: i32 = 10;

impl Animation {
    /// An empty animation to be written to `path`, showing `fps` frames a second (kinetrace's
    /// clips play at 30: frame f at t = f / 30 s).
    pub fn new(format: AnimationFormat, path: impl Into<PathBuf>, fps: f64) -> Self {
        let store = match format {
            AnimationFormat::Gif => {
                let bytes = SharedBuffer::default();
                Store::Gif {
                    encoder: None,
                    bytes,
                }
            }
            AnimationFormat::Apng => Store::Apng(Vec::new()),
        };
        Self {
            format,
            path: path.into(),
            fps: if fps.is_finite() && fps > 0.0 {
                fps
            } else {
                30.0
            },
            size: None,
            frames: 0,
            store,
        }
    }

    /// The file it will be written to.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Its format.
    pub fn format(&self) -> AnimationFormat {
        self.format
    }

    /// Frames recorded so far.
    pub fn len(&self) -> usize {
        self.frames
    }

    /// True before the first frame.
    pub fn is_empty(&self) -> bool {
        self.frames == 0
    }

    /// Frames per second it plays at.
    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// Adds `fb`'s pixels as the next frame (nothing is written to disk yet). Fails, naming
    /// the file, when the framebuffer is inconsistent, differs in size from the first frame,
    /// or (GIF) is larger than 65535 pixels a side.
    pub fn push(&mut self, fb: &Framebuffer) -> Result<(), ShadeError> {
        let path = &self.path;
        if fb.pixels.len() != fb.width as usize * fb.height as usize || fb.pixels.is_empty() {
            return Err(ShadeError::BadFramebuffer {
                path: path.clone(),
                width: fb.width,
                height: fb.height,
                pixels: fb.pixels.len(),
            });
        }
        let (first_width, first_height) = *self.size.get_or_insert((fb.width, fb.height));
        if (fb.width, fb.height) != (first_width, first_height) {
            return Err(ShadeError::FrameSize {
                path: path.clone(),
                index: self.frames,
                width: fb.width,
                height: fb.height,
                first_width,
                first_height,
            });
        }
        let bytes = fb.pixels.as_flattened().to_vec();
        let delay = self.gif_delay();
        match &mut self.store {
            Store::Gif {
                encoder,
                bytes: buf,
            } => {
                let encoder = match encoder {
                    Some(e) => e,
                    None => {
                        let mut e = GifEncoder::new_with_speed(buf.clone(), GIF_SPEED);
                        e.set_repeat(Repeat::Infinite)
                            .map_err(|e| encode(path, e))?;
                        encoder.insert(e)
                    }
                };
                let image = RgbaImage::from_raw(fb.width, fb.height, bytes)
                    .expect("the buffer holds width * height pixels");
                let frame = image::Frame::from_parts(image, 0, 0, delay);
                encoder.encode_frame(frame).map_err(|e| encode(path, e))?;
            }
            Store::Apng(frames) => frames.push(bytes),
        }
        self.frames += 1;
        Ok(())
    }

    /// A GIF frame's delay: `1 / fps` seconds, which the encoder rounds down to hundredths
    /// (30 fps: 3/100 s).
    fn gif_delay(&self) -> Delay {
        let ms = (1000.0 / self.fps).round().clamp(1.0, f64::from(u32::MAX)) as u32;
        Delay::from_numer_denom_ms(ms, 1)
    }

    /// An APNG frame's delay as the fraction `numerator / denominator` seconds: `1 / fps`
    /// exactly when fps is a whole number up to 65535, else the nearest thousandths.
    fn apng_delay(&self) -> (u16, u16) {
        if self.fps.fract() == 0.0 && self.fps <= f64::from(u16::MAX) {
            (1, self.fps as u16)
        } else {
            let ms = (1000.0 / self.fps).round().clamp(1.0, f64::from(u16::MAX));
            (ms as u16, 1000)
        }
    }

    /// Writes the animation to its file, atomically (a temporary file beside it, then a
    /// rename): on failure, which names the file, nothing is left behind.
    pub fn finish(self) -> Result<(), ShadeError> {
        let Some((width, height)) = self.size else {
            return Err(ShadeError::NoFrames { path: self.path });
        };
        match self.store {
            Store::Gif { encoder, bytes } => {
                // Dropping the encoder writes the trailer into `bytes`.
                drop(encoder);
                let bytes = bytes.take();
                write_atomically(&self.path, |w| w.write_all(&bytes))
            }
            Store::Apng(ref frames) => {
                let (num, den) = self.apng_delay();
                write_atomically(&self.path, |w| {
                    write_apng(w, width, height, frames, num, den).map_err(std::io::Error::other)
                })
            }
        }
    }
}

fn encode(path: &Path, e: image::ImageError) -> ShadeError {
    ShadeError::Write {
        path: path.to_owned(),
        source: std::io::Error::other(e),
    }
}

/// Encodes `frames` (RGBA8, `width x height`) as an APNG playing forever, each shown
/// `num / den` seconds. The first frame is the default image too, so viewers without APNG
/// support show it.
fn write_apng(
    w: &mut impl Write,
    width: u32,
    height: u32,
    frames: &[Vec<u8>],
    num: u16,
    den: u16,
) -> Result<(), png::EncodingError> {
    // Frames held in memory number far fewer than 2^32.
    let count = u32::try_from(frames.len()).unwrap_or(u32::MAX);
    let mut encoder = png::Encoder::new(w, width, height);
    encoder.set_color(png::ColorType::Rgba);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    encoder.set_animated(count, 0)?;
    encoder.set_frame_delay(num, den)?;
    let mut writer = encoder.write_header()?;
    for frame in frames {
        writer.write_image_data(frame)?;
    }
    writer.finish()
}

#[cfg(test)]
mod tests {
    use std::io::BufReader;

    use image::AnimationDecoder;
    use image::codecs::gif::GifDecoder;

    use super::*;
    use crate::output::tests::files_in;

    /// Two 3x2 frames: a few flat colours, then the same shifted.
    fn frames() -> [Framebuffer; 2] {
        let colours = [
            [255, 0, 0, 255],
            [0, 255, 0, 255],
            [0, 0, 255, 255],
            [255, 255, 255, 255],
            [0, 0, 0, 255],
            [200, 120, 40, 255],
        ];
        let fb = |shift: usize| Framebuffer {
            width: 3,
            height: 2,
            pixels: (0..6).map(|i| colours[(i + shift) % 6]).collect(),
            ..Framebuffer::default()
        };
        [fb(0), fb(1)]
    }

    /// A frame of more than 256 colours, for the GIF's quantisation.
    fn gradient(width: u32, height: u32) -> Framebuffer {
        Framebuffer {
            width,
            height,
            pixels: (0..width * height)
                .map(|i| {
                    let (x, y) = (i % width, i / width);
                    [(x * 255 / width) as u8, (y * 255 / height) as u8, 128, 255]
                })
                .collect(),
            ..Framebuffer::default()
        }
    }

    /// Every frame of the GIF at `path`.
    fn gif_frames(path: &Path) -> Vec<image::Frame> {
        let file = BufReader::new(std::fs::File::open(path).unwrap());
        GifDecoder::new(file)
            .unwrap()
            .into_frames()
            .collect_frames()
            .unwrap()
    }

    fn record(format: AnimationFormat, path: &Path, fbs: &[Framebuffer]) -> Animation {
        let mut anim = Animation::new(format, path, 30.0);
        for fb in fbs {
            anim.push(fb).unwrap();
        }
        anim
    }

    #[test]
    fn gif_round_trips_two_frames_and_the_delay() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.gif");
        let fbs = frames();
        let anim = record(AnimationFormat::Gif, &path, &fbs);
        assert_eq!(anim.len(), 2);
        assert!(files_in(dir.path()).is_empty(), "nothing before finish");
        anim.finish().unwrap();
        assert_eq!(files_in(dir.path()), ["a.gif"], "no temporary file left");

        let decoded = gif_frames(&path);
        assert_eq!(decoded.len(), 2);
        for (frame, fb) in decoded.iter().zip(&fbs) {
            // Six colours fit the palette: exact.
            let px: Vec<[u8; 4]> = frame.buffer().pixels().map(|p| p.0).collect();
            assert_eq!(px, fb.pixels);
            // 1/30 s, in the GIF's hundredths: 3/100.
            let (num, den) = frame.delay().numer_denom_ms();
            assert_eq!(f64::from(num) / f64::from(den), 30.0);
        }
    }

    #[test]
    fn gif_quantises_many_colours_closely() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.gif");
        let fbs = [gradient(256, 128), gradient(256, 128)];
        record(AnimationFormat::Gif, &path, &fbs).finish().unwrap();
        let decoded = gif_frames(&path);
        assert_eq!(decoded.len(), 2);
        let first = decoded[0].buffer();
        assert_eq!(first.dimensions(), (256, 128));
        let (mut worst, mut sum) = (0, 0u64);
        for (p, q) in first.pixels().zip(&fbs[0].pixels) {
            for (a, b) in p.0.iter().zip(q).take(3) {
                let d = a.abs_diff(*b);
                worst = worst.max(d);
                sum += u64::from(d);
            }
            assert_eq!(p.0[3], 255);
        }
        // NeuQuant's 256 colours over a 256x128 two-channel gradient (32768 colours): about
        // 4 levels off on average, a few dozen at worst.
        let mean = sum as f64 / (3.0 * 256.0 * 128.0);
        assert!(
            mean <= 6.0 && worst <= 40,
            "within the palette's quantisation: mean {mean}, worst {worst}"
        );
    }

    #[test]
    fn apng_round_trips_exactly_with_the_delay() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.apng");
        let fbs = [frames()[0].clone(), frames()[1].clone(), gradient(3, 2)];
        let anim = record(AnimationFormat::Apng, &path, &fbs);
        assert!(files_in(dir.path()).is_empty(), "nothing before finish");
        anim.finish().unwrap();
        assert_eq!(files_in(dir.path()), ["a.apng"]);

        let file = BufReader::new(std::fs::File::open(&path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let actl = reader.info().animation_control.unwrap();
        assert_eq!((actl.num_frames, actl.num_plays), (3, 0));
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        for fb in &fbs {
            let info = reader.next_frame(&mut buf).unwrap();
            let fctl = reader.info().frame_control.unwrap();
            assert_eq!((fctl.delay_num, fctl.delay_den), (1, 30));
            assert_eq!((fctl.width, fctl.height), (3, 2));
            assert_eq!(info.color_type, png::ColorType::Rgba);
            assert_eq!(&buf[..info.buffer_size()], fb.pixels.as_flattened());
        }
        // Viewers without APNG support show the first frame.
        let still = image::open(&path).unwrap().to_rgba8();
        assert_eq!(still.as_raw(), fbs[0].pixels.as_flattened());
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        for (format, name) in [
            (AnimationFormat::Gif, "x.gif"),
            (AnimationFormat::Apng, "x.apng"),
        ] {
            let path = dir.path().join("no/such/folder").join(name);
            let err = record(format, &path, &frames()).finish().unwrap_err();
            assert!(err.to_string().contains(name), "{err}");
        }
        assert!(files_in(dir.path()).is_empty());
    }

    #[test]
    fn refuses_inconsistent_frames_and_no_frames() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.apng");
        let mut anim = Animation::new(AnimationFormat::Apng, &path, 30.0);
        anim.push(&frames()[0]).unwrap();
        let err = anim.push(&gradient(4, 4)).unwrap_err().to_string();
        assert!(err.contains("b.apng") && err.contains("4x4"), "{err}");
        let bad = Framebuffer {
            width: 3,
            height: 2,
            pixels: vec![[0; 4]],
            ..Framebuffer::default()
        };
        assert!(anim.push(&bad).is_err());
        assert_eq!(anim.len(), 1);
        let empty = Animation::new(AnimationFormat::Gif, dir.path().join("e.gif"), 30.0);
        let err = empty.finish().unwrap_err().to_string();
        assert!(err.contains("e.gif"), "{err}");
        assert!(files_in(dir.path()).is_empty());
    }

    #[test]
    fn delays_follow_the_frame_rate() {
        let a = Animation::new(AnimationFormat::Apng, "a.apng", 24.0);
        assert_eq!(a.apng_delay(), (1, 24));
        let b = Animation::new(AnimationFormat::Apng, "b.apng", 29.97);
        assert_eq!(b.apng_delay(), (33, 1000));
        let g = Animation::new(AnimationFormat::Gif, "c.gif", 30.0);
        assert_eq!(g.gif_delay().numer_denom_ms(), (33, 1));
        let z = Animation::new(AnimationFormat::Gif, "d.gif", 0.0);
        assert_eq!(z.fps(), 30.0);
    }
}
