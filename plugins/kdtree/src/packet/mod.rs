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
//! - a leaf's triangles are each tested against its active rays 16 lanes at a time (the
//!   engine's [`kinetrace_engine::lanes::watertight_chunk`], which the BVH and the grid
//!   share), the engine's watertight test lane by lane, so each ray's closest hit is
//!   bit for bit the one its single-ray walk finds (up to which of two triangles at the same
//!   `t` is named).
//!
//! The walk is one [`SimdTask`]: compiled for AVX-512, AVX2 and the baseline, picked at run
//! time by [`kinetrace_engine::simd::dispatch`].

pub(crate) mod walk;

use std::cell::RefCell;

use glam::Vec3;
use kinetrace_engine::lanes::RayLanes;
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, RayPacket, TraversalStats};

use crate::KdTree;
use crate::traverse::{abs_slack, clip_ray};
use walk::Entry;

/// Fewer rays than this are traced one by one: a packet would not pay for its setup.
pub const MIN_PACKET: usize = 4;

pub(crate) use kinetrace_engine::lanes::{CHUNKS, LANES, Lanes, Mask};

/// A packet: the engine's ray lanes (SoA rays, the watertight test's constants and the
/// closest hits so far: their `tfar` is the closest hit so far, the triangle test's upper
/// bound, `-inf` once occluded) with the kd-tree walk's per-ray intervals.
#[derive(Clone, Debug)]
pub(crate) struct Packet {
    /// The rays, their constants and hits.
    pub rays: RayLanes,
    /// The ray's own `tfar` (the cells' clip; `rays.tfar` is lowered by hits).
    pub end: Lanes<f32>,
    /// Absolute `t` slack of the culling ([`crate::traverse::cull_bound`]).
    pub slack: Lanes<f32>,
    /// The current cell's interval of each ray.
    pub tmin: Lanes<f32>,
    /// See `tmin`.
    pub tmax: Lanes<f32>,
    /// Each ray's `t` at the last split plane.
    pub tp: Lanes<f32>,
    /// Rays that enter the root cell.
    pub start: Mask,
    /// Any-hit walks: rays found occluded.
    pub done: Mask,
}

impl Packet {
    fn boxed() -> Box<Self> {
        let f = Lanes::splat(0.0f32);
        Box::new(Self {
            rays: RayLanes::new(),
            end: f,
            slack: f,
            tmin: f,
            tmax: f,
            tp: f,
            start: [0; CHUNKS],
            done: [0; CHUNKS],
        })
    }

    /// Loads `rays` with their constants ([`RayLanes::load`]) and their intervals in
    /// `tree`'s root cell. Lanes past the last ray stay out of every mask.
    #[inline(always)]
    fn load(&mut self, tree: &KdTree, rays: &RayPacket) {
        self.rays.load(rays);
        let (n, chunks) = (self.rays.n, self.rays.chunks);
        self.start = [0; CHUNKS];
        self.done = [0; CHUNKS];
        for i in 0..chunks * LANES {
            let r = &self.rays;
            let v = |l: &[Lanes<f32>; 3]| Vec3::new(l[0].0[i], l[1].0[i], l[2].0[i]);
            let (o, d, inv) = (v(&r.o), v(&r.d), v(&r.inv));
            let (tnear, tfar) = (r.tnear.0[i], r.tfar.0[i]);
            self.end.0[i] = tfar;
            self.slack.0[i] = abs_slack(tree.scale, d);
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
    stats: &'a mut TraversalStats,
}

impl<const ANY: bool> SimdTask for KdTask<'_, ANY> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        self.p.load(self.tree, self.rays);
        walk::walk::<ANY>(self.tree, self.p, self.stack, self.stats);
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
            stats,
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
            *h = (p.rays.prim.0[i] != u32::MAX).then(|| {
                Hit::soup(
                    p.rays.tfar.0[i],
                    p.rays.u.0[i],
                    p.rays.v.0[i],
                    p.rays.prim.0[i],
                )
            });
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
