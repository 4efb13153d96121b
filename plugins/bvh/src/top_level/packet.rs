//! Packets through the top level. At a leaf of an instance under the identity the walk goes
//! on into the instance's BVH (the leaf's subtree of it) with the same rays and stack. At any
//! other instance the packet's rays that reached it are moved into the instance's object
//! space (each exactly as the single-ray path moves it) to form a second packet, which walks
//! the instance's BVH; its hits are copied back.

use kinetrace_engine::{Hit, RayPacket, TraversalStats};

use crate::packet::bvh::{
    CustomScratch, InstanceTriangles, walk_bvh, walk_bvh_apart, with_scratch,
};
use crate::packet::frustum::Frustum;
use crate::packet::walk::{Stack, Visitor, walk};
use crate::packet::{
    LANES, MAX_PACKET, MIN_PACKET, Mask, Packet, count, for_each, reaches_back, single,
};
use crate::traverse::SharedSetup;
use crate::wide::leaf_ref;
use crate::{Custom, Instance, ObjectRef, Tlas};
use kinetrace_engine::lanes::blend;
use kinetrace_engine::lanes::{found, record_hits};
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};

/// The leaf work of the top level: a packet into each instance.
struct InstanceLeaves<'a, const ANY: bool> {
    tlas: &'a Tlas,
    object: &'a mut Packet,
    inner: &'a mut Stack,
    custom: &'a mut CustomScratch,
}

impl<'a, const ANY: bool> Visitor for InstanceLeaves<'a, ANY> {
    const ANY: bool = ANY;
    type Below = InstanceTriangles<'a, ANY>;

    #[inline(always)]
    fn below(
        &mut self,
        p: &Packet,
        leaf: u32,
        m: &Mask,
        stats: &mut TraversalStats,
    ) -> Option<(u32, Self::Below)> {
        let tlas: &'a Tlas = self.tlas;
        let r = tlas.refs()[leaf_ref(leaf).0];
        let inst = &tlas.instances()[r.inst as usize];
        let ObjectRef::Bvh(b) = inst.object else {
            return None;
        };
        let blas = &tlas.blases()[b as usize];
        if !inst.identity || blas.wide().nodes.is_empty() {
            return None;
        }
        stats.instances_entered += u64::from(count(m, p.rays.chunks));
        Some((r.root, InstanceTriangles::new(blas, r.inst)))
    }

    #[inline(always)]
    fn leaf(
        &mut self,
        p: &mut Packet,
        leaf: u32,
        m: &Mask,
        _: &Frustum,
        stats: &mut TraversalStats,
    ) -> u32 {
        let r = self.tlas.refs()[leaf_ref(leaf).0];
        let k = r.inst as usize;
        let inst = &self.tlas.instances()[k];
        let blas = match inst.object {
            ObjectRef::Custom(accel) => {
                let accel = &self.tlas.customs()[accel as usize];
                return custom_leaf::<ANY>(accel, inst, k as u32, p, m, self.custom, stats);
            }
            // Walked within the top level's walk ([`Visitor::below`]) unless its BVH is
            // empty.
            ObjectRef::Bvh(_) if inst.identity => return 0,
            ObjectRef::Bvh(b) => &self.tlas.blases()[b as usize],
        };
        let q = &mut *self.object;
        q.enter(p, m, &inst.object_from_world);
        let frustum = Frustum::of_chunks(q, m);
        stats.instances_entered += u64::from(count(m, p.rays.chunks));
        walk_bvh_apart::<ANY>(blas, r.root, q, *m, Some(&frustum), self.inner, stats);
        let mut done = 0;
        for (kc, &mk) in m.iter().enumerate().take(p.rays.chunks) {
            if mk == 0 {
                continue;
            }
            let ids_found = q.rays.prim.chunk(kc);
            let hit = mk & found(ids_found);
            let (tfar, u, v, prim, ids) = (
                p.rays.tfar.chunk_mut(kc),
                p.rays.u.chunk_mut(kc),
                p.rays.v.chunk_mut(kc),
                p.rays.prim.chunk_mut(kc),
                p.inst.chunk_mut(kc),
            );
            let from = (
                q.rays.tfar.chunk(kc),
                q.rays.u.chunk(kc),
                q.rays.v.chunk(kc),
                ids_found,
            );
            record_hits::<ANY>(hit, (tfar, u, v, prim), from);
            if ANY {
                done += hit.count_ones();
            } else {
                *ids = blend(hit, &[k as u32; LANES], ids);
            }
        }
        done
    }

    #[inline(always)]
    fn single(&mut self, p: &mut Packet, start: u32, i: usize, stats: &mut TraversalStats) -> u32 {
        let ray = p.ray(i);
        if ANY {
            if self
                .tlas
                .any_from(start, &ray, SharedSetup::from_lane(p, i), stats)
            {
                p.rays.tfar.0[i] = f32::NEG_INFINITY;
                p.rays.prim.0[i] = 0;
                return 1;
            }
        } else if let Some((hit, k)) =
            self.tlas
                .closest_from(start, &ray, SharedSetup::from_lane(p, i), stats)
        {
            p.rays.tfar.0[i] = hit.t;
            p.rays.u.0[i] = hit.u;
            p.rays.v.0[i] = hit.v;
            p.rays.prim.0[i] = hit.prim;
            p.inst.0[i] = k;
        }
        0
    }
}

