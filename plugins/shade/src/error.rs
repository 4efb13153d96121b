//! The shade crate's errors.

use std::path::PathBuf;

/// What went wrong handing a frame on.
#[derive(Debug, thiserror::Error)]
pub enum ShadeError {
    /// The image could not be encoded or written.
    #[error("writing {path}: {source}")]
    Write {
        /// The file that was being written.
        path: PathBuf,
        /// What failed.
        #[source]
        source: std::io::Error,
    },
    /// The framebuffer's size does not match its pixel count.
    #[error("{path}: framebuffer is {width}x{height} but holds {pixels} pixels")]
    BadFramebuffer {
        /// The file that was to be written.
        path: PathBuf,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Pixels held.
        pixels: usize,
    },
    /// The output file's extension names no format kinetrace writes.
    #[error(
        "{path}: cannot write this kind of file; the output's extension must be one of {}",
        crate::OutputFormat::SUPPORTED
    )]
    UnsupportedFormat {
        /// The output file.
        path: PathBuf,
    },
    /// Several frames were asked of a one-image format without `{frame}` in the file name
    /// (or `{frame}` in the name of an animation, which holds every frame in one file).
    #[error("{path}: {reason}")]
    FramePattern {
        /// The output file name, as given.
        path: PathBuf,
        /// What is wrong and what to do.
        reason: String,
    },
    /// A float output (Radiance HDR, OpenEXR) was handed a framebuffer without linear pixels:
    /// the shading was not asked to keep them (`ShadingParams::hdr`).
    #[error(
        "{path}: the framebuffer is {width}x{height} but holds {hdr} linear pixels \
         (float outputs need ShadingParams::hdr)"
    )]
    NoLinearPixels {
        /// The file that was to be written.
        path: PathBuf,
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Linear pixels held.
        hdr: usize,
    },
    /// An animation's frame differs in size from its first frame.
    #[error(
        "{path}: frame {index} is {width}x{height}, the animation's first frame {first_width}x{first_height}"
    )]
    FrameSize {
        /// The animation file.
        path: PathBuf,
        /// The frame's index in the animation (0 for the first).
        index: usize,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The first frame's width.
        first_width: u32,
        /// The first frame's height.
        first_height: u32,
    },
    /// An animation was finished without any frame.
    #[error("{path}: no frames to write")]
    NoFrames {
        /// The animation file.
        path: PathBuf,
    },
}
