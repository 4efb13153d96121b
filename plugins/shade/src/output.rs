//! Frame outputs chosen by the file's extension: [`OutputFormat`], and the [`FrameOutput`]
//! resource that `ShadePlugin` writes each shaded frame to in `Stage::Output`.
//!
//! | extension | what is written |
//! | --- | --- |
//! | `.png` | one PNG; with `{frame}` in the name, one PNG per frame; several frames without `{frame}`: one animated PNG |
//! | `.apng` | one animated PNG (APNG) of every frame |
//! | `.gif` | one animated GIF of every frame (256 colours a frame) |
//! | `.hdr` | Radiance RGBE of the linear pixels; several frames need `{frame}` |
//! | `.exr` | OpenEXR (32-bit float RGB) of the linear pixels; several frames need `{frame}` |
//!
//! Any other extension is refused when the output is made, naming the file, before anything
//! renders. Animations are kept in memory and written once, by [`FrameOutput::finish`], when
//! the render ends; every file is written to a temporary file beside it and then renamed, so
//! no reader ever sees half an image. Float outputs ask the shading for linear pixels
//! ([`crate::ShadingParams::hdr`]) by themselves.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use kinetrace_engine::{FrameClock, FrameStats, Framebuffer, Stage};

use crate::{Animation, AnimationFormat, ShadeError, ShadingSettings, write_exr, write_hdr};

/// What kind of file frames are written as.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum OutputFormat {
    /// One PNG (RGBA8, sRGB) per file.
    Png,
    /// Every frame in one animated PNG.
    Apng,
    /// Every frame in one animated GIF.
    Gif,
    /// One Radiance RGBE image of the linear pixels per file.
    Hdr,
    /// One OpenEXR image of the linear pixels (32-bit float RGB) per file.
    Exr,
}

impl OutputFormat {
    /// The extensions understood, for messages.
    pub const SUPPORTED: &'static str = ".png, .apng, .gif, .hdr, .exr";

    /// The format `path`'s extension names (case does not matter): `.png` is [`Self::Png`]
    /// here, [`FrameOutput::new`] makes it an APNG for several frames without `{frame}`.
    pub fn from_path(path: &Path) -> Result<Self, ShadeError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        Ok(match ext.as_deref() {
            Some("png") => Self::Png,
            Some("apng") => Self::Apng,
            Some("gif") => Self::Gif,
            Some("hdr") => Self::Hdr,
            Some("exr") => Self::Exr,
            _ => {
                return Err(ShadeError::UnsupportedFormat {
                    path: path.to_owned(),
                });
            }
        })
    }

    /// The animation format, for the formats holding every frame in one file.
    pub fn animation(self) -> Option<AnimationFormat> {
        match self {
            Self::Apng => Some(AnimationFormat::Apng),
            Self::Gif => Some(AnimationFormat::Gif),
            Self::Png | Self::Hdr | Self::Exr => None,
        }
    }

    /// True for the formats written from the linear pixels ([`Framebuffer::hdr`]).
    pub fn needs_linear(self) -> bool {
        matches!(self, Self::Hdr | Self::Exr)
    }

    /// A short name for messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Png => "PNG",
            Self::Apng => "animated PNG",
            Self::Gif => "GIF",
            Self::Hdr => "Radiance HDR",
            Self::Exr => "OpenEXR",
        }
    }
}

/// Where and how frames go: a file name `pattern` and the [`OutputFormat`] its extension
/// names (see the module docs). The files written and the first error are recorded here for
/// the host to report; a host rendering an animation calls [`FrameOutput::finish`] after the
/// last frame (nothing else writes it).
///
/// [`crate::PngOutput`] is the PNG-only output of old; this one is the general case.
#[derive(Resource, Debug)]
pub struct FrameOutput {
    /// File name pattern; `{frame}` is replaced by the zero-padded frame number.
    pub pattern: String,
    /// What is written.
    pub format: OutputFormat,
    /// Files written so far (an animation's only once finished).
    pub written: Vec<PathBuf>,
    /// The first failure, if any; no more frames are written after it.
    pub error: Option<ShadeError>,
    /// The animation being recorded (from the first frame until finished).
    animation: Option<Animation>,
}

