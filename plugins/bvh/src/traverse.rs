//! Single-ray traversal of a binary [`Bvh`]: closest hit and any hit with a fixed-size
//! stack, the nearer child first (by the entry distance of both children's slab tests), and
//! a far child skipped when a closer hit was found since it was pushed.
//!
//! The slab test is robust in the sense of Ize 2013 ("Robust BVH ray traversal", JCGT 2(2)):
//! the inverse direction is precomputed (a zero component gives `±inf`), the near and far
//! planes are chosen by the sign of the inverse direction, a `0 * inf = NaN` (an origin on a
//! slab plane of an axis-parallel ray) is dropped by NaN-ignoring max/min so the box is
//! entered rather than lost, and the exit distance is padded by `1 + 2 gamma(3)` so rounding
//! never shortens it (and, for a ray whose range reaches back behind its origin, by an
//! absolute [`BACK_PAD`] slack, which a factor cannot give a negative exit). The leaves use
//! the engine's watertight test (Woop, Benthin and Wald 2013) or Möller–Trumbore, as
//! [`BvhSettings::triangle_test`](crate::BvhSettings) chose.

use glam::{BVec3A, Vec3, Vec3A};
use kinetrace_engine::geometry::{WatertightRay, intersect_moller_trumbore, intersect_watertight};
use kinetrace_engine::{
    Aabb, AccelStats, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle,
};

use crate::build_binned::MAX_DEPTH;
use crate::node::BvhNode;
use crate::traverse_wide::WideSlab;
use crate::tri4::{BlockTest, MollerTrumbore4, WatertightRay4};
use crate::{Bvh, TriangleTest};

/// `1 + 2 gamma(3)`, `gamma(n) = n u / (1 - n u)`, `u = 2^-24` (Ize 2013, pbrt-v3 `Bounds3`).
pub(crate) const EXIT_PAD: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Relative slack, `8 gamma(3)`, added to the exit distance of a ray whose range reaches back
/// behind its origin (`tnear < 0`), times `|tnear|`: [`EXIT_PAD`] multiplies, which lengthens
/// a positive exit but shortens a negative one, so a box wholly behind the origin needs the
/// absolute bound. The entry and exit errors are at most `gamma(3)` of their distances each,
/// and the padding pulls a negative exit the wrong way by `2 gamma(3)`; relevant boxes lie
/// within `|tnear|` behind the origin, so `4 gamma(3) |tnear|` would do: twice that covers
/// the rounding of the slack and of its addition.
pub(crate) const BACK_PAD: f32 =
    8.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Relative allowance, `64 eps`, beyond the closest hit so far within which a box is still
/// entered. A triangle's computed `t` can round below its own box's computed entry (the
/// triangle test and the slab test round differently), so culling every box entered beyond
/// `tfar` exactly can skip the leaf holding the closest of hits a few ulp apart (coplanar
/// triangles; the shared exact check found it). Only the rare boxes entered within the
/// allowance cost a visit; triangles are still accepted only within `tfar`.
pub(crate) const CULL_SLACK: f32 = 64.0 * f32::EPSILON;

/// `1 + CULL_SLACK`: the packets' form of the allowance, for their non-negative `tfar`
/// (and `-inf` once occluded, which it keeps).
pub(crate) const CULL_PAD: f32 = 1.0 + CULL_SLACK;

/// The distance within which a single ray whose closest hit so far is `tfar` still enters a
/// box ([`CULL_SLACK`]; `tfar` itself when it is infinite).
#[inline(always)]
pub(crate) fn cull_bound(tfar: f32) -> f32 {
    tfar + tfar.abs() * CULL_SLACK
}

/// The absolute exit slack of a ray starting at `tnear` (0 unless `tnear < 0`).
#[inline(always)]
pub(crate) fn back_slack(tnear: f32) -> f32 {
    if tnear < 0.0 { -tnear * BACK_PAD } else { 0.0 }
}

/// Distance reported for a box the ray misses.
pub(crate) const MISS: f32 = f32::INFINITY;

/// The per-ray constants of the slab test.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SlabRay {
    origin: Vec3A,
    inv_dir: Vec3A,
    /// Lanes where the ray goes towards `+axis` (so `min` is the entry plane).
    pos: BVec3A,
    tnear: Vec3A,
}

