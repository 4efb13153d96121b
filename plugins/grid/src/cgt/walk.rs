//! The march: a packet loaded into grid space, its march axis chosen, then slice by slice
//! every cell of the slice's box visited and its triangles culled, mailboxed and tested.

use kinetrace_engine::simd::{Isa, SimdTask, dispatch};
use kinetrace_engine::{Hit, RayPacket, TraversalStats};

use super::cull::ChunkPlanes;
use super::{CHUNKS, LANES, Packet, with_packet};
use crate::build::CELL_PAD;
use crate::dda::walk;
use crate::grid::{Grid, MULTI};
use crate::mailbox::{Mailbox, with_mailbox};
use kinetrace_engine::lanes::{bits, watertight_chunk};

/// Margin, in cells, of the slice boxes and the culling planes (over [`CELL_PAD`], for the
/// rounding of the f32 rays moved to grid space).
const MARCH_PAD: f64 = 2.0 * CELL_PAD as f64;

/// A packet is traced ray by ray when its slice boxes would hold more than this many cells
/// per valid ray: in all for a scattered packet, on average per slice for the others. It
/// has diverged too far for slices to pay.
///
/// PERF: for scattered packets, cells summed over the slices; higher limits traced explode's
/// and marbles' shadow packets slower (measured in 5688c13).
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

/// Loads `rays` into `p` (the engine's ray lanes with their constants and cleared hits, then
/// the grid-space segments) and plans the walk.
///
/// PERF: written as loops over the sixteen lanes of a chunk, with selects for the clip, so
/// that the dispatched copies vectorise them (the set-up was most of a primary packet's
/// time: one ray at a time through `WatertightRay::new`, `dda::clip` and `Option<Segment>`s;
/// measured in 4a123eb).
#[inline(always)]
fn load(p: &mut Packet, grid: &Grid, rays: &RayPacket) -> Plan {
    p.rays.load(rays);
    let n = p.rays.n;
    let s = &grid.space;
    let any_cells = s.cells() > 0;
    let (gmin, inv_cell) = (s.min.to_array(), s.inv_cell.to_array());
    let res = s.res.as_vec3().to_array();
    for c in 0..p.rays.chunks {
        let r = &p.rays;
        let o = [r.o[0].chunk(c), r.o[1].chunk(c), r.o[2].chunk(c)];
        let d = [r.d[0].chunk(c), r.d[1].chunk(c), r.d[2].chunk(c)];
        let (tnear, tfar) = (r.tnear.chunk(c), r.tfar.chunk(c));
        let mut valid = [false; LANES];
        let mut seg_oc = [[0.0f32; LANES]; 3];
        let mut seg_dc = [[0.0f32; LANES]; 3];
        let mut seg_t = [0.0f32; LANES];
        let mut seg_t1 = [0.0f32; LANES];
        for l in 0..LANES {
            let i = c * LANES + l;
            // The grid-space segment of `dda::clip`, by selects.
            let oc = [0, 1, 2].map(|a| (o[a][l] - gmin[a]) * inv_cell[a]);
            let dc = [0, 1, 2].map(|a| d[a][l] * inv_cell[a]);
            let finite = (0..3).all(|a| o[a][l].is_finite() && d[a][l].is_finite());
            let moving = d[0][l] != 0.0 || d[1][l] != 0.0 || d[2][l] != 0.0;
            let (mut t0, mut t1, mut inside) = (tnear[l], tfar[l], true);
            for a in 0..3 {
                let (lo, hi) = (-CELL_PAD, res[a] + CELL_PAD);
                let zero = dc[a] == 0.0;
                let inv = 1.0 / dc[a];
                let ta = (lo - oc[a]) * inv;
                let tb = (hi - oc[a]) * inv;
                inside &= !zero || (oc[a] >= lo && oc[a] <= hi);
                t0 = if zero { t0 } else { t0.max(ta.min(tb)) };
                t1 = if zero { t1 } else { t1.min(ta.max(tb)) };
            }
            valid[l] = i < n && any_cells && finite && moving && inside && t0 <= t1;
            for a in 0..3 {
                seg_oc[a][l] = oc[a];
                seg_dc[a][l] = dc[a];
            }
            seg_t[l] = t0;
            seg_t1[l] = t1;
        }
        p.valid[c] = bits(&valid);
        for a in 0..3 {
            *p.seg_oc[a].chunk_mut(c) = seg_oc[a];
            *p.seg_dc[a].chunk_mut(c) = seg_dc[a];
        }
        *p.seg_t.chunk_mut(c) = seg_t;
        *p.seg_t1.chunk_mut(c) = seg_t1;
        p.last.chunk_mut(c).fill(-1);
    }
    plan(p, grid)
}

