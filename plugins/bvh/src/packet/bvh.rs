//! Packets through one object-space [`Bvh`], and the scratch space each thread keeps for
//! packet walks (two packets and two stacks: the top level's and an instance's).

use std::cell::RefCell;

use kinetrace_engine::{Hit, RayPacket, TraversalStats};

use super::frustum::Frustum;
use super::walk::{Below, Nowhere, Stack, TriangleLeaves, Visitor, new_stack, walk};
use super::{Mask, Packet};
use crate::tri4::{MollerTrumbore4, WatertightRay4};
use crate::wide::WideNode;
use crate::{Bvh, TriangleTest};
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};

/// Fewer rays than this are traced one by one: a packet would not pay for its setup.
pub const MIN_PACKET: usize = 4;

/// Per-thread packet buffers.
pub(crate) struct Scratch {
    /// The packet as the caller gave it (world space).
    pub world: Box<Packet>,
    /// Its rays moved into an instance's object space.
    pub object: Box<Packet>,
    /// The stack of the outer walk.
    pub stack: Stack,
    /// The stack of the walk inside an instance.
    pub inner: Stack,
    /// Rays handed to a custom instance's structure, and its answers.
    pub custom: CustomScratch,
}

/// What a packet through a custom instance ([`crate::Instance::custom`]) needs: the rays in
/// object space as the engine's [`RayPacket`], and room for the answers.
pub(crate) struct CustomScratch {
    /// The rays handed on.
    pub rays: Box<RayPacket>,
    /// Closest hits.
    pub hits: Vec<Option<Hit>>,
    /// Any-hit answers.
    pub occluded: Vec<bool>,
}

thread_local! {
    static SCRATCH: RefCell<Option<Box<Scratch>>> = const { RefCell::new(None) };
}

fn new_scratch() -> Box<Scratch> {
    Box::new(Scratch {
        world: Packet::boxed(),
        object: Packet::boxed(),
        stack: new_stack(),
        inner: new_stack(),
        custom: CustomScratch {
            rays: RayPacket::boxed(),
            hits: vec![None; kinetrace_engine::PACKET_RAYS],
            occluded: vec![false; kinetrace_engine::PACKET_RAYS],
        },
    })
}

/// Runs `f` with this thread's scratch (made on first use). A walk that starts inside
/// another on the same thread (a custom instance that is itself a top level) gets scratch
/// of its own.
pub(crate) fn with_scratch<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
    SCRATCH.with(|s| match s.try_borrow_mut() {
        Ok(mut s) => f(s.get_or_insert_with(new_scratch)),
        Err(_) => f(&mut new_scratch()),
    })
}

/// Walks `bvh` with every ray of `p`: closest hits (`ANY = false`) or occlusion.
#[inline(always)]
pub(crate) fn walk_bvh<const ANY: bool>(
    bvh: &Bvh,
    p: &mut Packet,
    stack: &mut Stack,
    stats: &mut TraversalStats,
) {
    let start = p.all();
    walk_bvh_masked::<ANY>(bvh, 0, p, start, None, stack, stats);
}

/// [`walk_bvh`] in the subtree of child reference `root` (0: the whole BVH) with the rays of
/// `start` only, within frustum `outer` if given (see [`walk`]).
#[inline(always)]
pub(crate) fn walk_bvh_masked<const ANY: bool>(
    bvh: &Bvh,
    root: u32,
    p: &mut Packet,
    start: Mask,
    outer: Option<&Frustum>,
    stack: &mut Stack,
    stats: &mut TraversalStats,
) {
    let wide = bvh.wide();
    match bvh.triangle_test() {
        TriangleTest::Watertight => {
            let mut v = TriangleLeaves::<WatertightRay4, ANY> {
                wide,
                test: core::marker::PhantomData,
                inst: None,
            };
            walk(&wide.nodes, root, p, start, outer, stack, &mut v, stats);
        }
        TriangleTest::MollerTrumbore => {
            let mut v = TriangleLeaves::<MollerTrumbore4, ANY> {
                wide,
                test: core::marker::PhantomData,
                inst: None,
            };
            walk(&wide.nodes, root, p, start, outer, stack, &mut v, stats);
        }
    }
}

