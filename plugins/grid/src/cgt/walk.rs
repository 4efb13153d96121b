//! The march: a packet loaded into grid space, its march axis chosen, then slice by slice
//! every cell of the slice's box visited and its triangles culled, mailboxed and tested.

use glam::Vec3;
use kinetrace_engine::geometry::WatertightRay;
use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, RayPacket, TraversalStats};

use super::cull::ChunkPlanes;
use super::kernel::{MIXED, pack_axes, test_chunk};
use super::{CHUNKS, LANES, Packet, with_packet};
use crate::build::CELL_PAD;
use crate::dda::{clip, walk};
use crate::grid::{Grid, MULTI};
use crate::mailbox::{Mailbox, with_mailbox};

/// Margin, in cells, of the slice boxes and the culling planes (over [`CELL_PAD`], for the
/// rounding of the f32 rays moved to grid space).
const MARCH_PAD: f64 = 2.0 * CELL_PAD as f64;

/// A packet is traced ray by ray when its slice boxes would hold more than this many cells
/// per valid ray on average: it has diverged too far for slices to pay.
const MAX_CELLS_PER_RAY: f64 = 2.0;

/// How a loaded packet is traced.
enum Plan {
    /// No ray has a segment in the grid.
    Nothing,
    /// No shared march axis, or too incoherent: ray by ray.
    Single,
    /// Slice by slice.
    March(Box<March>),
}

/// The march of a packet.
struct March {
    /// Grid axes: march, then the two across it.
    axes: [usize; 3],
    /// Direction of the march along its axis (+1 or -1).
    sign: i32,
    /// The first slice's index along the march axis.
    first: i32,
    /// The plane where the march coordinate `s` is 0.
    k0: f64,
    /// The packet's `[a_min_u, b_min_u, a_max_u, b_max_u, a_min_v, b_min_v, a_max_v,
    /// b_max_v]` (see [`ChunkPlanes`]).
    bounds: [f64; 8],
    planes: ChunkPlanes,
    /// The last slice any ray takes part in.
    max_last: i32,
}

/// A ray's grid-space segment, for the set-up.
#[derive(Clone, Copy)]
struct Segment {
    oc: Vec3,
    dc: Vec3,
    t0: f32,
    t1: f32,
}

/// Loads `rays` into `p` (constants, cleared hits) and plans the walk.
#[inline(always)]
#[expect(clippy::needless_range_loop, reason = "`i` indexes a dozen SoA arrays")]
fn load(p: &mut Packet, grid: &Grid, rays: &RayPacket) -> Plan {
    let n = rays.len();
    p.n = n;
    p.chunks = n.div_ceil(LANES);
    let s = &grid.space;
    let res = s.res.as_vec3();
    let mut seg = [None::<Segment>; kinetrace_engine::PACKET_RAYS];
    for i in 0..p.chunks * LANES {
        let r = rays.ray(i.min(n - 1));
        let tfar = if i < n { r.tfar } else { f32::NEG_INFINITY };
        let wr = WatertightRay::new(r.origin, r.dir, r.tnear, tfar);
        let k = wr.axes();
        let sh = wr.shear();
        for a in 0..3 {
            p.o[a].0[i] = r.origin[a];
            p.d[a].0[i] = r.dir[a];
            p.k[a].0[i] = k[a] as u32;
            p.shear[a].0[i] = sh[a];
            p.ok[a].0[i] = r.origin[k[a]];
        }
        p.tnear.0[i] = r.tnear;
        p.tfar.0[i] = tfar;
        p.prim.0[i] = u32::MAX;
        p.last.0[i] = -1;
        if i < n
            && s.cells() > 0
            && r.origin.is_finite()
            && r.dir.is_finite()
            && r.dir != Vec3::ZERO
        {
            let oc = s.to_grid(r.origin);
            let dc = r.dir * s.inv_cell;
            seg[i] = clip(oc, dc, res, r.tnear, r.tfar).map(|(t0, t1)| Segment { oc, dc, t0, t1 });
        }
    }
    for c in 0..p.chunks {
        let first = pack_axes(core::array::from_fn(|a| p.k[a].0[c * LANES] as usize));
        let same = (0..LANES).all(|l| {
            pack_axes(core::array::from_fn(|a| p.k[a].0[c * LANES + l] as usize)) == first
        });
        p.axes[c] = if same { first } else { MIXED };
        p.valid[c] = (0..LANES).fold(0, |m, l| m | (u16::from(seg[c * LANES + l].is_some()) << l));
    }
    plan(p, grid, &seg[..n])
}