/// A custom instance ([`ObjectRef::Custom`]): the rays of `m`, moved into object space, go
/// to its structure `accel` as a [`RayPacket`]; the hits come back marked with instance
/// `k_inst`.
#[inline(never)]
fn custom_leaf<const ANY: bool>(
    accel: &Custom,
    inst: &Instance,
    k_inst: u32,
    p: &mut Packet,
    m: &Mask,
    s: &mut CustomScratch,
    stats: &mut TraversalStats,
) -> u32 {
    let mut src = [0u16; MAX_PACKET];
    s.rays.clear();
    for_each(m, p.rays.chunks, |i| {
        src[s.rays.len()] = i as u16;
        s.rays.push(&inst.to_object(&p.ray(i)));
    });
    let n = s.rays.len();
    stats.instances_entered += n as u64;
    let mut own = TraversalStats::default();
    let mut done = 0;
    if ANY {
        accel.occluded_packet(&s.rays, &mut s.occluded[..n], &mut own);
        for (&i, &o) in src[..n].iter().zip(&s.occluded[..n]) {
            if o {
                p.rays.tfar.0[usize::from(i)] = f32::NEG_INFINITY;
                p.rays.prim.0[usize::from(i)] = 0;
                done += 1;
            }
        }
    } else {
        accel.intersect_packet(&s.rays, &mut s.hits[..n], &mut own);
        for (&i, hit) in src[..n].iter().zip(&s.hits[..n]) {
            if let Some(h) = hit {
                let i = usize::from(i);
                p.rays.tfar.0[i] = h.t;
                p.rays.u.0[i] = h.u;
                p.rays.v.0[i] = h.v;
                p.rays.prim.0[i] = h.prim;
                p.inst.0[i] = k_inst;
            }
        }
    }
    stats.add_inner(&own);
    done
}

struct TlasTask<'a, const ANY: bool> {
    rays: &'a RayPacket,
    tlas: &'a Tlas,
    world: &'a mut Packet,
    object: &'a mut Packet,
    stack: &'a mut Stack,
    inner: &'a mut Stack,
    custom: &'a mut CustomScratch,
    stats: &'a mut TraversalStats,
}

impl<const ANY: bool> SimdTask for TlasTask<'_, ANY> {
    type Out = ();
    #[inline(always)]
    fn run<S: Isa>(self) {
        self.world.load(self.rays);
        if let Some((_, blas)) = self.tlas.lone_identity() {
            walk_bvh::<ANY>(blas, self.world, self.stack, self.stats);
            self.world.inst.0[..self.world.rays.n].fill(0);
            return;
        }
        let start = self.world.all();
        let mut v = InstanceLeaves::<ANY> {
            tlas: self.tlas,
            object: self.object,
            inner: self.inner,
            custom: self.custom,
        };
        walk(
            self.tlas.wide_nodes(),
            0,
            self.world,
            start,
            None,
            self.stack,
            &mut v,
            self.stats,
        );
    }
}

/// Walks `tlas` with `rays` as one packet (closest hits, or occlusion for `ANY`), then hands
/// the finished world packet to `read`.
fn trace<const ANY: bool>(
    tlas: &Tlas,
    rays: &RayPacket,
    stats: &mut TraversalStats,
    read: impl FnOnce(&Packet),
) {
    with_scratch(|s| {
        dispatch(TlasTask::<ANY> {
            rays,
            tlas,
            world: &mut s.world,
            object: &mut s.object,
            stack: &mut s.stack,
            inner: &mut s.inner,
            custom: &mut s.custom,
            stats,
        });
        stats.rays += rays.len() as u64;
        read(&s.world);
    });
}

/// Closest hits of `rays` in `tlas`, as one packet (fewer than [`MIN_PACKET`] rays, or rays
/// reaching back behind their origins: one by one).
pub(crate) fn closest(
    tlas: &Tlas,
    rays: &RayPacket,
    hits: &mut [Option<Hit>],
    stats: &mut TraversalStats,
) {
    if rays.len() < MIN_PACKET || reaches_back(rays) {
        return single::intersect_each(tlas, rays, hits, stats);
    }
    trace::<false>(tlas, rays, stats, |p| {
        // PERF: zipped lanes (no bounds checks), and the entity looked up again only when
        // the instance changes from one ray to the next (neighbouring pixels mostly hit the
        // same object; measured in 45310ed).
        let n = rays.len();
        let instances = tlas.instances();
        let mut last = (u32::MAX, bevy_ecs::entity::Entity::PLACEHOLDER);
        let lanes = p.rays.prim.0[..n]
            .iter()
            .zip(&p.inst.0[..n])
            .zip(&p.rays.tfar.0[..n])
            .zip(p.rays.u.0[..n].iter().zip(&p.rays.v.0[..n]));
        for (h, (((&prim, &inst), &t), (&u, &v))) in hits[..n].iter_mut().zip(lanes) {
            *h = if prim == u32::MAX {
                None
            } else {
                if inst != last.0 {
                    last = (inst, instances[inst as usize].entity);
                }
                Some(Hit {
                    entity: last.1,
                    ..Hit::soup(t, u, v, prim)
                })
            };
        }
    });
}

/// Whether each of `rays` is occluded in `tlas`, as one packet.
pub(crate) fn occluded(
    tlas: &Tlas,
    rays: &RayPacket,
    out: &mut [bool],
    stats: &mut TraversalStats,
) {
    if rays.len() < MIN_PACKET || reaches_back(rays) {
        return single::occluded_each(tlas, rays, out, stats);
    }
    trace::<true>(tlas, rays, stats, |p| {
        for (i, o) in out[..rays.len()].iter_mut().enumerate() {
            *o = p.rays.prim.0[i] != u32::MAX;
        }
    });
}
