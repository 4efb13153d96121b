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
/// per valid ray: in all for a scattered packet, on average per slice for the others. It
/// has diverged too far for slices to pay.
///
/// PERF: for scattered packets, cells summed over the slices (grid_measure, CGT only,
/// explode f30 / marbles f30, shadow): 2 -> 114 / 31 ms, 8 -> 185 / 40, 32 -> 209 / 44.
const MAX_CELLS_PER_RAY: f64 = 2.0;

/// How a loaded packet is traced.
#[expect(
    clippy::large_enum_variant,
    reason = "made once per packet on the stack (a box was a heap allocation per packet)"
)]
enum Plan {
    /// No ray has a segment in the grid.
    Nothing,
    /// No shared march axis, or too incoherent: ray by ray.
    Single,
    /// Slice by slice.
    March(March),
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
    planes: ChunkPlanes,
    lines: ChunkLines,
    /// The packet's line bounds (see [`ChunkPlanes`]) when its rays share their origin:
    /// the slice boxes are then those of the lines, a few additions per slice; `None`: the
    /// chunks' boxes ([`ChunkLines::slice_box`]).
    packet_lines: Option<[f64; 8]>,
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
#[inline(always)]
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

/// The march's slices, bounds and planes, and each ray's first and last slice.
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
    let mut planes = ChunkPlanes::empty();
    let mut lines = ChunkLines::empty();
    let mut max_last = -1;
    for (i, sg) in seg.iter().enumerate() {
        let Some(sg) = sg else { continue };
        let (ok, dk) = (f64::from(sg.oc[ka]), f64::from(sg.dc[ka]));
        p.ok_march[i] = ok;
        p.dk_march[i] = dk;
        let s_in = sgn * (k_at(sg, sg.t0) - k0);
        let s_end = sgn * (k_at(sg, sg.t1) - k0);
        // PERF: clamped to be non-negative first, truncation is floor (`floor` is a libm
        // call in this baseline-compiled function).
        let last = ((s_end + MARCH_PAD).max(0.0) as i32).min(slices - 1);
        p.last.0[i] = last;
        let first = ((s_in - MARCH_PAD).max(0.0) as i32).min(last);
        max_last = max_last.max(last);
        let across = |a: usize| {
            let slope = f64::from(sg.dc[a]) / dk;
            (f64::from(sg.oc[a]) + (k0 - ok) * slope, slope * sgn)
        };
        let (au, bu) = across(axes[1]);
        let (av, bv) = across(axes[2]);
        lines.add_ray(i / LANES, [au, bu, av, bv], [s_in, s_end], [first, last]);
        planes.add_ray(i / LANES, [au, bu, av, bv], [s_in, s_end], MARCH_PAD);
    }
    let res = grid.space.res;
    let (ru, rv) = (f64::from(res[axes[1]]), f64::from(res[axes[2]]));
    // Rays from one point (a pinhole camera's) are bounded well by their lines; others
    // (shadow rays from scattered hit points) only where their segments are.
    let o0 = seg.iter().flatten().next().map_or(Vec3::ZERO, |sg| sg.oc);
    let scattered = seg.iter().flatten().any(|sg| sg.oc != o0);
    // The packet's line bounds: [a_min_u, b_min_u, a_max_u, b_max_u, then v].
    let pl: [f64; 8] = core::array::from_fn(|q| {
        let x = lines.l[q].iter().copied();
        if q % 4 < 2 {
            x.fold(f64::INFINITY, f64::min)
        } else {
            x.fold(f64::NEG_INFINITY, f64::max)
        }
    });
    // Scattered: the cells the chunks' slice boxes hold in all, before any hit. Otherwise
    // the average line box over the slices the packet may visit (not times the slices:
    // primary packets stop at their hits, long before the last slice).
    let cells = if scattered {
        let mut cells = 0.0;
        for j in 0..=max_last {
            if let Some(b) = lines.slice_box(j, lines.active(j)) {
                let w = (b[1].min(ru) - b[0].max(0.0)).max(0.0) + 1.0;
                let h = (b[3].min(rv) - b[2].max(0.0)).max(0.0) + 1.0;
                cells += w * h;
            }
        }
        cells
    } else {
        let mid = f64::from(max_last + 1) / 2.0;
        let width =
            |b: &[f64]| (b[2] - b[0]) + (b[3] - b[1]) * mid + b[1].abs().max(b[3].abs()) + 1.0;
        width(&pl[..4]) * width(&pl[4..])
    };
    if cells > MAX_CELLS_PER_RAY * valid as f64 {
        return Plan::Single;
    }
    Plan::March(March {
        axes,
        sign,
        first,
        k0,
        planes,
        lines,
        packet_lines: (!scattered).then_some(pl),
        max_last,
    })
}

/// Per 16-ray chunk, the bounds of its rays' lines across the march (`U = a + b s`, as
/// [`ChunkPlanes`] but in f64) and the march range `[s_in, s_out]` of their segments: the
/// slice boxes are made of the chunks that have a ray in the slice, each chunk's lines
/// taken only over the part of the slice its segments cover. Shadow rays from scattered
/// points thus get a box per slice around the rays that are there, not around every ray's
/// line extended back to the first slice.
#[derive(Clone, Copy)]
struct ChunkLines {
    /// `[a_min_u, b_min_u, a_max_u, b_max_u, a_min_v, b_min_v, a_max_v, b_max_v]` per chunk.
    l: [[f64; CHUNKS]; 8],
    s_in: [f64; CHUNKS],
    s_out: [f64; CHUNKS],
    /// Per chunk, the slices its rays take part in: `j_first..=j_last` (a hull).
    j_first: [i32; CHUNKS],
    j_last: [i32; CHUNKS],
}

