//! The per-frame build: bounds, resolution, then count, prefix sum and fill (Ize, Wald,
//! Robertson and Parker 2006, "An evaluation of parallel grid construction for ray tracing
//! dynamic scenes"), each pass parallel over a few contiguous parts of the soup (one per
//! thread), each part counting into and filling from its own per-cell counters (no atomic
//! read-modify-write), so no cell owns an allocation. The cell of a triangle in one cell,
//! and the (triangle, cell) pairs of the others, are found once, by the counting pass; the
//! fill pass does not read the soup again. A triangle whose box spans more than
//! [`SAT_MIN_CELLS`] cells is listed in the cells its triangle–box overlap test accepts
//! (Akenine-Möller 2001), not in every cell of its bounding box; smaller boxes (and columns
//! of cells) skip the test.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use glam::{UVec3, Vec3, Vec3A};
use kinetrace_engine::{Aabb, Triangle};
use rayon::prelude::*;

use crate::GridSettings;
use crate::grid::{Grid, GridSpace, MULTI};
use crate::overlap::TriSat;

/// Margin, in cells, by which cell boxes grow for the overlap test and bounding boxes for
/// the cell range: it covers the rounding of the world-to-grid map and of the traversals'
/// cell crossings, so that a hit point always lies in a cell that lists its triangle.
pub(crate) const CELL_PAD: f32 = 2e-3;

/// A triangle whose box spans at most this many cells is listed in all of them, without
/// the overlap test.
///
/// PERF: skipping the test on small boxes builds faster for a few more references, and the
/// packets' tests per ray and times did not move (measured in f22d757).
const SAT_MIN_CELLS: u32 = 8;

/// Cells per block of the parallel prefix sum.
const SCAN_BLOCK: usize = 1 << 15;

impl Grid {
    /// Builds a grid over `triangles` (world space; `Hit::prim` indexes them). Triangles
    /// with a non-finite corner are left out (no ray hits them). The soup is copied; see
    /// [`Grid::build_from_vec`] to hand it over instead.
    ///
    /// # Performance
    ///
    /// Parallel (rayon) from [`GridSettings::parallel_threshold`] triangles; two passes over
    /// the soup (bounds, then cells) and one over a cell index per triangle (fill), no
    /// atomic counter and no allocation per cell.
    pub fn build(triangles: &[Triangle], settings: &GridSettings) -> Self {
        let mut g = Self::default();
        g.rebuild(triangles, settings);
        g
    }

    /// [`Grid::build`] over a soup the grid takes (no copy).
    pub fn build_from_vec(triangles: Vec<Triangle>, settings: &GridSettings) -> Self {
        let mut g = Self::default();
        g.rebuild_from_vec(triangles, settings);
        g
    }

    /// Rebuilds this grid over `triangles`, reusing its buffers (the per-frame path: after
    /// the first frames it allocates only when the scene grows). Copies the soup.
    pub fn rebuild(&mut self, triangles: &[Triangle], settings: &GridSettings) {
        let par = triangles.len() >= settings.parallel_threshold;
        let mut own = std::mem::take(&mut self.triangles);
        own.clear();
        if par {
            own.par_extend(triangles.par_iter().copied());
        } else {
            own.extend_from_slice(triangles);
        }
        self.rebuild_from_vec(own, settings);
    }

    /// Rebuilds this grid over `triangles`, which it keeps (no copy); the previous soup is
    /// dropped (take it back first with [`Grid::take_triangles`] to reuse it).
    pub fn rebuild_from_vec(&mut self, triangles: Vec<Triangle>, settings: &GridSettings) {
        let par = triangles.len() >= settings.parallel_threshold;
        self.settings = *settings;
        self.triangles = triangles;
        let (bounds, finite) = soup_bounds(&self.triangles, par);
        self.bounds = bounds;
        self.space = resolution(&bounds, finite, settings);
        let cells = self.space.cells();
        if cells == 0 {
            self.cell_start.clear();
            self.refs.clear();
            self.macros.rebuild(&self.space, &self.cell_start);
            return;
        }
        let parts = if par {
            rayon::current_num_threads().max(1)
        } else {
            1
        };
        self.count(parts, par);
        let total = self.prefix_sum(parts, par);
        self.fill_refs(total as usize, parts);
        self.macros.rebuild(&self.space, &self.cell_start);
    }

    /// Gives the soup back (leaving the grid empty of triangles: rebuild it before tracing).
    pub fn take_triangles(&mut self) -> Vec<Triangle> {
        self.space = GridSpace::default();
        self.cell_start.clear();
        self.refs.clear();
        self.macros.rebuild(&self.space, &self.cell_start);
        std::mem::take(&mut self.triangles)
    }

