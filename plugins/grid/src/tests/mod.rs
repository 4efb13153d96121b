//! The crate's tests: every build checked with `validate()` and against the overlap test,
//! single rays and packets checked against the engine's brute force (proptest soups with
//! degenerate triangles, camera tiles, shadow packets, inactive rays, axis-parallel rays),
//! packets against single rays bit for bit, with and without mailboxing and culling, at
//! every SIMD level, and the triangle–box test against a clipping reference.

mod brute;
mod edge;
mod macrocell;
mod overlap;
mod packet;
mod util;