/// The march axis: one along which every valid ray moves the same way, the one they move
/// fastest along (in cells); `None` when there is none.
fn march_axis(seg: &[Option<Segment>]) -> Option<(usize, i32)> {
    let mut best: Option<(usize, i32, f32)> = None;
    for a in 0..3 {
        let (mut pos, mut neg, mut speed) = (true, true, 0.0f32);
        for sg in seg.iter().flatten() {
            pos &= sg.dc[a] > 0.0;
            neg &= sg.dc[a] < 0.0;
            speed += sg.dc[a].abs() / sg.dc.abs().max_element();
        }
        if (pos || neg) && best.is_none_or(|b| speed > b.2) {
            best = Some((a, if pos { 1 } else { -1 }, speed));
        }
    }
    best.map(|(a, s, _)| (a, s))
}

/// The march's slices, bounds and planes, and each ray's last slice.
fn plan(p: &mut Packet, grid: &Grid, seg: &[Option<Segment>]) -> Plan {
    let valid = seg.iter().flatten().count();
    if valid == 0 {
        return Plan::Nothing;
    }
    let Some((ka, sign)) = march_axis(seg) else {
        return Plan::Single;
    };
    let axes = [ka, (ka + 1) % 3, (ka + 2) % 3];
    let res_k = grid.space.res[ka] as i32;
    let sgn = f64::from(sign);
    let k_at = |sg: &Segment, t: f32| f64::from(sg.oc[ka]) + f64::from(t) * f64::from(sg.dc[ka]);
    let (first, k0) = if sign > 0 {
        let kmin = seg
            .iter()
            .flatten()
            .map(|sg| k_at(sg, sg.t0))
            .fold(f64::INFINITY, f64::min);
        let f = ((kmin - MARCH_PAD).floor() as i32).clamp(0, res_k - 1);
        (f, f64::from(f))
    } else {
        let kmax = seg
            .iter()
            .flatten()
            .map(|sg| k_at(sg, sg.t0))
            .fold(f64::NEG_INFINITY, f64::max);
        let f = ((kmax + MARCH_PAD).floor() as i32).clamp(0, res_k - 1);
        (f, f64::from(f + 1))
    };
    let slices = if sign > 0 { res_k - first } else { first + 1 };
    let mut bounds = [
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    ];
    let mut bounds_v = bounds;
    let mut planes = ChunkPlanes::empty();
    let mut max_last = -1;
    for (i, sg) in seg.iter().enumerate() {
        let Some(sg) = sg else { continue };
        let (ok, dk) = (f64::from(sg.oc[ka]), f64::from(sg.dc[ka]));
        p.ok_march[i] = ok;
        p.dk_march[i] = dk;
        let s_end = sgn * (k_at(sg, sg.t1) - k0);
        let last = ((s_end + MARCH_PAD).floor() as i32).clamp(0, slices - 1);
        p.last.0[i] = last;
        max_last = max_last.max(last);
        let across = |a: usize| {
            let slope = f64::from(sg.dc[a]) / dk;
            (f64::from(sg.oc[a]) + (k0 - ok) * slope, slope * sgn)
        };
        let (au, bu) = across(axes[1]);
        let (av, bv) = across(axes[2]);
        for (b, (x, y)) in [(&mut bounds, (au, bu)), (&mut bounds_v, (av, bv))] {
            b[0] = b[0].min(x);
            b[1] = b[1].min(y);
            b[2] = b[2].max(x);
            b[3] = b[3].max(y);
        }
        planes.add_ray(i / LANES, au, bu, av, bv, MARCH_PAD);
    }
    let all = [
        bounds[0],
        bounds[1],
        bounds[2],
        bounds[3],
        bounds_v[0],
        bounds_v[1],
        bounds_v[2],
        bounds_v[3],
    ];
    // The average box over the slices the packet may visit.
    let mid = f64::from(max_last + 1) / 2.0;
    let width = |b: &[f64]| (b[2] - b[0]) + (b[3] - b[1]) * mid + b[1].abs().max(b[3].abs()) + 1.0;
    if width(&all[..4]) * width(&all[4..]) > MAX_CELLS_PER_RAY * valid as f64 {
        return Plan::Single;
    }
    Plan::March(Box::new(March {
        axes,
        sign,
        first,
        k0,
        bounds: all,
        planes,
        max_last,
    }))
}