    /// Pass 1, over the soup in `parts` contiguous parts (one task each): per triangle its
    /// cell (or [`NO_CELL`] for one in several cells or none), the (triangle, cell) pairs of
    /// the others, and per part and cell the number of references.
    fn count(&mut self, parts: usize, par: bool) {
        let cells = self.space.cells();
        let n = self.triangles.len();
        let per = n.div_ceil(parts).max(1);
        let parts = n.div_ceil(per).max(1);
        self.counts.clear();
        self.counts.resize(parts * cells, 0);
        self.tri_cell.resize(n, NO_CELL);
        self.pairs.resize_with(parts, Vec::new);
        let space = &self.space;
        let tris = &self.triangles;
        // PERF: the pairs are written by index with the length in a register, into the
        // buffer as long as the last frame left it (grown when full): `Vec::push` kept its
        // length in memory, a store-to-load chain through every pushed pair (measured in
        // b8b8026).
        let part = |(k, ((cnt, tc), pairs)): CountJob<'_>| {
            let mut used = 0usize;
            let base = k * per;
            for (j, slot) in tc.iter_mut().enumerate() {
                let i = base + j;
                *slot = classify(space, &tris[i], |c| {
                    cnt[c] += 1;
                    if used + 2 > pairs.len() {
                        pairs.resize(2 * used + 4096, 0);
                    }
                    pairs[used] = i as u32;
                    pairs[used + 1] = c as u32;
                    used += 2;
                });
                if *slot != NO_CELL {
                    cnt[*slot as usize] += 1;
                }
            }
            pairs.truncate(used);
        };
        let counts = self.counts.chunks_mut(cells);
        let tc = self.tri_cell.chunks_mut(per);
        if par {
            counts
                .zip(tc)
                .zip(self.pairs.iter_mut())
                .enumerate()
                .collect::<Vec<_>>()
                .into_par_iter()
                .for_each(part);
        } else {
            counts
                .zip(tc)
                .zip(self.pairs.iter_mut())
                .enumerate()
                .for_each(part);
        }
    }

    /// Pass 2: `cell_start` from the counts, and each part's counts turned into its fill
    /// cursors (where its references of each cell start). Returns the number of references.
    fn prefix_sum(&mut self, parts: usize, par: bool) -> u32 {
        let cells = self.space.cells();
        let parts = parts.min(self.counts.len() / cells);
        self.cell_start.resize(cells + 1, 0);
        // Per block of cells: the part slices of that block.
        let mut per_part: Vec<_> = self
            .counts
            .chunks_mut(cells)
            .map(|c| c.chunks_mut(SCAN_BLOCK))
            .collect();
        let mut blocks: Vec<(&mut [u32], Vec<&mut [u32]>)> = self.cell_start[..cells]
            .chunks_mut(SCAN_BLOCK)
            .map(|starts| {
                let cs = per_part
                    .iter_mut()
                    .take(parts)
                    .map(|it| it.next().expect("one block per part"))
                    .collect();
                (starts, cs)
            })
            .collect();
        let sum = |b: &(&mut [u32], Vec<&mut [u32]>)| -> u32 {
            b.1.iter().map(|c| c.iter().sum::<u32>()).sum()
        };
        let block_sums: Vec<u32> = if par {
            blocks.par_iter().map(sum).collect()
        } else {
            blocks.iter().map(sum).collect()
        };
        let mut offsets = Vec::with_capacity(block_sums.len());
        let mut run = 0u32;
        for s in &block_sums {
            offsets.push(run);
            run = run
                .checked_add(*s)
                .expect("fewer than 2^32 cell references");
        }
        let scan = |(at, (starts, cs)): (u32, (&mut [u32], Vec<&mut [u32]>))| {
            let mut at = at;
            let mut cs = cs;
            for (c, s) in starts.iter_mut().enumerate() {
                *s = at;
                for part in cs.iter_mut() {
                    let n = part[c];
                    part[c] = at;
                    at += n;
                }
            }
        };
        if par {
            offsets
                .into_par_iter()
                .zip(blocks.into_par_iter())
                .for_each(scan);
        } else {
            offsets.into_iter().zip(blocks.drain(..)).for_each(scan);
        }
        self.cell_start[cells] = run;
        run
    }

    /// Pass 3: every part writes its references at its own cursors (no atomic
    /// read-modify-write: the parts' slots are disjoint by construction).
    fn fill_refs(&mut self, total: usize, parts: usize) {
        let cells = self.space.cells();
        let n = self.triangles.len();
        let per = n.div_ceil(parts).max(1);
        // The previous frame's buffer, reinterpreted in place (the element types have one
        // layout, so these collects reuse the allocation); relaxed stores are plain stores.
        let mut fill: Vec<AtomicU32> = std::mem::take(&mut self.refs)
            .into_iter()
            .map(AtomicU32::new)
            .collect();
        fill.truncate(total);
        fill.resize_with(total, || AtomicU32::new(0));
        let out = &fill;
        let part = |(k, ((cur, tc), pairs)): FillJob<'_>| {
            let base = k * per;
            for (j, &c) in tc.iter().enumerate() {
                if c != NO_CELL {
                    let slot = &mut cur[c as usize];
                    out[*slot as usize].store((base + j) as u32, Relaxed);
                    *slot += 1;
                }
            }
            for pair in pairs.chunks_exact(2) {
                let slot = &mut cur[pair[1] as usize];
                out[*slot as usize].store(pair[0] | MULTI, Relaxed);
                *slot += 1;
            }
        };
        let jobs: Vec<_> = self
            .counts
            .chunks_mut(cells)
            .zip(self.tri_cell.chunks(per))
            .zip(self.pairs.iter())
            .enumerate()
            .collect();
        if jobs.len() > 1 {
            jobs.into_par_iter().for_each(part);
        } else {
            jobs.into_iter().for_each(part);
        }
        self.refs = fill.into_iter().map(AtomicU32::into_inner).collect();
    }
}

