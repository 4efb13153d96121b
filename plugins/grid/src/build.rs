//! The per-frame build: bounds, resolution, then count, prefix sum and fill (Ize, Wald,
//! Robertson and Parker 2006, "An evaluation of parallel grid construction for ray tracing
//! dynamic scenes"), each pass parallel over triangles with atomic per-cell counters, so no
//! cell owns an allocation. A triangle is listed in the cells its triangle–box overlap test
//! accepts (Akenine-Möller 2001), not in every cell of its bounding box; one whose box lies in
//! one cell skips the test.

use std::sync::atomic::{AtomicU32, Ordering::Relaxed};

use glam::{UVec3, Vec3};
use kinetrace_engine::{Aabb, Triangle};
use rayon::prelude::*;

use crate::GridSettings;
use crate::grid::{Grid, GridSpace, MULTI};
use crate::overlap::TriSat;

/// Margin, in cells, by which cell boxes grow for the overlap test and bounding boxes for
/// the cell range: it covers the rounding of the world-to-grid map and of the traversals'
/// cell crossings, so that a hit point always lies in a cell that lists its triangle.
pub(crate) const CELL_PAD: f32 = 2e-3;

/// Cells per block of the parallel prefix sum.
const SCAN_BLOCK: usize = 1 << 15;

/// Triangles per rayon task.
const TRI_BLOCK: usize = 1024;

impl Grid {
    /// Builds a grid over `triangles` (world space; `Hit::prim` indexes them). Triangles
    /// with a non-finite corner are left out (no ray hits them).
    ///
    /// # Performance
    ///
    /// Parallel (rayon) from [`GridSettings::parallel_threshold`] triangles; a few passes
    /// over the soup and the cells, no allocation per cell.
    pub fn build(triangles: &[Triangle], settings: &GridSettings) -> Self {
        let mut g = Self::default();
        g.rebuild(triangles, settings);
        g
    }

    /// Rebuilds this grid over `triangles`, reusing its buffers (the per-frame path: after
    /// the first frames it allocates only when the scene grows).
    pub fn rebuild(&mut self, triangles: &[Triangle], settings: &GridSettings) {
        let par = triangles.len() >= settings.parallel_threshold;
        self.settings = *settings;
        self.triangles.clear();
        if par {
            self.triangles.par_extend(triangles.par_iter().copied());
        } else {
            self.triangles.extend_from_slice(triangles);
        }
        let (bounds, finite) = soup_bounds(triangles, par);
        self.bounds = bounds;
        self.space = resolution(&bounds, finite, settings);
        let cells = self.space.cells();
        if cells == 0 {
            self.cell_start.clear();
            self.refs.clear();
            return;
        }
        self.count(par);
        let total = self.prefix_sum(par);
        self.fill_refs(total as usize, par);
    }

    /// Pass 1: per cell, the triangles that overlap it.
    fn count(&mut self, par: bool) {
        let cells = self.space.cells();
        if self.counters.len() < cells {
            self.counters.resize_with(cells, || AtomicU32::new(0));
        }
        let counters = &self.counters[..cells];
        if par {
            counters
                .par_iter()
                .with_min_len(SCAN_BLOCK)
                .for_each(|c| c.store(0, Relaxed));
        } else {
            counters.iter().for_each(|c| c.store(0, Relaxed));
        }
        let space = &self.space;
        let tris = &self.triangles;
        for_each_tri(tris.len(), par, |i| {
            for_each_cell(space, &tris[i], |c, _| {
                counters[c].fetch_add(1, Relaxed);
            });
        });
    }

    /// Pass 2: `cell_start` from the counts, and the counters turned into fill cursors (each
    /// cell's start). Returns the number of references.
    fn prefix_sum(&mut self, par: bool) -> u32 {
        let cells = self.space.cells();
        let counters = &self.counters[..cells];
        self.cell_start.resize(cells + 1, 0);
        let block_sums: Vec<u32> = if par {
            counters
                .par_chunks(SCAN_BLOCK)
                .map(|b| b.iter().map(|c| c.load(Relaxed)).sum())
                .collect()
        } else {
            counters
                .chunks(SCAN_BLOCK)
                .map(|b| b.iter().map(|c| c.load(Relaxed)).sum())
                .collect()
        };
        let mut offsets = Vec::with_capacity(block_sums.len());
        let mut run = 0u32;
        for s in &block_sums {
            offsets.push(run);
            run = run
                .checked_add(*s)
                .expect("fewer than 2^32 cell references");
        }
        let scan = |(block, (starts, cs)): (usize, (&mut [u32], &[AtomicU32]))| {
            let mut at = offsets[block];
            for (s, c) in starts.iter_mut().zip(cs) {
                *s = at;
                at += c.swap(at, Relaxed);
            }
        };
        let starts = &mut self.cell_start[..cells];
        if par {
            starts
                .par_chunks_mut(SCAN_BLOCK)
                .zip(counters.par_chunks(SCAN_BLOCK))
                .enumerate()
                .for_each(scan);
        } else {
            starts
                .chunks_mut(SCAN_BLOCK)
                .zip(counters.chunks(SCAN_BLOCK))
                .enumerate()
                .for_each(scan);
        }
        self.cell_start[cells] = run;
        run
    }