/// What a march counted.
#[derive(Default)]
struct Counts {
    cells: u64,
    tests: u64,
}

/// Walks the slices of `m`, recording hits into `p`.
#[inline(always)]
fn march<const ANY: bool>(
    p: &mut Packet,
    grid: &Grid,
    m: &mut March,
    mut mb: Option<&mut Mailbox>,
    cull: bool,
) -> Counts {
    let s = &grid.space;
    let res = s.res.as_ivec3();
    let stride = [
        1usize,
        s.res.x as usize,
        s.res.x as usize * s.res.y as usize,
    ];
    let [ka, ua, va] = m.axes;
    let b = m.bounds;
    let mut lo_u = b[0] + b[1].min(0.0) - MARCH_PAD;
    let mut hi_u = b[2] + b[3].max(0.0) + MARCH_PAD;
    let mut lo_v = b[4] + b[5].min(0.0) - MARCH_PAD;
    let mut hi_v = b[6] + b[7].max(0.0) + MARCH_PAD;
    let mut counts = Counts::default();
    let mut j = 0i32;
    while j <= m.max_last {
        let k = m.first + m.sign * j;
        let mut act = [0u16; CHUNKS];
        let mut act_any = 0u16;
        for (c, a) in act.iter_mut().enumerate().take(p.chunks) {
            let last = p.last.chunk(c);
            let alive: [bool; LANES] = core::array::from_fn(|l| last[l] >= j);
            *a = super::kernel::bits(&alive);
            act_any |= u16::from(*a != 0) << c;
        }
        let u0 = (lo_u.floor().max(0.0) as i32).min(res[ua]);
        let u1 = (hi_u.floor() as i32).min(res[ua] - 1);
        let v0 = (lo_v.floor().max(0.0) as i32).min(res[va]);
        let v1 = (hi_v.floor() as i32).min(res[va] - 1);
        let mut hit_any = false;
        let base = k as usize * stride[ka];
        'slice: for v in v0..=v1 {
            for u in u0..=u1 {
                counts.cells += 1;
                let idx = base + u as usize * stride[ua] + v as usize * stride[va];
                for &r in grid.cell(idx) {
                    let prim = r & !MULTI;
                    if r & MULTI != 0
                        && let Some(mb) = mb.as_deref_mut()
                        && !mb.insert(prim)
                    {
                        continue;
                    }
                    let tri = &grid.triangles[prim as usize];
                    let mut chunks = act_any;
                    if cull {
                        let corners = tri.map(|q| {
                            let g = s.to_grid(q);
                            [g[ua], g[va], m.sign as f32 * (g[ka] - m.k0 as f32)]
                        });
                        chunks &= m.planes.overlap(&corners);
                    }
                    while chunks != 0 {
                        let c = chunks.trailing_zeros() as usize;
                        chunks &= chunks - 1;
                        counts.tests += u64::from(act[c].count_ones());
                        let h = test_chunk::<ANY>(p, c, tri, act[c], prim);
                        if h != 0 {
                            hit_any = true;
                            lower_last::<ANY>(p, m, c, h, j);
                            if ANY {
                                act[c] &= !h;
                                if act[c] == 0 {
                                    act_any &= !(1 << c);
                                }
                            }
                        }
                    }
                    if act_any == 0 {
                        break 'slice;
                    }
                }
            }
        }
        if hit_any {
            m.max_last = (0..p.chunks * LANES)
                .map(|i| p.last.0[i])
                .max()
                .unwrap_or(-1);
        }
        lo_u += b[1];
        hi_u += b[3];
        lo_v += b[5];
        hi_v += b[7];
        j += 1;
    }
    counts
}

