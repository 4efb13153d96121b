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
//!   still-active rays of the chunks it may touch, sixteen lanes at a time ([`kernel`]), the
//!   same operations as the single-ray watertight test, so hits agree bit for bit;
//! - a ray stops taking part after the slice holding its closest hit; the packet stops when
//!   none is left.

pub(crate) mod cull;
pub(crate) mod kernel;
pub(crate) mod walk;

use kinetrace_engine::PACKET_RAYS;

/// Rays per SIMD chunk.
pub(crate) const LANES: usize = 16;

/// Chunks of a full packet.
pub(crate) const CHUNKS: usize = PACKET_RAYS / LANES;

/// One value per ray, aligned for 512-bit loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Lanes<T>(pub [T; PACKET_RAYS]);

impl<T: Copy> Lanes<T> {
    /// Chunk `c`.
    #[inline(always)]
    pub fn chunk(&self, c: usize) -> &[T; LANES] {
        self.0[c * LANES..][..LANES]
            .try_into()
            .expect("chunk in range")
    }

    /// Chunk `c`, to write.
    #[inline(always)]
    pub fn chunk_mut(&mut self, c: usize) -> &mut [T; LANES] {
        (&mut self.0[c * LANES..][..LANES])
            .try_into()
            .expect("chunk in range")
    }
}

/// A packet's rays in SoA form with the watertight test's constants, the march state and
/// the hits so far. Lives in a thread-local scratch (about 40 KB), so tracing allocates
/// nothing.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
    /// Rays in use.
    pub n: usize,
    /// Chunks in use.
    pub chunks: usize,
    /// World-space origins.
    pub o: [Lanes<f32>; 3],
    /// World-space directions.
    pub d: [Lanes<f32>; 3],
    /// Smallest accepted `t`.
    pub tnear: Lanes<f32>,
    /// Largest accepted `t`: the closest hit so far, `-inf` once occluded (any-hit).
    pub tfar: Lanes<f32>,
    /// Watertight axis permutation.
    pub k: [Lanes<u32>; 3],
    /// Watertight shear.
    pub shear: [Lanes<f32>; 3],
    /// Origin on the permuted axes.
    pub ok: [Lanes<f32>; 3],
    /// Per chunk: its shared permutation ([`kernel::pack_axes`]) or [`kernel::MIXED`].
    pub axes: [u8; CHUNKS],
    /// Barycentrics of the closest hit so far.
    pub u: Lanes<f32>,
    /// See `u`.
    pub v: Lanes<f32>,
    /// Triangle of the closest hit so far (`u32::MAX`: none).
    pub prim: Lanes<u32>,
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
        let f = Lanes([0.0f32; PACKET_RAYS]);
        let z = Lanes([0u32; PACKET_RAYS]);
        Self {
            n: 0,
            chunks: 0,
            o: [f; 3],
            d: [f; 3],
            tnear: f,
            tfar: f,
            k: [z; 3],
            shear: [f; 3],
            ok: [f; 3],
            axes: [0; CHUNKS],
            u: f,
            v: f,
            prim: z,
            last: Lanes([-1; PACKET_RAYS]),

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