impl ChunkLines {
    fn empty() -> Self {
        let (lo, hi) = ([f64::INFINITY; CHUNKS], [f64::NEG_INFINITY; CHUNKS]);
        Self {
            l: [lo, lo, hi, hi, lo, lo, hi, hi],
            s_in: lo,
            s_out: hi,
            j_first: [i32::MAX; CHUNKS],
            j_last: [-1; CHUNKS],
        }
    }

    /// Widens chunk `c` by a ray's line `[au, bu, av, bv]`, segment `[s_in, s_out]` and
    /// slices `[first, last]`.
    #[inline(always)]
    fn add_ray(&mut self, c: usize, line: [f64; 4], [s_in, s_out]: [f64; 2], j: [i32; 2]) {
        self.j_first[c] = self.j_first[c].min(j[0]);
        self.j_last[c] = self.j_last[c].max(j[1]);
        let l = &mut self.l;
        for (q, x) in line.into_iter().enumerate() {
            let (lo, hi) = (2 * (q / 2) * 2 + q % 2, 2 * (q / 2) * 2 + q % 2 + 2);
            l[lo][c] = l[lo][c].min(x);
            l[hi][c] = l[hi][c].max(x);
        }
        self.s_in[c] = self.s_in[c].min(s_in);
        self.s_out[c] = self.s_out[c].max(s_out);
    }

    /// The chunks that may have a ray in slice `j`.
    #[inline(always)]
    fn active(&self, j: i32) -> u16 {
        let on: [bool; CHUNKS] =
            core::array::from_fn(|c| self.j_first[c] <= j && j <= self.j_last[c]);
        super::kernel::bits(&on)
    }

    /// After hits: each chunk's last slice from its rays' (lowered) last slices.
    #[inline(always)]
    fn lower_last(&mut self, p: &Packet) {
        for c in 0..p.chunks {
            self.j_last[c] = p.last.chunk(c).iter().copied().fold(-1, i32::max);
        }
    }

    /// The box `[lo_u, hi_u, lo_v, hi_v]` (grid space, padded) of slice `j` over the chunks
    /// set in `on`; `None` when `on` is empty.
    #[inline(always)]
    fn slice_box(&self, j: i32, on: u16) -> Option<[f64; 4]> {
        if on == 0 {
            return None;
        }
        // The chunk bounds hold for s >= 0 (every segment starts there, see `plan`).
        let (s_lo, s_hi) = (
            (f64::from(j) - MARCH_PAD).max(0.0),
            f64::from(j + 1) + MARCH_PAD,
        );
        let mut out = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        let l = &self.l;
        #[expect(
            clippy::needless_range_loop,
            reason = "`c` indexes ten per-chunk arrays"
        )]
        for c in 0..CHUNKS {
            if on & (1 << c) == 0 {
                continue;
            }
            let s0 = (self.s_in[c] - MARCH_PAD).max(s_lo);
            let s1 = (self.s_out[c] + MARCH_PAD).min(s_hi).max(s0);
            for (axis, base) in [(0, 0), (1, 4)] {
                let lo = (l[base][c] + l[base + 1][c] * s0).min(l[base][c] + l[base + 1][c] * s1);
                let hi = (l[base + 2][c] + l[base + 3][c] * s0)
                    .max(l[base + 2][c] + l[base + 3][c] * s1);
                out[2 * axis] = out[2 * axis].min(lo);
                out[2 * axis + 1] = out[2 * axis + 1].max(hi);
            }
        }
        Some([
            out[0] - MARCH_PAD,
            out[1] + MARCH_PAD,
            out[2] - MARCH_PAD,
            out[3] + MARCH_PAD,
        ])
    }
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
    // The packet's line box of slice `j` (when it has one), moved on by a slice each step.
    let mut line_box = m.packet_lines.map_or([0.0; 4], |b| {
        [
            b[0] + b[1].min(0.0) - MARCH_PAD,
            b[2] + b[3].max(0.0) + MARCH_PAD,
            b[4] + b[5].min(0.0) - MARCH_PAD,
            b[6] + b[7].max(0.0) + MARCH_PAD,
        ]
    });
    let mut counts = Counts::default();
    let mut j = 0i32;
    while j <= m.max_last {
        let k = m.first + m.sign * j;
        let mut act = [0u16; CHUNKS];
        let mut act_any = 0u16;
        for (c, a) in act.iter_mut().enumerate().take(p.chunks) {
            // Every ray not done yet, also those whose segment starts in a later slice: a
            // triangle met now is mailboxed for the whole packet, so it is tested against
            // every ray that may still hit it.
            let last = p.last.chunk(c);
            let alive: [bool; LANES] = core::array::from_fn(|l| last[l] >= j);
            *a = super::kernel::bits(&alive);
            act_any |= u16::from(*a != 0) << c;
        }
        let slice_box = match m.packet_lines {
            _ if act_any == 0 => None,
            Some(_) => Some(line_box),
            None => m.lines.slice_box(j, m.lines.active(j)),
        };
        if let Some(b) = m.packet_lines {
            line_box[0] += b[1];
            line_box[1] += b[3];
            line_box[2] += b[5];
            line_box[3] += b[7];
        }
        let Some([lo_u, hi_u, lo_v, hi_v]) = slice_box else {
            j += 1;
            continue;
        };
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
            m.lines.lower_last(p);
            m.max_last = m.lines.j_last.iter().copied().fold(-1, i32::max);
        }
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