impl SlabRay {
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3, tnear: f32) -> Self {
        let inv_dir = Vec3A::from(dir).recip();
        Self {
            origin: origin.into(),
            inv_dir,
            pos: inv_dir.cmpge(Vec3A::ZERO),
            tnear: Vec3A::splat(tnear),
        }
    }

    /// Entry distance into the box `[min, max]` within `(tnear, tfar]`, or [`MISS`].
    #[inline(always)]
    pub fn enter(&self, min: Vec3A, max: Vec3A, tfar: f32) -> f32 {
        let t0 = (min - self.origin) * self.inv_dir;
        let t1 = (max - self.origin) * self.inv_dir;
        let tn = Vec3A::select(self.pos, t0, t1);
        let tf = Vec3A::select(self.pos, t1, t0) * EXIT_PAD;
        // `select(x > acc, x, acc)` keeps `acc` where `x` is NaN, on every architecture.
        let tmin = Vec3A::select(tn.cmpgt(self.tnear), tn, self.tnear).max_element();
        let far = Vec3A::splat(tfar);
        let tmax = Vec3A::select(tf.cmplt(far), tf, far).min_element();
        if tmin <= tmax + back_slack(self.tnear.x) {
            tmin
        } else {
            MISS
        }
    }

    #[inline(always)]
    pub fn enter_node(&self, n: &BvhNode, tfar: f32) -> f32 {
        self.enter(n.min_a(), n.max_a(), tfar)
    }
}

/// A leaf's ray–triangle test with its per-ray constants.
pub(crate) trait LeafTest: Copy {
    fn new(ray: &Ray) -> Self;
    /// `(t, u, v)` with `tnear < t <= tfar`.
    fn test(&self, tri: &Triangle, tfar: f32) -> Option<(f32, f32, f32)>;
}

/// The engine's watertight test.
#[derive(Clone, Copy)]
pub(crate) struct Watertight(WatertightRay);

impl LeafTest for Watertight {
    #[inline]
    fn new(ray: &Ray) -> Self {
        Self(WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar))
    }

    #[inline(always)]
    fn test(&self, tri: &Triangle, tfar: f32) -> Option<(f32, f32, f32)> {
        let mut r = self.0;
        r.tfar = tfar;
        intersect_watertight(&r, tri)
    }
}

/// The engine's Möller–Trumbore test.
#[derive(Clone, Copy)]
pub(crate) struct MollerTrumbore {
    origin: Vec3,
    dir: Vec3,
    tnear: f32,
}

impl LeafTest for MollerTrumbore {
    #[inline]
    fn new(ray: &Ray) -> Self {
        Self {
            origin: ray.origin,
            dir: ray.dir,
            tnear: ray.tnear,
        }
    }

    #[inline(always)]
    fn test(&self, tri: &Triangle, tfar: f32) -> Option<(f32, f32, f32)> {
        intersect_moller_trumbore(self.origin, self.dir, self.tnear, tfar, tri)
    }
}

/// A closest hit inside one BVH: `(t, u, v, leaf-order triangle index)`.
pub(crate) type LocalHit = (f32, f32, f32, u32);

/// A world-space ray's traversal constants, made once per ray and reused by every instance
/// under the identity it enters (and by the top level's walk): the slab test's, and each
/// triangle test's when first needed.
///
/// PERF: made once, where dragon (the mesh and a ground, two identity instances) set each
/// single ray up for the slab and triangle tests per level and instance (measured in cf421c0).
pub(crate) struct SharedSetup {
    /// The slab test's constants.
    pub slab: WideSlab,
    wt: Option<WatertightRay4>,
    mt: Option<MollerTrumbore4>,
}

impl SharedSetup {
    /// The constants of `ray` (those of the triangle tests are made on first use).
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        Self {
            slab: WideSlab::new(ray),
            wt: None,
            mt: None,
        }
    }

    /// The constants of ray `i` of a packet, all from the packet's lanes (see
    /// [`WideSlab::from_lane`]; the triangle tests' too, which cost no division there).
    #[inline(always)]
    pub fn from_lane(p: &crate::packet::Packet, i: usize) -> Self {
        Self {
            slab: WideSlab::from_lane(p, i),
            wt: Some(WatertightRay4::from_lane(p, i)),
            mt: Some(MollerTrumbore4::from_lane(p, i)),
        }
    }
}