impl FrameOutput {
    /// An output writing `frames` frames (the count matters only to `.png`, `.hdr` and
    /// `.exr`) to `pattern`, in the format its extension names:
    ///
    /// - `.png`: one file when `frames` is 1 or the name holds `{frame}` (a host writing
    ///   more frames than it said without `{frame}` rewrites the one file), else one APNG;
    /// - `.apng`, `.gif`: one animation; `{frame}` in the name is refused (it would number
    ///   files that the animation holds in one);
    /// - `.hdr`, `.exr`: `{frame}` is required for several frames.
    ///
    /// Any other extension is refused. The errors name the file.
    pub fn new(pattern: impl Into<String>, frames: u64) -> Result<Self, ShadeError> {
        let pattern = pattern.into();
        let path = Path::new(&pattern);
        let numbered = pattern.contains("{frame}");
        let several = frames > 1;
        let format = match OutputFormat::from_path(path)? {
            OutputFormat::Png if several && !numbered => OutputFormat::Apng,
            f @ (OutputFormat::Apng | OutputFormat::Gif) if numbered => {
                return Err(ShadeError::FramePattern {
                    path: path.to_owned(),
                    reason: format!(
                        "an {} holds every frame in one file: remove `{{frame}}` from the name \
                         (or write .png files numbered by `{{frame}}`)",
                        f.name()
                    ),
                });
            }
            f @ (OutputFormat::Hdr | OutputFormat::Exr) if several && !numbered => {
                return Err(ShadeError::FramePattern {
                    path: path.to_owned(),
                    reason: format!(
                        "{frames} frames do not fit one {} image: put `{{frame}}` in the name \
                         for one file per frame",
                        f.name()
                    ),
                });
            }
            f => f,
        };
        Ok(Self {
            pattern,
            format,
            written: Vec::new(),
            error: None,
            animation: None,
        })
    }

    /// The file `frame` goes to: the pattern with `{frame}` replaced by the frame number, four
    /// digits at least (an animation's one file for every frame).
    pub fn path_for(&self, frame: u64) -> PathBuf {
        PathBuf::from(self.pattern.replace("{frame}", &format!("{frame:04}")))
    }

    /// Frames recorded into the animation and not yet written.
    pub fn pending(&self) -> usize {
        self.animation.as_ref().map_or(0, Animation::len)
    }

    /// Hands `fb`, frame number `frame`, on: written at once to its own file, or added to the
    /// animation (shown `1 / fps` s, the frame rate of the first frame recorded). A failure
    /// is kept in [`FrameOutput::error`] and stops all writing.
    pub fn record(&mut self, fb: &Framebuffer, frame: u64, fps: f64) {
        if self.error.is_some() {
            return;
        }
        let path = self.path_for(frame);
        let result = match self.format {
            OutputFormat::Png => crate::write_png(fb, &path),
            OutputFormat::Hdr => write_hdr(fb, &path),
            OutputFormat::Exr => write_exr(fb, &path),
            OutputFormat::Apng | OutputFormat::Gif => {
                let format = self.format.animation().expect("an animated format");
                let anim = self
                    .animation
                    .get_or_insert_with(|| Animation::new(format, path.clone(), fps));
                match anim.push(fb) {
                    Ok(()) => return,
                    Err(e) => Err(e),
                }
            }
        };
        match result {
            Ok(()) => self.written.push(path),
            Err(e) => self.error = Some(e),
        }
    }

    /// Ends the output: writes the animation recorded (if any), atomically, and returns the
    /// first error of the whole output (which it takes out of [`FrameOutput::error`]); after
    /// an error the animation is dropped unwritten. Calling it again does nothing more.
    pub fn finish(&mut self) -> Result<(), ShadeError> {
        if let Some(e) = self.error.take() {
            self.animation = None;
            return Err(e);
        }
        if let Some(anim) = self.animation.take() {
            let path = anim.path().to_owned();
            anim.finish()?;
            self.written.push(path);
        }
        Ok(())
    }
}

