//! Single rays: the 3D digital differential analyser of Amanatides and Woo 1987 ("A fast
//! voxel traversal algorithm for ray tracing"), in canonical grid space, visiting the cells
//! a ray pierces in order. A triangle listed in several cells is tested once (the mailbox);
//! the closest hit over the cells so far is kept, and the walk stops at the first cell that
//! contains it (no later cell can hold a closer one). With macrocells on, a block of cells
//! that holds no triangle is crossed in one step ([`crate::macrocell`]).

use glam::{IVec3, Vec3};
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace_engine::{Hit, Ray, TraversalStats};

use crate::build::CELL_PAD;
use crate::grid::{Grid, MULTI};
use crate::macrocell::past_block;
use crate::mailbox::Mailbox;

/// The `t` interval of `origin + t dir` (grid space) inside the grid's box, padded by
/// [`CELL_PAD`], clipped to `[tnear, tfar]`; `None` when empty. Axes with a zero direction
/// component are inside or outside for every `t`.
#[inline(always)]
pub(crate) fn clip(oc: Vec3, dc: Vec3, res: Vec3, tnear: f32, tfar: f32) -> Option<(f32, f32)> {
    let mut t0 = tnear;
    let mut t1 = tfar;
    for a in 0..3 {
        let (lo, hi) = (-CELL_PAD, res[a] + CELL_PAD);
        if dc[a] == 0.0 {
            if !(oc[a] >= lo && oc[a] <= hi) {
                return None;
            }
            continue;
        }
        let inv = 1.0 / dc[a];
        let ta = (lo - oc[a]) * inv;
        let tb = (hi - oc[a]) * inv;
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1).then_some((t0, t1))
}