/// The valid rays of chunk `c` as lane flags.
#[inline(always)]
fn valid_lanes(p: &Packet, c: usize) -> [bool; LANES] {
    core::array::from_fn(|l| p.valid[c] & (1 << l) != 0)
}

/// The march axis: one along which every valid ray moves the same way, the one they move
/// fastest along (in cells); `None` when there is none.
#[inline(always)]
fn march_axis(p: &Packet) -> Option<(usize, i32)> {
    let mut pos = [true; 3];
    let mut neg = [true; 3];
    let mut speed = [0.0f32; 3];
    for c in 0..p.rays.chunks {
        let on = valid_lanes(p, c);
        let dc = [0, 1, 2].map(|a| *p.seg_dc[a].chunk(c));
        let mut sp = [[0.0f32; LANES]; 3];
        let mut ps = [[true; LANES]; 3];
        let mut ng = [[true; LANES]; 3];
        for l in 0..LANES {
            let m = dc[0][l].abs().max(dc[1][l].abs()).max(dc[2][l].abs());
            let inv = 1.0 / m;
            for a in 0..3 {
                sp[a][l] = if on[l] { dc[a][l].abs() * inv } else { 0.0 };
                ps[a][l] = !on[l] || dc[a][l] > 0.0;
                ng[a][l] = !on[l] || dc[a][l] < 0.0;
            }
        }
        for a in 0..3 {
            speed[a] += sp[a].iter().sum::<f32>();
            pos[a] &= ps[a].iter().all(|&b| b);
            neg[a] &= ng[a].iter().all(|&b| b);
        }
    }
    let mut best: Option<(usize, i32, f32)> = None;
    for a in 0..3 {
        if (pos[a] || neg[a]) && best.is_none_or(|b| speed[a] > b.2) {
            best = Some((a, if pos[a] { 1 } else { -1 }, speed[a]));
        }
    }
    best.map(|(a, s, _)| (a, s))
}

