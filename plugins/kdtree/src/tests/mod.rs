//! The crate's tests: every build validated, every traversal checked against the engine's
//! brute-force reference (proptest draws the cases, seeded), packets checked against single
//! rays bit for bit, the SAH tree against a spatial-median tree, the SIMD levels against
//! each other, and the lazy tree traced from several threads at once.

mod brute;
mod edge;
mod packet;
mod util;