/// The leaf work of a BVH walked within the top level's walk as an instance under the
/// identity ([`Visitor::below`]): the BVH's own triangle test, the closest hits marked with
/// the instance.
pub(crate) enum InstanceTriangles<'a, const ANY: bool> {
    /// [`TriangleTest::Watertight`].
    Watertight(TriangleLeaves<'a, WatertightRay4, ANY>),
    /// [`TriangleTest::MollerTrumbore`].
    MollerTrumbore(TriangleLeaves<'a, MollerTrumbore4, ANY>),
}

impl<'a, const ANY: bool> InstanceTriangles<'a, ANY> {
    /// The leaf work of `bvh` as top-level instance `inst`.
    #[inline(always)]
    pub(crate) fn new(bvh: &'a Bvh, inst: u32) -> Self {
        let (wide, inst, test) = (bvh.wide(), Some(inst), core::marker::PhantomData);
        match bvh.triangle_test() {
            TriangleTest::Watertight => Self::Watertight(TriangleLeaves { wide, test, inst }),
            TriangleTest::MollerTrumbore => Self::MollerTrumbore(TriangleLeaves {
                wide,
                test: core::marker::PhantomData,
                inst,
            }),
        }
    }
}

impl<const ANY: bool> Visitor for InstanceTriangles<'_, ANY> {
    const ANY: bool = ANY;
    type Below = Nowhere;

    #[inline(always)]
    fn prefetch(&self, leaf: u32) {
        match self {
            Self::Watertight(t) => t.prefetch(leaf),
            Self::MollerTrumbore(t) => t.prefetch(leaf),
        }
    }

    #[inline(always)]
    fn leaf(
        &mut self,
        p: &mut Packet,
        leaf: u32,
        m: &Mask,
        f: &Frustum,
        stats: &mut TraversalStats,
    ) -> u32 {
        match self {
            Self::Watertight(t) => t.leaf(p, leaf, m, f, stats),
            Self::MollerTrumbore(t) => t.leaf(p, leaf, m, f, stats),
        }
    }

    #[inline(always)]
    fn single(&mut self, p: &mut Packet, start: u32, i: usize, stats: &mut TraversalStats) -> u32 {
        match self {
            Self::Watertight(t) => t.single(p, start, i, stats),
            Self::MollerTrumbore(t) => t.single(p, start, i, stats),
        }
    }
}

impl<const ANY: bool> Below for InstanceTriangles<'_, ANY> {
    #[inline(always)]
    fn nodes(&self) -> &[WideNode] {
        match self {
            Self::Watertight(t) => &t.wide.nodes,
            Self::MollerTrumbore(t) => &t.wide.nodes,
        }
    }
}

struct BvhTask<'a, const ANY: bool> {
    rays: &'a RayPacket,
    bvh: &'a Bvh,
    p: &'a mut Packet,
    stack: &'a mut Stack,
    stats: &'a mut TraversalStats,
}

impl<const ANY: bool> SimdTask for BvhTask<'_, ANY> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        self.p.load(self.rays);
        walk_bvh::<ANY>(self.bvh, self.p, self.stack, self.stats);
    }
}

/// Walks `bvh` with `rays` as one packet (closest hits, or occlusion for `ANY`), then hands
/// the finished packet to `read`.
fn trace<const ANY: bool>(
    bvh: &Bvh,
    rays: &RayPacket,
    stats: &mut TraversalStats,
    read: impl FnOnce(&Packet),
) {
    with_scratch(|s| {
        dispatch(BvhTask::<ANY> {
            rays,
            bvh,
            p: &mut s.world,
            stack: &mut s.stack,
            stats,
        });
        stats.rays += rays.len() as u64;
        read(&s.world);
    });
}

/// Closest hits of `rays` in `bvh`, as one packet (fewer than [`MIN_PACKET`] rays, or rays
/// reaching back behind their origins: one by one).
pub(crate) fn closest(
    bvh: &Bvh,
    rays: &RayPacket,
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    if rays.len() < MIN_PACKET || super::reaches_back(rays) {
        return super::single::intersect_each(bvh, rays, hits, stats);
    }
    trace::<false>(bvh, rays, stats, |p| {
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

/// Whether each of `rays` is occluded in `bvh`, as one packet.
pub(crate) fn occluded(bvh: &Bvh, rays: &RayPacket, out: &mut [bool], stats: &mut TraversalStats) {
    if rays.len() < MIN_PACKET || super::reaches_back(rays) {
        return super::single::occluded_each(bvh, rays, out, stats);
    }
    trace::<true>(bvh, rays, stats, |p| {
        for (i, o) in out[..rays.len()].iter_mut().enumerate() {
            *o = p.rays.prim.0[i] != u32::MAX;
        }
    });
}

/// [`walk_bvh_masked`] compiled as a function of its own (through [`dispatch`]), for the
/// walks the top level starts inside its own: an instance off the identity, its rays moved
/// into object space as a packet of their own.
///
/// PERF: inlined into the top level's walk, an instance walk ran slower than the same walk
/// alone (measured in a11c841, when identity instances took this path too).
pub(crate) fn walk_bvh_apart<const ANY: bool>(
    bvh: &Bvh,
    root: u32,
    p: &mut Packet,
    start: Mask,
    outer: Option<&Frustum>,
    stack: &mut Stack,
    stats: &mut TraversalStats,
) {
    struct Apart<'a, const ANY: bool> {
        bvh: &'a Bvh,
        root: u32,
        p: &'a mut Packet,
        start: Mask,
        outer: Option<&'a Frustum>,
        stack: &'a mut Stack,
        stats: &'a mut TraversalStats,
    }
    impl<const ANY: bool> SimdTask for Apart<'_, ANY> {
        type Out = ();
        #[inline(always)]
        fn run<S: Isa>(self) {
            walk_bvh_masked::<ANY>(
                self.bvh, self.root, self.p, self.start, self.outer, self.stack, self.stats,
            );
        }
    }
    dispatch(Apart::<ANY> {
        bvh,
        root,
        p,
        start,
        outer,
        stack,
        stats,
    });
}