/// The march's slices, bounds and planes, and each ray's last slice.
#[inline(always)]
fn plan(p: &mut Packet, grid: &Grid) -> Plan {
    let valid = valid_rays(p);
    if valid == 0 {
        return Plan::Nothing;
    }
    let Some((ka, sign)) = march_axis(p) else {
        return Plan::Single;
    };
    let axes = [ka, (ka + 1) % 3, (ka + 2) % 3];
    let res_k = grid.space.res[ka] as i32;
    let sgn = f64::from(sign);
    let mut k_in = [0.0f64; kinetrace_engine::PACKET_RAYS];
    let (k_lo, k_hi) = entries(p, ka, &mut k_in);
    let (first, k0, slices) = first_slice(sign, k_lo, k_hi, res_k);
    let mut lines = ChunkLines::empty();
    let mut max_last = -1;
    let o0 = first_origin(p);
    let mut scattered = false;
    // Each ray's line across the march, its segment's march range and slices, gathered
    // into its chunk's bounds; whether the rays start from more than one point.
    for c in 0..p.rays.chunks {
        let on = valid_lanes(p, c);
        let mut line = [[0.0f64; LANES]; 4];
        let mut seg = [[0.0f64; LANES]; 2];
        let mut span = [[0i32; LANES]; 2];
        for l in 0..LANES {
            let i = c * LANES + l;
            let (ok, dk) = (f64::from(p.seg_oc[ka].0[i]), f64::from(p.seg_dc[ka].0[i]));
            p.ok_march[i] = ok;
            p.dk_march[i] = dk;
            let s_in = sgn * (k_in[i] - k0);
            let s_end = sgn * (ok + f64::from(p.seg_t1.0[i]) * dk - k0);
            // Clamped to be non-negative first, truncation is floor.
            let last = ((s_end + MARCH_PAD).max(0.0) as i32).min(slices - 1);
            p.last.0[i] = if on[l] { last } else { -1 };
            let first = ((s_in - MARCH_PAD).max(0.0) as i32).min(last);
            let inv_dk = 1.0 / dk;
            for (q, a) in [axes[1], axes[2]].into_iter().enumerate() {
                let slope = f64::from(p.seg_dc[a].0[i]) * inv_dk;
                line[2 * q][l] = f64::from(p.seg_oc[a].0[i]) + (k0 - ok) * slope;
                line[2 * q + 1][l] = slope * sgn;
            }
            seg[0][l] = s_in;
            seg[1][l] = s_end;
            span[0][l] = if on[l] { first } else { i32::MAX };
            span[1][l] = if on[l] { last } else { -1 };
            scattered |= on[l] && (0..3).any(|a| p.seg_oc[a].0[i] != o0[a]);
        }
        lines.add_chunk(c, &on, &line, &seg, &span);
        max_last = max_last.max(lines.j_last[c]);
    }
    let planes = ChunkPlanes::from_lines(&lines.l, &lines.s_in, &lines.s_out, MARCH_PAD);
    let res = grid.space.res;
    let (ru, rv) = (f64::from(res[axes[1]]), f64::from(res[axes[2]]));
    let pl = packet_lines(&lines);
    // Scattered: the cells the chunks' slice boxes hold in all, before any hit. Otherwise
    // the average line box over the slices the packet may visit (not times the slices:
    // primary packets stop at their hits, long before the last slice).
    let cells = if scattered {
        scattered_cells(&lines, max_last, ru, rv)
    } else {
        line_cells(&pl, max_last)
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

/// The number of valid rays.
#[inline(always)]
fn valid_rays(p: &Packet) -> u32 {
    p.valid[..p.rays.chunks]
        .iter()
        .map(|v| v.count_ones())
        .sum()
}

/// The march coordinate of every segment's start (into `k_in`, by ray), and its extreme over
/// the packet: `(k_lo, k_hi)`.
#[inline(always)]
fn entries(p: &Packet, ka: usize, k_in: &mut [f64; kinetrace_engine::PACKET_RAYS]) -> (f64, f64) {
    let mut k_lo = f64::INFINITY;
    let mut k_hi = f64::NEG_INFINITY;
    for c in 0..p.rays.chunks {
        let on = valid_lanes(p, c);
        let (oc, dc, t0) = (
            p.seg_oc[ka].chunk(c),
            p.seg_dc[ka].chunk(c),
            p.seg_t.chunk(c),
        );
        let mut lo = [f64::INFINITY; LANES];
        let mut hi = [f64::NEG_INFINITY; LANES];
        for l in 0..LANES {
            let k = f64::from(oc[l]) + f64::from(t0[l]) * f64::from(dc[l]);
            k_in[c * LANES + l] = k;
            lo[l] = if on[l] { k } else { f64::INFINITY };
            hi[l] = if on[l] { k } else { f64::NEG_INFINITY };
        }
        k_lo = lo.iter().copied().fold(k_lo, f64::min);
        k_hi = hi.iter().copied().fold(k_hi, f64::max);
    }
    (k_lo, k_hi)
}

/// The march's first slice: the one holding the packet's first segment start (`k_lo`, or
/// `k_hi` marching down, `sign` < 0), less the margin, within the `res_k` slices; the plane
/// `k0` where the march coordinate `s` is 0 (that slice's near side); and the number of
/// slices from it to the grid's far side.
#[inline(always)]
fn first_slice(sign: i32, k_lo: f64, k_hi: f64, res_k: i32) -> (i32, f64, i32) {
    let (first, k0) = if sign > 0 {
        let f = ((k_lo - MARCH_PAD).floor() as i32).clamp(0, res_k - 1);
        (f, f64::from(f))
    } else {
        let f = ((k_hi + MARCH_PAD).floor() as i32).clamp(0, res_k - 1);
        (f, f64::from(f + 1))
    };
    let slices = if sign > 0 { res_k - first } else { first + 1 };
    (first, k0, slices)
}

/// The first valid ray's origin (grid space).
#[inline(always)]
fn first_origin(p: &Packet) -> [f32; 3] {
    let c = p.valid.iter().position(|&v| v != 0).expect("a valid ray");
    let i = c * LANES + p.valid[c].trailing_zeros() as usize;
    [0, 1, 2].map(|a| p.seg_oc[a].0[i])
}

/// The packet's line bounds: `[a_min_u, b_min_u, a_max_u, b_max_u, then v]`, over the
/// chunks' bounds in `lines`.
///
/// Rays from one point (a pinhole camera's, `scattered` false) are bounded well by their
/// lines; others (shadow rays from scattered hit points) only where their segments are.
#[inline(always)]
fn packet_lines(lines: &ChunkLines) -> [f64; 8] {
    core::array::from_fn(|q| {
        let x = lines.l[q].iter().copied();
        if q % 4 < 2 {
            x.fold(f64::INFINITY, f64::min)
        } else {
            x.fold(f64::NEG_INFINITY, f64::max)
        }
    })
}

/// The cells the chunks' slice boxes hold in all over the slices `0..=max_last`, clipped to
/// the `ru` by `rv` cells across the march.
#[inline(always)]
fn scattered_cells(lines: &ChunkLines, max_last: i32, ru: f64, rv: f64) -> f64 {
    let mut cells = 0.0;
    for j in 0..=max_last {
        if let Some(b) = lines.slice_box(j, lines.active(j)) {
            let w = (b[1].min(ru) - b[0].max(0.0)).max(0.0) + 1.0;
            let h = (b[3].min(rv) - b[2].max(0.0)).max(0.0) + 1.0;
            cells += w * h;
        }
    }
    cells
}

/// The cells of the packet's line box `pl` ([`packet_lines`]) at the middle of the slices
/// `0..=max_last`.
#[inline(always)]
fn line_cells(pl: &[f64; 8], max_last: i32) -> f64 {
    let mid = f64::from(max_last + 1) / 2.0;
    let width = |b: &[f64]| (b[2] - b[0]) + (b[3] - b[1]) * mid + b[1].abs().max(b[3].abs()) + 1.0;
    width(&pl[..4]) * width(&pl[4..])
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

    /// Chunk `c`'s bounds from its rays (lanes set in `on`): their lines `[au, bu, av, bv]`,
    /// segments `[s_in, s_out]` and slices `[first, last]`; a chunk without rays keeps
    /// bounds that exclude everything.
    #[inline(always)]
    fn add_chunk(
        &mut self,
        c: usize,
        on: &[bool; LANES],
        line: &[[f64; LANES]; 4],
        seg: &[[f64; LANES]; 2],
        span: &[[i32; LANES]; 2],
    ) {
        let min = |x: &[f64; LANES]| {
            (0..LANES).fold(
                f64::INFINITY,
                |m, l| if on[l] && x[l] < m { x[l] } else { m },
            )
        };
        let max = |x: &[f64; LANES]| {
            (0..LANES).fold(
                f64::NEG_INFINITY,
                |m, l| if on[l] && x[l] > m { x[l] } else { m },
            )
        };
        for (q, x) in line.iter().enumerate() {
            let lo = 4 * (q / 2) + q % 2;
            self.l[lo][c] = min(x);
            self.l[lo + 2][c] = max(x);
        }
        self.s_in[c] = min(&seg[0]);
        self.s_out[c] = max(&seg[1]);
        self.j_first[c] = span[0].iter().copied().fold(i32::MAX, i32::min);
        self.j_last[c] = span[1].iter().copied().fold(-1, i32::max);
    }

    /// The chunks that may have a ray in slice `j`.
    #[inline(always)]
    fn active(&self, j: i32) -> u16 {
        let on: [bool; CHUNKS] =
            core::array::from_fn(|c| self.j_first[c] <= j && j <= self.j_last[c]);
        bits(&on)
    }

    /// After hits: each chunk's last slice from its rays' (lowered) last slices.
    #[inline(always)]
    fn lower_last(&mut self, p: &Packet) {
        for c in 0..p.rays.chunks {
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
        for (c, a) in act.iter_mut().enumerate().take(p.rays.chunks) {
            // Every ray not done yet, also those whose segment starts in a later slice: a
            // triangle met now is mailboxed for the whole packet, so it is tested against
            // every ray that may still hit it.
            let last = p.last.chunk(c);
            let alive: [bool; LANES] = core::array::from_fn(|l| last[l] >= j);
            *a = bits(&alive);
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
                        let h = watertight_chunk::<ANY>(
                            &mut p.rays,
                            c,
                            &tri.map(|q| q.to_array()),
                            act[c],
                            prim,
                        );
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
            let k = p.ok_march[i] + f64::from(p.rays.tfar.0[i]) * p.dk_march[i];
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
                        p.rays.tfar.0[i] = h.t;
                        p.rays.u.0[i] = h.u;
                        p.rays.v.0[i] = h.v;
                        p.rays.prim.0[i] = h.prim;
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
            let prim = p.rays.prim.0[i];
            out(
                i,
                (prim != u32::MAX)
                    .then(|| Hit::soup(p.rays.tfar.0[i], p.rays.u.0[i], p.rays.v.0[i], prim)),
            );
        }
    });
}
