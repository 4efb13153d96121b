//! The shade and output stages: each pixel's hit is shaded from the mesh's interpolated
//! normal, the material's base colour and the point light (Lambert, hard shadows from the
//! trace stage's occlusion rays), misses get a sky gradient, and frames are written without
//! ever leaving a half-written file behind: as PNG files ([`PngOutput`]), or in the format the
//! file's extension names ([`FrameOutput`]: PNG, animated PNG, animated GIF, Radiance HDR,
//! OpenEXR; see [`OutputFormat`]).

mod anim;
mod error;
mod hdr;
mod output;
mod plugin;
mod png;
mod shade;

pub use anim::{Animation, AnimationFormat};
pub use error::ShadeError;
pub use hdr::{write_exr, write_hdr};
pub use output::{FrameOutput, OutputFormat};
pub use plugin::{PngOutput, ShadePlugin, ShadingSettings, TimeRaycastColumn};
pub use png::write_png;
pub use shade::{
    ShadeMode, ShadeObject, ShadeObjects, ShadingParams, Srgb8, linear_to_srgb8, shade_pixels,
};