/// Registers [`FrameOutput`]'s systems: asking the shading for linear pixels in
/// `Stage::Trace` (ordered before the shading) when the format needs them, and writing in `Stage::Output`.
pub(crate) fn add_systems(app: &mut App) {
    app.add_systems(
        PostUpdate,
        (
            request_linear_pixels
                .in_set(Stage::Trace)
                .run_if(resource_exists::<FrameOutput>),
            write_frame_output
                .in_set(Stage::Output)
                .after(crate::plugin::write_frame)
                .run_if(resource_exists::<FrameOutput>),
        ),
    );
}

/// Turns [`crate::ShadingParams::hdr`] on for float outputs (never off: another user may
/// want them).
fn request_linear_pixels(out: Res<FrameOutput>, mut settings: ResMut<ShadingSettings>) {
    if out.format.needs_linear() && !settings.0.hdr {
        settings.0.hdr = true;
    }
}

fn write_frame_output(
    fb: Res<Framebuffer>,
    clock: Res<FrameClock>,
    mut out: ResMut<FrameOutput>,
    mut stats: ResMut<FrameStats>,
) {
    if out.error.is_some() {
        return;
    }
    let start = Instant::now();
    out.record(&fb, clock.frame, clock.fps);
    stats.output_ms = start.elapsed().as_secs_f64() * 1e3;
}

