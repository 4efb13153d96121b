//! Packet traversal: up to 256 coherent rays (a screen tile's primary rays, or its shadow
//! rays toward a point light) walk the kd-tree together, after Wald 2004 ("Realtime ray
//! tracing and interactive global illumination", chapter 7) and Reshetov, Soupikov and
//! Hurley 2005, with per-ray decisions so that rays whose directions disagree stay exact:
//!
//! - at an inner node each active ray's `t` at the split plane, its interval and the sign of
//!   its direction say whether it needs the below child, the above child or both (a ray
//!   parallel to the plane needs the side its origin is on, both when it lies in the plane);
//! - the packet goes into the child most of its rays see as near, with the rays that need
//!   it; the other child is pushed with its cell and the rays that need it, and their
//!   intervals are recomputed from the cell when it is popped (so the stack holds no per-ray
//!   data);
//! - rays whose interval starts beyond their best hit (plus the single-ray walk's slack) are
//!   dropped at every node and every pop, so visiting a child out of a ray's own order only
//!   costs time, never a hit;
//! - a leaf's triangles are each tested against its active rays 16 lanes at a time
//!   ([`kernel`]), the engine's watertight test lane by lane, so each ray's closest hit is
//!   bit for bit the one its single-ray walk finds (up to which of two triangles at the same
//!   `t` is named).
//!
//! The walk is one [`SimdTask`]: compiled for AVX-512, AVX2 and the baseline, picked at run
//! time by [`kinetrace_engine::simd::dispatch`].

pub(crate) mod kernel;
pub(crate) mod walk;

use std::cell::RefCell;

use glam::Vec3;
use kinetrace_engine::geometry::WatertightRay;
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, PACKET_RAYS, RayPacket, TraversalStats};

use crate::KdTree;
use crate::traverse::{abs_slack, clip_ray};
use walk::Entry;

/// Fewer rays than this are traced one by one: a packet would not pay for its setup.
pub const MIN_PACKET: usize = 4;

/// Rays in one SIMD chunk.
pub(crate) const LANES: usize = 16;

/// Chunks in a full packet.
pub(crate) const CHUNKS: usize = PACKET_RAYS / LANES;

/// Which rays take part, one bit per ray, chunk by chunk.
pub(crate) type Mask = [u16; CHUNKS];

/// One value per ray, aligned for 512-bit loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct Lanes<T>(pub [T; PACKET_RAYS]);

impl<T: Copy> Lanes<T> {
    /// The values of chunk `c`.
    #[inline(always)]
    pub fn chunk(&self, c: usize) -> &[T; LANES] {
        self.0[c * LANES..][..LANES]
            .try_into()
            .expect("chunk in range")
    }

    /// The values of chunk `c`, to write.
    #[inline(always)]
    pub fn chunk_mut(&mut self, c: usize) -> &mut [T; LANES] {
        (&mut self.0[c * LANES..][..LANES])
            .try_into()
            .expect("chunk in range")
    }
}

/// A packet's rays in SoA form, their traversal constants, intervals and results so far.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
    /// Rays in use.
    pub n: usize,
    /// Chunks in use.
    pub chunks: usize,
    /// Origins by axis.
    pub o: [Lanes<f32>; 3],
    /// Directions by axis.
    pub d: [Lanes<f32>; 3],
    /// `1 / d`.
    pub inv: [Lanes<f32>; 3],
    /// Smallest accepted `t`.
    pub tnear: Lanes<f32>,
    /// The ray's own `tfar`.
    pub tfar: Lanes<f32>,
    /// Closest hit so far (starts at `tfar`): the triangle test's upper bound.
    pub best: Lanes<f32>,
    /// Absolute `t` slack of the culling ([`crate::traverse::cull_bound`]).
    pub slack: Lanes<f32>,
    /// The current cell's interval of each ray.
    pub tmin: Lanes<f32>,
    /// See `tmin`.
    pub tmax: Lanes<f32>,
    /// Each ray's `t` at the last split plane.
    pub tp: Lanes<f32>,
    /// The watertight test's axis permutation.
    pub k: [Lanes<u32>; 3],
    /// Its shear.
    pub shear: [Lanes<f32>; 3],
    /// The origin on the permuted axes.
    pub ok: [Lanes<f32>; 3],
    /// Barycentrics of the closest hit so far.
    pub u: Lanes<f32>,
    /// See `u`.
    pub v: Lanes<f32>,
    /// Triangle of the closest hit so far (`u32::MAX`: none).
    pub prim: Lanes<u32>,
    /// Rays that enter the root cell.
    pub start: Mask,
    /// Any-hit walks: rays found occluded.
    pub done: Mask,
}

impl Packet {
    fn boxed() -> Box<Self> {
        let f = Lanes([0.0f32; PACKET_RAYS]);
        let z = Lanes([0u32; PACKET_RAYS]);
        Box::new(Self {
            n: 0,
            chunks: 0,
            o: [f; 3],
            d: [f; 3],
            inv: [f; 3],
            tnear: f,
            tfar: f,
            best: f,
            slack: f,
            tmin: f,
            tmax: f,
            tp: f,
            k: [z; 3],
            shear: [f; 3],
            ok: [f; 3],
            u: f,
            v: f,
            prim: z,
            start: [0; CHUNKS],
            done: [0; CHUNKS],
        })
    }