/// A part of the counting pass: its index, counts, triangles' cells and pairs.
type CountJob<'a> = (usize, ((&'a mut [u32], &'a mut [u32]), &'a mut Vec<u32>));

/// A part of the fill pass: its index, cursors, triangles' cells and pairs.
type FillJob<'a> = (usize, ((&'a mut [u32], &'a [u32]), &'a Vec<u32>));

/// A triangle's cell in `Grid::tri_cell` when it has none or several.
pub(crate) const NO_CELL: u32 = u32::MAX;

/// True when every corner is finite (the others never hit and stay out of the grid).
#[inline(always)]
pub(crate) fn is_finite(t: &Triangle) -> bool {
    t.iter().all(|p| p.is_finite())
}

/// The bounds of the finite triangles and how many there are.
fn soup_bounds(tris: &[Triangle], par: bool) -> (Aabb, usize) {
    let join = |a: (Aabb, usize), b: (Aabb, usize)| (a.0.union(b.0), a.1 + b.1);
    if par {
        tris.par_chunks(BOUNDS_BLOCK)
            .map(block_bounds)
            .reduce(|| (Aabb::EMPTY, 0), join)
    } else {
        tris.chunks(BOUNDS_BLOCK)
            .map(block_bounds)
            .fold((Aabb::EMPTY, 0), join)
    }
}

/// Triangles per block of [`soup_bounds`].
const BOUNDS_BLOCK: usize = 4096;

/// The bounds of a block of triangles: four at a time as three 12-float rows (each row
/// holds four points' x, y, z in a fixed lane pattern, so the minimum over rows is
/// lane-wise), the block redone triangle by triangle when it holds a non-finite corner.
fn block_bounds(tris: &[Triangle]) -> (Aabb, usize) {
    let quads = tris.len() / 4;
    let flat: &[f32] = bytemuck::cast_slice(&tris[..quads * 4]);
    let mut lo = [f32::INFINITY; 12];
    let mut hi = [f32::NEG_INFINITY; 12];
    // `x * 0` is 0 for finite x and NaN otherwise, so `bad` stays 0 exactly when every
    // coordinate is finite.
    let mut bad = [0.0f32; 12];
    for row in flat.chunks_exact(12) {
        {
            for l in 0..12 {
                lo[l] = lo[l].min(row[l]);
                hi[l] = hi[l].max(row[l]);
                bad[l] += row[l] * 0.0;
            }
        }
    }
    let rest = &tris[quads * 4..];
    if bad.iter().any(|b| *b != 0.0) || rest.iter().any(|t| !is_finite(t)) {
        return tris.iter().fold((Aabb::EMPTY, 0), |(b, n), t| {
            if is_finite(t) {
                (b.union(Aabb::from_points(*t)), n + 1)
            } else {
                (b, n)
            }
        });
    }
    let mut b = Aabb::EMPTY;
    for p in 0..4 {
        let q = Vec3::new(lo[3 * p], lo[3 * p + 1], lo[3 * p + 2]);
        let r = Vec3::new(hi[3 * p], hi[3 * p + 1], hi[3 * p + 2]);
        b = b.union(Aabb::new(q, r));
    }
    for t in rest {
        b = b.union(Aabb::from_points(*t));
    }
    (b, tris.len())
}