/// The rays of chunk `c` in `h` just hit: an any-hit ray is done; a closest-hit ray takes
/// part up to the slice holding its new hit.
#[inline(always)]
fn lower_last<const ANY: bool>(p: &mut Packet, m: &March, c: usize, h: u16, j: i32) {
    let mut h = h;
    while h != 0 {
        let i = c * LANES + h.trailing_zeros() as usize;
        h &= h - 1;
        if ANY {
            p.last.0[i] = -1;
        } else {
            let k = p.ok_march[i] + f64::from(p.tfar.0[i]) * p.dk_march[i];
            let s = f64::from(m.sign) * (k - m.k0);
            let slice = ((s + MARCH_PAD).floor() as i32).max(j);
            p.last.0[i] = p.last.0[i].min(slice);
        }
    }
}

/// One packet's traversal, compiled per instruction set.
struct Task<'a, const ANY: bool> {
    grid: &'a Grid,
    rays: &'a RayPacket,
    p: &'a mut Packet,
    mb: &'a mut Mailbox,
    stats: &'a mut TraversalStats,
}

impl<const ANY: bool> SimdTask for Task<'_, ANY> {
    type Out = ();

    #[inline(always)]
    fn run<S: Isa>(self) {
        let Task {
            grid,
            rays,
            p,
            mb,
            stats,
        } = self;
        let mailbox = grid.settings.mailbox;
        match load(p, grid, rays) {
            Plan::Nothing => stats.rays += rays.len() as u64,
            Plan::Single => {
                for i in 0..rays.len() {
                    mb.reset();
                    let hit = walk::<ANY>(grid, &rays.ray(i), mailbox.then_some(&mut *mb), stats);
                    if let Some(h) = hit {
                        p.tfar.0[i] = h.t;
                        p.u.0[i] = h.u;
                        p.v.0[i] = h.v;
                        p.prim.0[i] = h.prim;
                    }
                }
            }
            Plan::March(mut m) => {
                let counts = march::<ANY>(
                    p,
                    grid,
                    &mut m,
                    mailbox.then_some(mb),
                    grid.settings.frustum_cull,
                );
                stats.rays += rays.len() as u64;
                stats.nodes_visited += counts.cells;
                stats.ray_tri_tests += counts.tests;
            }
        }
    }
}

/// Traces a packet (closest hits, or any hit for `ANY`) and hands each ray's result to
/// `out(i, hit)`.
pub(crate) fn trace_packet<const ANY: bool>(
    grid: &Grid,
    rays: &RayPacket,
    stats: &mut TraversalStats,
    mut out: impl FnMut(usize, Option<Hit>),
) {
    if rays.is_empty() {
        return;
    }
    with_packet(|p| {
        with_mailbox(|mb| {
            dispatch(Task::<ANY> {
                grid,
                rays,
                p,
                mb,
                stats,
            })
        });
        for i in 0..rays.len() {
            let prim = p.prim.0[i];
            out(
                i,
                (prim != u32::MAX).then(|| Hit::soup(p.tfar.0[i], p.u.0[i], p.v.0[i], prim)),
            );
        }
    });
}