/// Writes `path` through `write`, atomically: into `path` + `.tmp`, synced, then renamed over
/// `path`. On failure the temporary file is removed and the error names `path`.
pub(crate) fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), ShadeError> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        write(&mut w)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|source| ShadeError::Write {
        path: path.to_owned(),
        source,
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn fb(shade: u8) -> Framebuffer {
        Framebuffer {
            width: 2,
            height: 2,
            pixels: vec![[shade, 255 - shade, 7, 255]; 4],
            hdr: vec![[f32::from(shade) / 64.0, 0.5, 2.0]; 4],
        }
    }

    /// The names of the files in `dir`, sorted.
    pub(crate) fn files_in(dir: &Path) -> Vec<String> {
        let mut names: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn the_extension_chooses_the_format() {
        let f = |p: &str, n| FrameOutput::new(p, n).map(|o| o.format);
        assert_eq!(f("a.png", 1).unwrap(), OutputFormat::Png);
        assert_eq!(f("a_{frame}.png", 5).unwrap(), OutputFormat::Png);
        assert_eq!(f("a.png", 5).unwrap(), OutputFormat::Apng);
        assert_eq!(f("A.PNG", 2).unwrap(), OutputFormat::Apng);
        assert_eq!(f("a.apng", 1).unwrap(), OutputFormat::Apng);
        assert_eq!(f("a.gif", 9).unwrap(), OutputFormat::Gif);
        assert_eq!(f("a.hdr", 1).unwrap(), OutputFormat::Hdr);
        assert_eq!(f("a{frame}.exr", 3).unwrap(), OutputFormat::Exr);
        assert!(OutputFormat::Exr.needs_linear() && !OutputFormat::Gif.needs_linear());
    }

    #[test]
    fn a_bad_extension_is_refused_naming_the_file_and_the_choices() {
        for name in ["out/shot.jpg", "out/shot", "noext.", "x.png.bak"] {
            let err = FrameOutput::new(name, 1).unwrap_err().to_string();
            assert!(err.contains(name), "{err}");
            for ext in [".png", ".apng", ".gif", ".hdr", ".exr"] {
                assert!(err.contains(ext), "{err}");
            }
        }
    }

    #[test]
    fn frame_numbers_where_they_are_needed_only() {
        let err = FrameOutput::new("d/f.exr", 2).unwrap_err().to_string();
        assert!(err.contains("d/f.exr") && err.contains("{frame}"), "{err}");
        assert!(FrameOutput::new("f.hdr", 2).is_err());
        assert!(FrameOutput::new("f.hdr", 1).is_ok());
        let err = FrameOutput::new("g_{frame}.gif", 2)
            .unwrap_err()
            .to_string();
        assert!(err.contains("g_{frame}.gif"), "{err}");
        assert!(FrameOutput::new("g_{frame}.apng", 1).is_err());
    }

    #[test]
    fn numbered_files_are_written_frame_by_frame() {
        let dir = tempfile::tempdir().unwrap();
        for ext in ["png", "hdr", "exr"] {
            let pattern = dir.path().join(format!("f_{{frame}}.{ext}"));
            let mut out = FrameOutput::new(pattern.to_str().unwrap(), 2).unwrap();
            out.record(&fb(10), 7, 30.0);
            out.record(&fb(20), 8, 30.0);
            out.finish().unwrap();
            assert!(out.error.is_none());
            assert_eq!(
                out.written,
                [7, 8].map(|f| dir.path().join(format!("f_000{f}.{ext}")))
            );
            for p in &out.written {
                image::open(p).unwrap();
            }
        }
        assert_eq!(files_in(dir.path()).len(), 6);
    }

    #[test]
    fn an_animation_is_written_once_when_finished() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("clip.png");
        let mut out = FrameOutput::new(path.to_str().unwrap(), 3).unwrap();
        assert_eq!(out.format, OutputFormat::Apng);
        for f in 0..3 {
            out.record(&fb(f * 40), u64::from(f), 30.0);
        }
        assert_eq!(out.pending(), 3);
        assert!(out.written.is_empty() && files_in(dir.path()).is_empty());
        out.finish().unwrap();
        assert_eq!(out.written, std::slice::from_ref(&path));
        assert_eq!(files_in(dir.path()), ["clip.png"]);
        out.finish().unwrap();
        assert_eq!(out.written.len(), 1, "finishing twice writes nothing more");
        let file = std::io::BufReader::new(File::open(&path).unwrap());
        let reader = png::Decoder::new(file).read_info().unwrap();
        assert_eq!(reader.info().animation_control.unwrap().num_frames, 3);
    }

    #[test]
    fn errors_stop_the_output_and_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing/a.gif");
        let mut out = FrameOutput::new(path.to_str().unwrap(), 2).unwrap();
        out.record(&fb(1), 0, 30.0);
        out.record(&fb(2), 1, 30.0);
        let err = out.finish().unwrap_err().to_string();
        assert!(err.contains("a.gif"), "{err}");
        assert!(files_in(dir.path()).is_empty(), "no temporary file");

        // A frame that cannot be recorded (no linear pixels for EXR) ends the output.
        let exr = dir.path().join("e_{frame}.exr");
        let mut out = FrameOutput::new(exr.to_str().unwrap(), 2).unwrap();
        let no_hdr = Framebuffer {
            hdr: Vec::new(),
            ..fb(0)
        };
        out.record(&no_hdr, 0, 30.0);
        out.record(&fb(0), 1, 30.0);
        assert!(out.written.is_empty());
        let err = out.finish().unwrap_err().to_string();
        assert!(err.contains("e_0000.exr"), "{err}");
        assert!(files_in(dir.path()).is_empty());
    }

    #[test]
    fn the_plugin_asks_for_linear_pixels_and_writes_frames() {
        let dir = tempfile::tempdir().unwrap();
        let pattern = dir.path().join("p_{frame}.exr");
        let mut app = App::new();
        app.init_resource::<ShadingSettings>()
            .init_resource::<FrameClock>()
            .init_resource::<FrameStats>()
            .insert_resource(fb(3))
            .insert_resource(FrameOutput::new(pattern.to_str().unwrap(), 2).unwrap());
        add_systems(&mut app);
        assert!(!app.world().resource::<ShadingSettings>().0.hdr);
        app.world_mut().resource_mut::<FrameClock>().frame = 4;
        app.update();
        assert!(app.world().resource::<ShadingSettings>().0.hdr);
        let mut out = app.world_mut().resource_mut::<FrameOutput>();
        out.finish().unwrap();
        assert_eq!(out.written, [dir.path().join("p_0004.exr")]);

        // A PNG output leaves the setting alone.
        let mut app = App::new();
        app.init_resource::<ShadingSettings>()
            .init_resource::<FrameClock>()
            .init_resource::<FrameStats>()
            .insert_resource(fb(3))
            .insert_resource(
                FrameOutput::new(dir.path().join("q.gif").to_str().unwrap(), 2).unwrap(),
            );
        add_systems(&mut app);
        app.update();
        app.update();
        assert!(!app.world().resource::<ShadingSettings>().0.hdr);
        assert_eq!(app.world().resource::<FrameOutput>().pending(), 2);
    }
}