    /// Loads `rays`, their constants (the watertight test's exactly as `WatertightRay::new`
    /// makes them) and their intervals in `tree`'s root cell. Lanes past the last ray copy
    /// it and stay out of every mask.
    #[inline(always)]
    fn load(&mut self, tree: &KdTree, rays: &RayPacket) {
        let n = rays.len();
        self.n = n;
        self.chunks = n.div_ceil(LANES);
        self.start = [0; CHUNKS];
        self.done = [0; CHUNKS];
        for i in 0..self.chunks * LANES {
            let j = i.min(n - 1);
            let o = Vec3::new(rays.origin[0][j], rays.origin[1][j], rays.origin[2][j]);
            let d = Vec3::new(rays.dir[0][j], rays.dir[1][j], rays.dir[2][j]);
            let (tnear, tfar) = (rays.tnear[j], rays.tfar[j]);
            let inv = d.recip();
            let wr = WatertightRay::new(o, d, tnear, tfar);
            let (k, s) = (wr.axes(), wr.shear());
            for a in 0..3 {
                self.o[a].0[i] = o[a];
                self.d[a].0[i] = d[a];
                self.inv[a].0[i] = inv[a];
                self.k[a].0[i] = k[a] as u32;
                self.shear[a].0[i] = s[a];
                self.ok[a].0[i] = o[k[a]];
            }
            self.tnear.0[i] = tnear;
            self.tfar.0[i] = tfar;
            self.best.0[i] = tfar;
            self.slack.0[i] = abs_slack(tree.scale, d);
            self.prim.0[i] = u32::MAX;
            if i < n && !tree.main.nodes.is_empty() {
                let (t0, t1) = clip_ray(&tree.cell, o, d, inv, tnear, tfar);
                self.tmin.0[i] = t0;
                self.tmax.0[i] = t1;
                if t0 <= t1 {
                    self.start[i / LANES] |= 1 << (i % LANES);
                }
            }
        }
    }
}

/// Per-thread packet buffers.
struct Scratch {
    packet: Box<Packet>,
    stack: Vec<Entry>,
}

thread_local! {
    static SCRATCH: RefCell<Option<Scratch>> = const { RefCell::new(None) };
}

/// Runs `f` with this thread's scratch (made on first use: no allocation per packet after).
fn with_scratch<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
    SCRATCH.with(|s| {
        let mut s = s.borrow_mut();
        let s = s.get_or_insert_with(|| Scratch {
            packet: Packet::boxed(),
            stack: Vec::with_capacity(2 * crate::MAX_DEPTH as usize + 2),
        });
        f(s)
    })
}

struct KdTask<'a, const ANY: bool> {
    tree: &'a KdTree,
    rays: &'a RayPacket,
    p: &'a mut Packet,
    stack: &'a mut Vec<Entry>,
    c: &'a mut TraversalStats,
}

impl<const ANY: bool> SimdTask for KdTask<'_, ANY> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        self.p.load(self.tree, self.rays);
        walk::walk::<ANY>(self.tree, self.p, self.stack, self.c);
    }
}

/// Walks `tree` with `rays` as one packet, then hands the finished packet to `read`.
fn trace<const ANY: bool>(
    tree: &KdTree,
    rays: &RayPacket,
    stats: &mut TraversalStats,
    read: impl FnOnce(&Packet),
) {
    with_scratch(|s| {
        s.stack.clear();
        dispatch(KdTask::<ANY> {
            tree,
            rays,
            p: &mut s.packet,
            stack: &mut s.stack,
            c: stats,
        });
        stats.rays += rays.len() as u64;
        stats.ray_box_tests += rays.len() as u64;
        read(&s.packet);
    });
}

/// Closest hits of `rays` as one packet (fewer than [`MIN_PACKET`]: one by one).
pub(crate) fn closest(
    tree: &KdTree,
    rays: &RayPacket,
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    use kinetrace_engine::Intersector;
    if rays.len() < MIN_PACKET {
        for (i, h) in hits[..rays.len()].iter_mut().enumerate() {
            *h = tree.intersect(&rays.ray(i), stats);
        }
        return;
    }
    trace::<false>(tree, rays, stats, |p| {
        for (i, h) in hits[..rays.len()].iter_mut().enumerate() {
            *h = (p.prim.0[i] != u32::MAX)
                .then(|| Hit::soup(p.best.0[i], p.u.0[i], p.v.0[i], p.prim.0[i]));
        }
    });
}

/// Whether each of `rays` is occluded, as one packet.
pub(crate) fn occluded(
    tree: &KdTree,
    rays: &RayPacket,
    out: &mut [bool],
    stats: &mut TraversalStats,
) {
    use kinetrace_engine::Intersector;
    if rays.len() < MIN_PACKET {
        for (i, o) in out[..rays.len()].iter_mut().enumerate() {
            *o = tree.occluded(&rays.ray(i), stats);
        }
        return;
    }
    trace::<true>(tree, rays, stats, |p| {
        for (i, o) in out[..rays.len()].iter_mut().enumerate() {
            *o = p.done[i / LANES] & (1 << (i % LANES)) != 0;
        }
    });
}