impl Bvh {
    /// [`Bvh::closest_hit`] in the subtree of child reference `root` (0: the whole BVH) of a
    /// ray whose constants are in `shared` (the ray itself may have a lower `tfar` than when
    /// they were made).
    #[inline(always)]
    pub(crate) fn closest_hit_shared(
        &self,
        root: u32,
        ray: &Ray,
        shared: &mut SharedSetup,
        stats: &mut TraversalStats,
    ) -> Option<Hit> {
        let hit = match self.triangle_test() {
            TriangleTest::Watertight => {
                let t = *shared.wt.get_or_insert_with(|| WatertightRay4::new(ray));
                self.wide().closest_with(root, ray, &shared.slab, &t, stats)
            }
            TriangleTest::MollerTrumbore => {
                let t = *shared.mt.get_or_insert_with(|| MollerTrumbore4::new(ray));
                self.wide().closest_with(root, ray, &shared.slab, &t, stats)
            }
        };
        hit.map(|(t, u, v, prim)| Hit::soup(t, u, v, prim))
    }

    /// [`Bvh::any_hit`] in the subtree of child reference `root` of a ray whose constants are
    /// in `shared`.
    #[inline(always)]
    pub(crate) fn any_hit_shared(
        &self,
        root: u32,
        ray: &Ray,
        shared: &mut SharedSetup,
        stats: &mut TraversalStats,
    ) -> bool {
        match self.triangle_test() {
            TriangleTest::Watertight => {
                let t = *shared.wt.get_or_insert_with(|| WatertightRay4::new(ray));
                self.wide()
                    .occluded_with(root, ray, &shared.slab, &t, stats)
            }
            TriangleTest::MollerTrumbore => {
                let t = *shared.mt.get_or_insert_with(|| MollerTrumbore4::new(ray));
                self.wide()
                    .occluded_with(root, ray, &shared.slab, &t, stats)
            }
        }
    }

    /// Closest hit of `ray` (in this BVH's space) through the wide format, counting into
    /// `c`.
    #[inline(always)]
    pub(crate) fn closest_hit(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        self.closest_hit_shared(0, ray, &mut SharedSetup::new(ray), stats)
    }

    /// Whether anything lies on `ray` (in this BVH's space), through the wide format.
    #[inline(always)]
    pub(crate) fn any_hit(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        self.any_hit_shared(0, ray, &mut SharedSetup::new(ray), stats)
    }

    /// Closest hit walking the binary tree with one scalar triangle test at a time: the
    /// reference the wide traversal is tested against (it reports the same hits).
    pub fn intersect_binary(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        stats.count_ray(|s| self.closest_hit_binary(ray, s))
    }

    /// Any hit walking the binary tree: the reference for [`Intersector::occluded`].
    pub fn occluded_binary(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        stats.count_ray(|s| self.any_hit_binary(ray, s))
    }

    fn closest_hit_binary(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        let hit = match self.triangle_test() {
            TriangleTest::Watertight => self.closest::<Watertight>(ray, stats),
            TriangleTest::MollerTrumbore => self.closest::<MollerTrumbore>(ray, stats),
        };
        hit.map(|(t, u, v, i)| Hit::soup(t, u, v, self.prim_ids()[i as usize]))
    }

    fn any_hit_binary(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        match self.triangle_test() {
            TriangleTest::Watertight => self.any::<Watertight>(ray, stats),
            TriangleTest::MollerTrumbore => self.any::<MollerTrumbore>(ray, stats),
        }
    }

    /// Closest hit of `ray` among the hits `keep(triangle, u, v)` accepts (`triangle` the
    /// mesh's own index): the binary walk, asking `keep` at each candidate closer than the
    /// closest kept so far; rejected candidates do not shorten the ray. An alpha-masked
    /// object's traversal.
    pub fn intersect_where(
        &self,
        ray: &Ray,
        keep: impl Fn(u32, f32, f32) -> bool,
        stats: &mut TraversalStats,
    ) -> Option<Hit> {
        stats.count_ray(|s| {
            let hit = match self.triangle_test() {
                TriangleTest::Watertight => self.closest_where::<Watertight>(ray, &keep, s),
                TriangleTest::MollerTrumbore => self.closest_where::<MollerTrumbore>(ray, &keep, s),
            };
            hit.map(|(t, u, v, prim)| Hit::soup(t, u, v, prim))
        })
    }