/// Traces `ray` through `grid`: the closest hit, or (`ANY`) the first hit found. `mb` is the
/// reset mailbox, `None` when mailboxing is off.
#[inline(always)]
pub(crate) fn walk<const ANY: bool>(
    grid: &Grid,
    ray: &Ray,
    mut mb: Option<&mut Mailbox>,
    stats: &mut TraversalStats,
) -> Option<Hit> {
    stats.rays += 1;
    let s = &grid.space;
    if s.cells() == 0 || !ray.origin.is_finite() || !ray.dir.is_finite() || ray.dir == Vec3::ZERO {
        return None;
    }
    // The ray in grid space, clipped to the grid's box, and the first cell it meets there.
    let oc = s.to_grid(ray.origin);
    let dc = ray.dir * s.inv_cell;
    let res = s.res.as_vec3();
    let (tstart, tend) = clip(oc, dc, res, ray.tnear, ray.tfar)?;
    let p = oc + tstart * dc;
    let top = s.res.as_ivec3() - 1;
    // Clamped to be non-negative first, truncation is floor.
    let mut cell = p.clamp(Vec3::ZERO, top.as_vec3()).as_ivec3();
    let stride = [
        1i64,
        i64::from(s.res.x),
        i64::from(s.res.x) * i64::from(s.res.y),
    ];
    let mut idx = s.index(cell.x as u32, cell.y as u32, cell.z as u32) as i64;
    let mut step = [0i32; 3];
    let mut inv = [0.0f32; 3];
    let mut tnext = [f32::INFINITY; 3];
    // Per axis the ray moves along: its cell step, `1 / direction` and where it leaves the
    // cell.
    for a in 0..3 {
        if dc[a] != 0.0 {
            inv[a] = 1.0 / dc[a];
            step[a] = if dc[a] > 0.0 { 1 } else { -1 };
            let boundary = cell[a] + i32::from(dc[a] > 0.0);
            tnext[a] = crossing(boundary, oc[a], inv[a]);
        }
    }
    let mut wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
    let mut best = None;
    let mut visited = 0u64;
    let mut tests = 0u64;
    let macros = grid.settings.macrocells.then_some(&grid.macros);
    loop {
        visited += 1;
        if let Some(m) = macros
            && m.empty(cell)
        {
            // Leave the empty block: on the axis whose block boundary comes first (ties to
            // the lowest axis, as the cell walk picks), the others moved to the cell the
            // ray is in there, their distances recomputed from their boundaries as the cell
            // walk recomputes them.
            let mut past = [0i32; 3];
            let mut tb = [f32::INFINITY; 3];
            for a in 0..3 {
                if step[a] != 0 {
                    // A block at the grid's far side may reach past its last cell: the ray
                    // leaves the grid there first.
                    past[a] = past_block(cell[a], step[a]).min(top[a] + 1);
                    let boundary = past[a] + i32::from(step[a] < 0);
                    tb[a] = crossing(boundary, oc[a], inv[a]);
                }
            }
            let a = if tb[0] <= tb[1] && tb[0] <= tb[2] {
                0
            } else if tb[1] <= tb[2] {
                1
            } else {
                2
            };
            let leave = tb[a];
            if leave >= wr.tfar.min(tend) {
                break;
            }
            for b in 0..3 {
                if b != a && step[b] != 0 {
                    while tnext[b] < leave {
                        cell[b] += step[b];
                        let boundary = cell[b] + i32::from(step[b] > 0);
                        tnext[b] = crossing(boundary, oc[b], inv[b]);
                    }
                }
            }
            cell[a] = past[a];
            if cell.cmplt(IVec3::ZERO).any() || cell.cmpgt(top).any() {
                break;
            }
            let boundary = cell[a] + i32::from(step[a] > 0);
            tnext[a] = crossing(boundary, oc[a], inv[a]);
            idx = s.index(cell.x as u32, cell.y as u32, cell.z as u32) as i64;
            continue;
        }
        test_cell::<ANY>(
            grid,
            idx as usize,
            mb.as_deref_mut(),
            &mut wr,
            &mut best,
            &mut tests,
        );
        let texit = tnext[0].min(tnext[1]).min(tnext[2]);
        if (ANY && best.is_some()) || texit >= wr.tfar.min(tend) {
            break;
        }
        // On to the neighbour across the boundary the ray meets first (ties to the lowest
        // axis).
        let a = if tnext[0] <= tnext[1] && tnext[0] <= tnext[2] {
            0
        } else if tnext[1] <= tnext[2] {
            1
        } else {
            2
        };
        cell[a] += step[a];
        if cell[a] < 0 || cell[a] > top[a] {
            break;
        }
        idx += stride[a] * i64::from(step[a]);
        let boundary = cell[a] + i32::from(step[a] > 0);
        tnext[a] = crossing(boundary, oc[a], inv[a]);
    }
    stats.nodes_visited += visited;
    stats.ray_tri_tests += tests;
    best
}

/// The `t` at which a ray crosses the cell boundary plane `boundary` of an axis, from `o`
/// on that axis with `inv` = `1 / direction` (grid space).
#[inline(always)]
fn crossing(boundary: i32, o: f32, inv: f32) -> f32 {
    (boundary as f32 - o) * inv
}

/// Tests the triangles listed in cell `idx` against `wr`, each once (one listed in several
/// cells is skipped when `mb` has it already), counting the tests in `tests`: a hit becomes
/// `best` and shortens `wr`; for `ANY` the first hit ends the cell.
#[inline(always)]
fn test_cell<const ANY: bool>(
    grid: &Grid,
    idx: usize,
    mut mb: Option<&mut Mailbox>,
    wr: &mut WatertightRay,
    best: &mut Option<Hit>,
    tests: &mut u64,
) {
    for &r in grid.cell(idx) {
        let prim = r & !MULTI;
        if r & MULTI != 0
            && let Some(m) = mb.as_deref_mut()
            && !m.insert(prim)
        {
            continue;
        }
        *tests += 1;
        if let Some((t, u, v)) = intersect_watertight(wr, &grid.triangles[prim as usize]) {
            *best = Some(Hit::soup(t, u, v, prim));
            if ANY {
                break;
            }
            wr.tfar = t;
        }
    }
}
