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
}