    /// Whether `ray` has a hit `keep(triangle, u, v)` accepts (see
    /// [`Bvh::intersect_where`]).
    pub fn occluded_where(
        &self,
        ray: &Ray,
        keep: impl Fn(u32, f32, f32) -> bool,
        stats: &mut TraversalStats,
    ) -> bool {
        stats.count_ray(|s| match self.triangle_test() {
            TriangleTest::Watertight => self.any_where::<Watertight>(ray, &keep, s),
            TriangleTest::MollerTrumbore => self.any_where::<MollerTrumbore>(ray, &keep, s),
        })
    }

    fn closest_where<T: LeafTest>(
        &self,
        ray: &Ray,
        keep: &impl Fn(u32, f32, f32) -> bool,
        stats: &mut TraversalStats,
    ) -> Option<LocalHit> {
        let (tris, ids) = (self.triangles(), self.prim_ids());
        let test = T::new(ray);
        let mut best = None;
        let mut tests = 0u64;
        walk_closest(self.nodes(), ray, stats, |range, tfar| {
            tests += range.len() as u64;
            for i in range {
                if let Some((t, u, v)) = test.test(&tris[i], *tfar)
                    && keep(ids[i], u, v)
                {
                    *tfar = t;
                    best = Some((t, u, v, ids[i]));
                }
            }
        });
        stats.ray_tri_tests += tests;
        best
    }

    fn any_where<T: LeafTest>(
        &self,
        ray: &Ray,
        keep: &impl Fn(u32, f32, f32) -> bool,
        stats: &mut TraversalStats,
    ) -> bool {
        let (tris, ids) = (self.triangles(), self.prim_ids());
        let test = T::new(ray);
        let mut tests = 0u64;
        let found = walk_any(self.nodes(), ray, stats, |range| {
            range.into_iter().any(|i| {
                tests += 1;
                test.test(&tris[i], ray.tfar)
                    .is_some_and(|(_, u, v)| keep(ids[i], u, v))
            })
        });
        stats.ray_tri_tests += tests;
        found
    }

