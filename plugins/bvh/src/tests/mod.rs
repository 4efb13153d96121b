//! The crate's tests: every build checked with `validate()`, every traversal checked
//! against the engine's brute-force reference (proptest draws the cases, seeded), closed
//! meshes checked for watertightness, the two-level structure checked against the flattened
//! scene, refits checked against brute force over the posed triangles (and the quality
//! monitor against smooth and incoherent motion), and the plugin checked frame by frame in
//! an `App`, static, rigid and deforming entities alike.

mod bake;
mod brute;
mod deform_system;
mod edge;
mod frustum;
mod packet;
mod refit;
mod restructure;
mod system;
mod tlas;
mod util;
mod watertight;