/// The resolution of the density heuristic: about `density * n` cells, as cubic as the
/// bounds allow; an axis of (near) zero extent gets one cell. The grid's box is `bounds`
/// padded a little on every side, so that triangles on the boundary lie inside it.
pub(crate) fn resolution(bounds: &Aabb, n: usize, settings: &GridSettings) -> GridSpace {
    if n == 0 || bounds.is_empty() {
        return GridSpace::default();
    }
    let e = bounds.extent();
    let big = bounds.min.abs().max(bounds.max.abs()).max_element();
    let flat_below = 1e-6 * e.max_element().max(1e-30);
    let pad = Vec3::splat(1e-5 * e.max_element() + 1e-6 * big + 1e-30);
    let min = bounds.min - pad;
    let size = e + 2.0 * pad;
    let target = (f64::from(settings.density.max(1e-6)) * n as f64)
        .clamp(1.0, settings.max_cells.max(1) as f64);
    let live: Vec<usize> = (0..3).filter(|&a| e[a] > flat_below).collect();
    let mut res = UVec3::ONE;
    if !live.is_empty() {
        let product: f64 = live.iter().map(|&a| f64::from(size[a])).product();
        let mut h = (product / target).powf(1.0 / live.len() as f64);
        loop {
            for &a in &live {
                res[a] = (f64::from(size[a]) / h).round().clamp(1.0, 65_536.0) as u32;
            }
            let cells = res.x as f64 * res.y as f64 * res.z as f64;
            if cells <= settings.max_cells.max(1) as f64 {
                break;
            }
            h *= 1.05;
        }
    }
    let cell = size / res.as_vec3();
    GridSpace {
        min,
        cell,
        inv_cell: cell.recip(),
        res,
    }
}

/// Calls `f(cell, multi)` for every cell `tri` overlaps (its box padded by [`CELL_PAD`]);
/// `multi` is true when its bounding box spans more than one cell. Non-finite triangles
/// touch no cell. The cells of the build, in the same order.
#[cfg(test)]
pub(crate) fn for_each_cell(space: &GridSpace, tri: &Triangle, mut f: impl FnMut(usize, bool)) {
    let one = classify(space, tri, |c| f(c, true));
    if one != NO_CELL {
        f(one as usize, false);
    }
}

/// The one cell of a triangle whose padded box lies in one cell; otherwise [`NO_CELL`],
/// after calling `f(cell)` for every cell of its box that its overlap test accepts.
/// Non-finite triangles touch no cell.
#[inline(always)]
pub(crate) fn classify(space: &GridSpace, tri: &Triangle, mut f: impl FnMut(usize)) -> u32 {
    // PERF: in `Vec3A` lanes (one SSE operation per step; `Vec3`'s three scalars cost a
    // shuffle per load), the same IEEE operations per lane as `GridSpace::to_grid`
    // (measured in b8b8026).
    let v = tri.map(Vec3A::from);
    if !v.iter().all(|p| p.is_finite()) {
        return NO_CELL;
    }
    let (min, inv) = (Vec3A::from(space.min), Vec3A::from(space.inv_cell));
    let g = v.map(|p| (p - min) * inv);
    let lo_p = g[0].min(g[1]).min(g[2]) - CELL_PAD;
    let hi_p = g[0].max(g[1]).max(g[2]) + CELL_PAD;
    // PERF: clamped to be non-negative first, truncation is floor (`floorf` is a libm call
    // on baseline x86-64; measured in e353a89).
    let top = Vec3A::from(space.res.as_vec3() - 1.0);
    let lo = lo_p.clamp(Vec3A::ZERO, top).as_uvec3();
    let hi = hi_p.clamp(Vec3A::ZERO, top).as_uvec3();
    if lo == hi {
        return space.index(lo.x, lo.y, lo.z) as u32;
    }
    // A box one cell across on two axes: the (connected) triangle spans the third axis's
    // cells of its box, so it meets every one of them.
    let wide = (hi - lo).cmpgt(UVec3::ZERO);
    let span = hi - lo + 1;
    if u32::from(wide.x) + u32::from(wide.y) + u32::from(wide.z) == 1
        || span.x * span.y * span.z <= SAT_MIN_CELLS
    {
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    f(space.index(x, y, z));
                }
            }
        }
        return NO_CELL;
    }
    // PERF: the axes and the triangle's projections once per triangle, a dot product per
    // axis and cell, not the centred test per cell (measured in e353a89).
    let sat = TriSat::new(&g.map(Vec3::from), Vec3::splat(0.5 + CELL_PAD));
    for z in lo.z..=hi.z {
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let c = Vec3::new(x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5);
                // The box normals hold by construction of the range.
                if sat.overlaps(c) {
                    f(space.index(x, y, z));
                }
            }
        }
    }
    NO_CELL
}