    fn closest<T: LeafTest>(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<LocalHit> {
        let tris = self.triangles();
        let test = T::new(ray);
        let mut best = None;
        let mut tests = 0u64;
        walk_closest(self.nodes(), ray, stats, |range, tfar| {
            tests += range.len() as u64;
            for i in range {
                if let Some((t, u, v)) = test.test(&tris[i], *tfar) {
                    *tfar = t;
                    best = Some((t, u, v, i as u32));
                }
            }
        });
        stats.ray_tri_tests += tests;
        best
    }

    fn any<T: LeafTest>(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        let tris = self.triangles();
        let test = T::new(ray);
        let mut tests = 0u64;
        let found = walk_any(self.nodes(), ray, stats, |range| {
            range.into_iter().any(|i| {
                tests += 1;
                test.test(&tris[i], ray.tfar).is_some()
            })
        });
        stats.ray_tri_tests += tests;
        found
    }
}

/// Walks `nodes` front to back for the closest hit: `leaf(range, tfar)` tests a leaf's
/// primitives and lowers `tfar` when it finds a closer hit. Counts nodes and box tests into
/// `c` once at the end.
#[inline(always)]
pub(crate) fn walk_closest(
    nodes: &[BvhNode],
    ray: &Ray,
    stats: &mut TraversalStats,
    mut leaf: impl FnMut(core::ops::Range<usize>, &mut f32),
) {
    let Some(root) = nodes.first() else {
        return;
    };
    let slab = SlabRay::new(ray.origin, ray.dir, ray.tnear);
    let (mut visited, mut boxes) = (0u64, 1u64);
    let mut tfar = ray.tfar;
    let mut cull = cull_bound(tfar);
    let mut stack = [(0u32, 0.0f32); MAX_DEPTH];
    let mut sp = 0usize;
    let mut node = *root;
    let mut live = slab.enter_node(root, cull) != MISS;
    while live {
        visited += 1;
        if node.is_leaf() {
            leaf(node.prim_range(), &mut tfar);
            cull = cull_bound(tfar);
        } else {
            let l = node.left_first as usize;
            let (a, b) = (&nodes[l], &nodes[l + 1]);
            let (da, db) = (slab.enter_node(a, cull), slab.enter_node(b, cull));
            boxes += 2;
            let ((near, dn), (far, df)) = if da <= db {
                ((a, da), (l + 1, db))
            } else {
                ((b, db), (l, da))
            };
            if dn != MISS {
                if df != MISS {
                    stack[sp] = (far as u32, df);
                    sp += 1;
                }
                node = *near;
                continue;
            }
        }
        live = false;
        while sp > 0 {
            sp -= 1;
            let (i, d) = stack[sp];
            if d <= cull {
                node = nodes[i as usize];
                live = true;
                break;
            }
        }
    }
    stats.nodes_visited += visited;
    stats.ray_box_tests += boxes;
}

/// Walks `nodes` until `leaf(range)` reports a hit; returns whether one did.
#[inline(always)]
pub(crate) fn walk_any(
    nodes: &[BvhNode],
    ray: &Ray,
    stats: &mut TraversalStats,
    mut leaf: impl FnMut(core::ops::Range<usize>) -> bool,
) -> bool {
    let Some(root) = nodes.first() else {
        return false;
    };
    let slab = SlabRay::new(ray.origin, ray.dir, ray.tnear);
    let (mut visited, mut boxes) = (0u64, 1u64);
    let tfar = cull_bound(ray.tfar);
    let mut found = false;
    let mut stack = [0u32; MAX_DEPTH];
    let mut sp = 0usize;
    let mut node = *root;
    let mut live = slab.enter_node(root, tfar) != MISS;
    while live {
        visited += 1;
        if node.is_leaf() {
            if leaf(node.prim_range()) {
                found = true;
                break;
            }
        } else {
            let l = node.left_first as usize;
            let (a, b) = (&nodes[l], &nodes[l + 1]);
            let (da, db) = (slab.enter_node(a, tfar), slab.enter_node(b, tfar));
            boxes += 2;
            let (near, far, dn, df) = if da <= db {
                (a, l + 1, da, db)
            } else {
                (b, l, db, da)
            };
            if dn != MISS {
                if df != MISS {
                    stack[sp] = far as u32;
                    sp += 1;
                }
                node = *near;
                continue;
            }
        }
        live = sp > 0;
        if live {
            sp -= 1;
            node = nodes[stack[sp] as usize];
        }
    }
    stats.nodes_visited += visited;
    stats.ray_box_tests += boxes;
    found
}

impl Intersector for Bvh {
    #[inline(always)]
    fn intersect(&self, ray: &Ray, stats: &mut TraversalStats) -> Option<Hit> {
        stats.count_ray(
            #[inline(always)]
            |s| self.closest_hit(ray, s),
        )
    }

    #[inline(always)]
    fn occluded(&self, ray: &Ray, stats: &mut TraversalStats) -> bool {
        stats.count_ray(
            #[inline(always)]
            |s| self.any_hit(ray, s),
        )
    }

    /// Each ray alone, the traversal compiled for the best SIMD level the CPU has.
    fn intersect_each(&self, rays: &[Ray], hits: &mut [Option<Hit>], stats: &mut TraversalStats) {
        crate::packet::single::intersect_each(self, rays, hits, stats);
    }

    /// Each ray alone (see `intersect_each`).
    fn occluded_each(&self, rays: &[Ray], occluded: &mut [bool], stats: &mut TraversalStats) {
        crate::packet::single::occluded_each(self, rays, occluded, stats);
    }

    /// As one packet (fewer than [`crate::MIN_PACKET`] rays: one by one); the hits are
    /// those of [`Intersector::intersect`], bit for bit.
    fn intersect_packet(
        &self,
        rays: &RayPacket,
        hits: &mut [Option<Hit>],
        stats: &mut TraversalStats,
    ) {
        crate::packet::bvh::closest(self, rays, hits, stats);
    }

    /// As one packet (see `intersect_packet`).
    fn occluded_packet(&self, rays: &RayPacket, occluded: &mut [bool], stats: &mut TraversalStats) {
        crate::packet::bvh::occluded(self, rays, occluded, stats);
    }

    fn bounds(&self) -> Aabb {
        Bvh::bounds(self)
    }

    fn stats(&self) -> AccelStats {
        AccelStats {
            nodes: self.nodes().len(),
            primitives: self.len(),
            bytes: self.bytes(),
            sah_cost: self.sah_cost(),
        }
    }
}