    /// Pass 3: every triangle written into its cells, at slots claimed from the cursors.
    fn fill_refs(&mut self, total: usize, par: bool) {
        // The previous frame's buffer, reinterpreted in place (the element types have one
        // layout, so these collects reuse the allocation).
        let mut fill: Vec<AtomicU32> = std::mem::take(&mut self.refs)
            .into_iter()
            .map(AtomicU32::new)
            .collect();
        fill.truncate(total);
        fill.resize_with(total, || AtomicU32::new(0));
        let space = &self.space;
        let tris = &self.triangles;
        let cursors = &self.counters[..space.cells()];
        let out = &fill;
        for_each_tri(tris.len(), par, |i| {
            for_each_cell(space, &tris[i], |c, multi| {
                let slot = cursors[c].fetch_add(1, Relaxed);
                out[slot as usize].store(i as u32 | if multi { MULTI } else { 0 }, Relaxed);
            });
        });
        self.refs = fill.into_iter().map(AtomicU32::into_inner).collect();
    }
}

/// Runs `f(i)` for `i in 0..n`, in parallel blocks when `par`.
fn for_each_tri(n: usize, par: bool, f: impl Fn(usize) + Sync + Send) {
    if par {
        (0..n).into_par_iter().with_min_len(TRI_BLOCK).for_each(f);
    } else {
        (0..n).for_each(f);
    }
}

/// True when every corner is finite (the others never hit and stay out of the grid).
#[inline(always)]
pub(crate) fn is_finite(t: &Triangle) -> bool {
    t.iter().all(|p| p.is_finite())
}

/// The bounds of the finite triangles and how many there are.
fn soup_bounds(tris: &[Triangle], par: bool) -> (Aabb, usize) {
    let one = |t: &Triangle| {
        if is_finite(t) {
            (Aabb::from_points(*t), 1usize)
        } else {
            (Aabb::EMPTY, 0)
        }
    };
    let join = |a: (Aabb, usize), b: (Aabb, usize)| (a.0.union(b.0), a.1 + b.1);
    if par {
        tris.par_iter()
            .with_min_len(TRI_BLOCK)
            .map(one)
            .reduce(|| (Aabb::EMPTY, 0), join)
    } else {
        tris.iter().map(one).fold((Aabb::EMPTY, 0), join)
    }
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
/// touch no cell. The same cells, in the same order, every time: count and fill agree.
#[inline(always)]
pub(crate) fn for_each_cell(space: &GridSpace, tri: &Triangle, mut f: impl FnMut(usize, bool)) {
    if !is_finite(tri) {
        return;
    }
    let g = tri.map(|p| space.to_grid(p));
    let lo_p = g[0].min(g[1]).min(g[2]) - CELL_PAD;
    let hi_p = g[0].max(g[1]).max(g[2]) + CELL_PAD;
    // PERF: clamped to be non-negative first, truncation is floor (`floorf` is a libm call
    // on baseline x86-64, 8 % of the build).
    let top = space.res.as_vec3() - 1.0;
    let lo = lo_p.clamp(Vec3::ZERO, top).as_uvec3();
    let hi = hi_p.clamp(Vec3::ZERO, top).as_uvec3();
    if lo == hi {
        f(space.index(lo.x, lo.y, lo.z), false);
        return;
    }
    // A box one cell across on two axes: the (connected) triangle spans the third axis's
    // cells of its box, so it meets every one of them.
    let wide = (hi - lo).cmpgt(UVec3::ZERO);
    if u32::from(wide.x) + u32::from(wide.y) + u32::from(wide.z) == 1 {
        for z in lo.z..=hi.z {
            for y in lo.y..=hi.y {
                for x in lo.x..=hi.x {
                    f(space.index(x, y, z), true);
                }
            }
        }
        return;
    }
    // PERF: the axes and the triangle's projections once per triangle, a dot product per
    // axis and cell (the centred test cost 40 % more build time on bunny).
    let sat = TriSat::new(&g, Vec3::splat(0.5 + CELL_PAD));
    for z in lo.z..=hi.z {
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let c = Vec3::new(x as f32 + 0.5, y as f32 + 0.5, z as f32 + 0.5);
                // The box normals hold by construction of the range.
                if sat.overlaps(c) {
                    f(space.index(x, y, z), true);
                }
            }
        }
    }
}
