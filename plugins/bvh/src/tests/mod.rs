//! The crate's tests: every build checked with `validate()`, every traversal checked
//! against the engine's brute-force reference (proptest draws the cases, seeded), closed
//! meshes checked for watertightness, the two-level structure checked against the flattened
//! scene, and the plugin checked frame by frame in an `App`.

mod brute;
mod edge;
mod system;
mod tlas;
mod util;
mod watertight;
