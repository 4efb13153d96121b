//! The shade and output stages: each pixel's hit is shaded from the mesh's interpolated
//! normal, the material's base colour and the point light (Lambert, hard shadows from the
//! trace stage's occlusion rays), misses get a sky gradient, and frames are written as PNG
//! files without ever leaving a half-written file behind.

mod error;
mod plugin;
mod png;
mod shade;

pub use error::ShadeError;
pub use plugin::{PngOutput, ShadePlugin, ShadingSettings};
pub use png::write_png;
pub use shade::{ShadeObject, ShadeObjects, ShadingParams, linear_to_srgb8, shade_pixels};
