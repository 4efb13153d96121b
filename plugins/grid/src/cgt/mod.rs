//! Coherent grid traversal (Wald, Ize, Kensler, Knoll and Parker 2006, "Ray tracing animated
//! scenes using coherent grid traversal"): a packet of up to 256 rays walks the grid
//! together, slice by slice along the major axis its directions share.
//!
//! - the rays move to canonical grid space (a cell is the unit cube, [`crate::GridSpace`]);
//! - the march axis `K` is one along which every ray's direction has the same sign (the one
//!   the packet travels fastest along); a packet without one is traced ray by ray;
//! - each ray's other two coordinates are linear in `K`, so the packet's extent in slice `j`
//!   is bounded by `min a + j min b` and `max a + j max b` (`a` a ray's coordinate on the
//!   first slice plane, `b` its slope): a few additions per slice, in f64, and every cell
//!   of that box is visited ([`walk`]). That box suits rays from one point (a camera); for
//!   rays from scattered points (shadow rays from hit points) each slice is bounded by the
//!   16-ray chunks that have a ray in it, each chunk's lines taken over the part of the
//!   slice its segments cover, so the box follows the rays that are there;
//! - each triangle met is culled against the planes bounding each 16-ray chunk, all sixteen
//!   chunks at once ([`cull`]), tested once per packet (the mailbox), and tested against the
//!   still-active rays of the chunks it may touch, sixteen lanes at a time (the engine's
//!   [`kinetrace_engine::lanes::watertight_chunk`], which the BVH and the kd-tree share), the
//!   same operations as the single-ray watertight test, so hits agree bit for bit;
//! - a ray stops taking part after the slice holding its closest hit; the packet stops when
//!   none is left.

pub(crate) mod cull;
pub(crate) mod walk;

use kinetrace_engine::PACKET_RAYS;
use kinetrace_engine::lanes::RayLanes;
pub(crate) use kinetrace_engine::lanes::{CHUNKS, LANES, Lanes};

/// A packet: the engine's ray lanes (SoA rays, the watertight test's constants, the hits so
/// far; `tfar` is the closest hit so far, `-inf` once occluded) and the march state. Lives in
/// a thread-local scratch (about 40 KB), so tracing allocates nothing.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
    /// World-space rays, their constants and hits.
    pub rays: RayLanes,
    /// Last slice (march index) in which the ray takes part; `-1`: none.
    pub last: Lanes<i32>,

    /// Grid-space origin along the march axis (f64, for the exact slice of a hit).
    pub ok_march: [f64; PACKET_RAYS],
    /// Grid-space direction along the march axis.
    pub dk_march: [f64; PACKET_RAYS],
    /// Per chunk, the rays that have a segment in the grid.
    pub valid: [u16; CHUNKS],
    /// Set-up scratch: each ray's grid-space origin and direction and its segment's
    /// `[seg_t, seg_t1]` in the grid (meaningful for the rays set in `valid`).
    pub seg_oc: [Lanes<f32>; 3],
    /// See `seg_oc`.
    pub seg_dc: [Lanes<f32>; 3],
    /// See `seg_oc`.
    pub seg_t: Lanes<f32>,
    /// See `seg_oc`.
    pub seg_t1: Lanes<f32>,
}

impl Packet {
    fn new() -> Self {
        let f = Lanes::splat(0.0f32);
        Self {
            rays: RayLanes::new(),
            last: Lanes::splat(-1),

            ok_march: [0.0; PACKET_RAYS],
            dk_march: [0.0; PACKET_RAYS],
            valid: [0; CHUNKS],
            seg_oc: [f; 3],
            seg_dc: [f; 3],
            seg_t: f,
            seg_t1: f,
        }
    }
}

thread_local! {
    static PACKET: std::cell::RefCell<Box<Packet>> = std::cell::RefCell::new(Box::new(Packet::new()));
}

/// Runs `f` with this thread's packet scratch.
#[inline(always)]
pub(crate) fn with_packet<R>(f: impl FnOnce(&mut Packet) -> R) -> R {
    PACKET.with(|p| f(&mut p.borrow_mut()))
}
