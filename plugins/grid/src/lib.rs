//! kinetrace's uniform grid for geometry that is rebuilt every frame (exploding meshes,
//! marbles): the acceleration structure of Wald, Ize, Kensler, Knoll and Parker 2006 ("Ray
//! tracing animated scenes using coherent grid traversal").
//!
//! - **Build** ([`Grid::build`], [`Grid::rebuild`], or [`Grid::build_from_vec`] to hand
//!   the soup over without a copy): about λ·N cells (λ = [`GridSettings::density`]), as
//!   cubic as the bounds allow, in compressed sparse rows; bounds, count, prefix sum and
//!   fill, parallel over one part of the soup per thread with per-part counters (no atomic
//!   adds), no allocation per cell; a triangle whose box spans more than 8 cells is
//!   listed in the cells its triangle–box overlap test accepts (Akenine-Möller 2001), not
//!   its whole bounding box (smaller boxes are listed whole: cheaper to build, as fast to
//!   trace).
//! - **Single rays** ([`kinetrace_engine::Intersector::intersect`], `occluded`): 3D-DDA
//!   (Amanatides and Woo 1987) with mailboxing.
//! - **Packets** (`intersect_packet`, `occluded_packet`, up to 256 rays): coherent grid
//!   traversal, slice by slice along a shared major axis, with per-chunk SIMD frustum
//!   culling, mailboxing and 16-lane watertight triangle tests (see the `cgt` module).
//!
//! Every triangle test is the engine's watertight test
//! ([`kinetrace_engine::geometry::intersect_watertight`]), lane for lane, so single rays,
//! packets, the BVH and [`kinetrace_engine::BruteForce`] report the same `t`.
//!
//! One file per operation: `settings.rs`, `grid.rs` (layout, grid space, validation),
//! `build.rs`, `overlap.rs` (the triangle–box test), `mailbox.rs`, `dda.rs`,
//! `cgt/` (packets: `walk.rs`, `cull.rs`, on the engine's packet core), `intersector.rs`; the core is ECS-free
//! (it takes slices and returns data), and `plugin.rs` is its thin ECS side ([`GridPlugin`]).
//!
//! ```
//! use glam::Vec3;
//! use kinetrace_engine::{Intersector, Ray, TraversalStats};
//! use kinetrace_grid::{Grid, GridSettings};
//!
//! let tri = [Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
//! let grid = Grid::build(&[tri], &GridSettings::default());
//! let hit = grid.intersect(&Ray::infinite(Vec3::new(0.0, 0.0, -2.0), Vec3::Z), &mut TraversalStats::default());
//! assert_eq!(hit.map(|h| (h.t, h.prim)), Some((2.0, 0)));
//! ```
//!
//! # Threads
//!
//! A [`Grid`] is `Send + Sync` and traced through `&self` from any number of threads: the
//! mailboxes and the packet scratch are per thread (`thread_local!`), allocated once per
//! thread, so tracing allocates nothing per call.

mod build;
mod cgt;
mod dda;
mod grid;
mod intersector;
mod macrocell;
mod mailbox;
mod overlap;
mod plugin;
mod settings;

#[cfg(test)]
mod tests;

pub use grid::{Grid, GridSpace};
pub use kinetrace_engine::simd::{SimdLevel, detected_simd_level, set_simd_level, simd_level};
pub use overlap::tri_box_overlap;
pub use plugin::{GridBuilder, GridPlugin};
pub use settings::GridSettings;
