//! The grid itself: its cells in CSR form, its mapping from world space to canonical grid
//! space (a cell is the unit cube), and the checks tests call.

use glam::{UVec3, Vec3};
use kinetrace_engine::{Aabb, Triangle};

/// The bit of a reference that marks a triangle listed in more than one cell: only those go
/// through the mailbox.
pub(crate) const MULTI: u32 = 1 << 31;

/// A uniform grid over a world-space triangle soup, rebuilt every frame.
///
/// # Memory layout
///
/// Compressed sparse rows: the triangles of cell `c` (linear index `x + rx * (y + ry * z)`)
/// are `refs[cell_start[c]..cell_start[c + 1]]`, each a triangle index (bit 31 set when the
/// triangle lies in more than one cell, see [`Grid::cell`]). The soup is copied
/// (`Hit::prim` indexes it). No allocation per cell; [`Grid::rebuild`] reuses every buffer.
#[derive(Debug, Default)]
pub struct Grid {
    pub(crate) triangles: Vec<Triangle>,
    pub(crate) cell_start: Vec<u32>,
    pub(crate) refs: Vec<u32>,
    /// Build scratch (kept for the next rebuild): per part of the soup and cell, the
    /// references, then that part's fill cursors (`parts * cells`).
    pub(crate) counts: Vec<u32>,
    /// Build scratch: per triangle its one cell, or `build::NO_CELL`.
    pub(crate) tri_cell: Vec<u32>,
    /// Build scratch: per part, the (triangle, cell) pairs of its triangles listed in
    /// several cells, flattened.
    pub(crate) pairs: Vec<Vec<u32>>,
    pub(crate) space: GridSpace,
    /// Which blocks of cells hold a triangle, for the single-ray walk.
    pub(crate) macros: crate::macrocell::Macrocells,
    /// The bounds of the finite triangles (unpadded).
    pub(crate) bounds: Aabb,
    pub(crate) settings: crate::GridSettings,
}

/// The map from world space to canonical grid space, where cell `(x, y, z)` is the unit cube
/// at `(x, y, z)`: `p_grid = (p - min) * inv_cell`. `t` along a ray means the same in both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSpace {
    /// World-space corner of cell `(0, 0, 0)` (the padded bounds' minimum).
    pub min: Vec3,
    /// World-space size of a cell.
    pub cell: Vec3,
    /// `1 / cell`.
    pub inv_cell: Vec3,
    /// Cells per axis (each at least 1; 0 for an empty grid).
    pub res: UVec3,
}

impl Default for GridSpace {
    fn default() -> Self {
        Self {
            min: Vec3::ZERO,
            cell: Vec3::ONE,
            inv_cell: Vec3::ONE,
            res: UVec3::ZERO,
        }
    }
}

impl GridSpace {
    /// Cells in all.
    #[inline]
    pub fn cells(&self) -> usize {
        self.res.x as usize * self.res.y as usize * self.res.z as usize
    }

    /// Linear index of cell `(x, y, z)`.
    #[inline(always)]
    pub fn index(&self, x: u32, y: u32, z: u32) -> usize {
        x as usize + self.res.x as usize * (y as usize + self.res.y as usize * z as usize)
    }

    /// `p` in grid space.
    #[inline(always)]
    pub fn to_grid(&self, p: Vec3) -> Vec3 {
        (p - self.min) * self.inv_cell
    }

    /// The world-space box of cell `(x, y, z)`.
    pub fn cell_box(&self, c: UVec3) -> Aabb {
        let lo = self.min + c.as_vec3() * self.cell;
        Aabb::new(lo, lo + self.cell)
    }
}

impl Grid {
    /// The world-space to grid-space map and the resolution.
    pub fn space(&self) -> &GridSpace {
        &self.space
    }

    /// The triangles, as given to the build (`Hit::prim` indexes them).
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// The settings the grid was built with (traversal reads `mailbox` and `frustum_cull`).
    pub fn settings(&self) -> &crate::GridSettings {
        &self.settings
    }

    /// Switches mailboxing and frustum culling without rebuilding (to count what they save).
    pub fn set_traversal(&mut self, mailbox: bool, frustum_cull: bool) {
        self.settings.mailbox = mailbox;
        self.settings.frustum_cull = frustum_cull;
    }

    /// The CSR offsets: `cells + 1` entries (empty for an empty grid).
    pub fn cell_start(&self) -> &[u32] {
        &self.cell_start
    }

    /// The references of every cell, in cell order (bit 31: the triangle lies in more than
    /// one cell).
    pub fn refs(&self) -> &[u32] {
        &self.refs
    }

    /// The references of cell `index` (bit 31 marks triangles listed in several cells; mask
    /// it off with `r & 0x7fff_ffff` for the triangle index).
    #[inline(always)]
    pub fn cell(&self, index: usize) -> &[u32] {
        let (a, b) = (self.cell_start[index], self.cell_start[index + 1]);
        &self.refs[a as usize..b as usize]
    }

    /// Checks the CSR invariants: monotone offsets ending at `refs.len()`, every reference a
    /// triangle of the soup, no triangle twice in a cell, and the multi-cell bit set on
    /// every reference of a triangle listed in several cells.
    pub fn validate(&self) -> Result<(), kinetrace_engine::ValidationError> {
        let err = |s: String| Err(kinetrace_engine::ValidationError::new("grid", s));
        let cells = self.space.cells();
        if self.cell_start.len() != if cells == 0 { 0 } else { cells + 1 } {
            return err(format!(
                "{} offsets for {cells} cells",
                self.cell_start.len()
            ));
        }
        if cells == 0 {
            return if self.refs.is_empty() {
                Ok(())
            } else {
                err("refs without cells".into())
            };
        }
        if self.cell_start[0] != 0 || *self.cell_start.last().unwrap() as usize != self.refs.len() {
            return err("offsets do not span refs".into());
        }
        let mut seen = vec![0u32; self.triangles.len()];
        let mut multi = vec![false; self.triangles.len()];
        for c in 0..cells {
            if self.cell_start[c] > self.cell_start[c + 1] {
                return err(format!("offsets decrease at cell {c}"));
            }
            let mut cell: Vec<u32> = self.cell(c).iter().map(|r| r & !MULTI).collect();
            for &r in self.cell(c) {
                let p = (r & !MULTI) as usize;
                if p >= self.triangles.len() {
                    return err(format!(
                        "cell {c} lists triangle {p} of {}",
                        self.triangles.len()
                    ));
                }
                seen[p] += 1;
                multi[p] |= r & MULTI != 0;
            }
            cell.sort_unstable();
            if cell.windows(2).any(|w| w[0] == w[1]) {
                return err(format!("cell {c} lists a triangle twice"));
            }
        }
        for (p, (&n, &m)) in seen.iter().zip(&multi).enumerate() {
            if n > 1 && !m {
                return err(format!(
                    "triangle {p} in {n} cells without the multi-cell bit"
                ));
            }
        }
        Ok(())
    }
}
