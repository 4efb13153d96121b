//! Macrocells: one occupancy bit per block of `M x M x M` cells (`M = 1 << shift`), so that
//! the single-ray walk ([`crate::dda`]) crosses a block with no triangle in one step instead
//! of cell by cell (the macrocells of Parker et al. 1998, "Interactive ray tracing for
//! isosurface rendering").
//! The protocol scenes leave most of the cells empty.
//!
//! The skip is exact: it moves the walk's cell and next-boundary distances to where the
//! cell-by-cell walk would be on leaving the block, recomputing each distance from its
//! boundary as the walk does, so the cells visited after it are the walk's own. A block
//! crossed counts as one cell visited in `TraversalStats::nodes_visited`.
//!
//! PERF: single rays visit fewer cells for the same triangle tests and hits, and trace
//! faster on bunny, explode and marbles (measured in c50db55).

use glam::{IVec3, UVec3};
use rayon::prelude::*;

use crate::grid::GridSpace;

/// Cells per block edge, as a shift: 4 x 4 x 4 cells a block.
pub(crate) const SHIFT: u32 = 2;

/// Grids of at least this many cells mark their blocks in parallel.
const PARALLEL_CELLS: usize = 1 << 18;

/// Which blocks of cells hold a triangle.
#[derive(Clone, Debug, Default)]
pub(crate) struct Macrocells {
    /// Blocks per axis (`ceil(res / M)`).
    res: UVec3,
    /// One bit per block, x fastest.
    occupied: Vec<u64>,
}

impl Macrocells {
    /// The blocks of `space` whose cells `cell_start` (the grid's CSR offsets) lists a
    /// triangle in (none when `space` has no cells), into this one's buffer.
    pub fn rebuild(&mut self, space: &GridSpace, cell_start: &[u32]) {
        self.occupied.clear();
        if space.cells() == 0 {
            self.res = UVec3::ZERO;
            return;
        }
        let r = space.res;
        self.res = (r + (1 << SHIFT) - 1) >> SHIFT;
        let blocks = self.res.x as usize * self.res.y as usize * self.res.z as usize;
        self.occupied.resize(blocks.div_ceil(64), 0);
        // PERF: one slab of blocks (`M` planes of cells) per task, each naming its occupied
        // blocks, the bits set after (measured in b8b8026).
        let (row, plane) = (r.x as usize, r.x as usize * r.y as usize);
        let slab_blocks = self.res.x as usize * self.res.y as usize;
        let slab = |bz: u32| -> Vec<u32> {
            let mut seen = vec![false; slab_blocks];
            let z0 = bz << SHIFT;
            for z in z0..(z0 + (1 << SHIFT)).min(r.z) {
                for y in 0..r.y {
                    let first = z as usize * plane + y as usize * row;
                    let by = (y >> SHIFT) as usize * self.res.x as usize;
                    let starts = &cell_start[first..=first + row];
                    for (x, w) in starts.windows(2).enumerate() {
                        if w[1] > w[0] {
                            seen[by + (x >> SHIFT)] = true;
                        }
                    }
                }
            }
            let base = bz as usize * slab_blocks;
            let hit = seen.iter().enumerate().filter(|s| *s.1);
            hit.map(|(b, _)| (base + b) as u32).collect()
        };
        let found: Vec<Vec<u32>> = if space.cells() >= PARALLEL_CELLS {
            (0..self.res.z).into_par_iter().map(slab).collect()
        } else {
            (0..self.res.z).map(slab).collect()
        };
        for b in found.iter().flatten() {
            self.occupied[*b as usize / 64] |= 1 << (b % 64);
        }
    }

    /// The index of the block holding cell `cell` (in range).
    #[inline(always)]
    fn block(&self, cell: IVec3) -> usize {
        let b = cell.as_uvec3() >> SHIFT;
        b.x as usize + self.res.x as usize * (b.y as usize + self.res.y as usize * b.z as usize)
    }

    /// Whether the block of cell `cell` (in range) holds no triangle.
    #[inline(always)]
    pub fn empty(&self, cell: IVec3) -> bool {
        let b = self.block(cell);
        self.occupied[b / 64] & (1 << (b % 64)) == 0
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.occupied.len() * size_of::<u64>()
    }
}

/// The cell one past the block of `cell` along an axis the walk steps by `step` (±1), which
/// is where the ray leaves the block on that axis.
#[inline(always)]
pub(crate) fn past_block(cell: i32, step: i32) -> i32 {
    let first = (cell >> SHIFT) << SHIFT;
    if step > 0 {
        first + (1 << SHIFT)
    } else {
        first - 1
    }
}
