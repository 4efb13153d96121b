//! Generators and checks shared by the tests: the engine's toolkit
//! (`kinetrace_engine::testing`, re-exported) and what only the grid needs (its variants,
//! the full grid check, the cell check, a tiled camera, shadow rays).

use glam::{UVec3, Vec3};
pub use kinetrace_engine::testing::{
    Rng, arb_rays_for, arb_triangles, check_closest, runner, uv_sphere, watertight_t,
};
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle};

use crate::build::for_each_cell;
use crate::{Grid, GridSettings, tri_box_overlap};

/// The traversal variants every check runs: mailbox and culling on and off, and a coarse and
/// a fine grid, with a parallel build (threshold 0) for one of them.
pub fn all_settings() -> Vec<GridSettings> {
    let mut out = Vec::new();
    for density in [0.25, GridSettings::DEFAULT_DENSITY, 8.0] {
        for (mb, cull) in [(true, true), (false, false), (true, false), (false, true)] {
            let mut s = GridSettings::default()
                .with_density(density)
                .with_mailbox(mb)
                .with_frustum_cull(cull);
            s.parallel_threshold = if density > 1.0 { 0 } else { usize::MAX };
            out.push(s);
        }
    }
    out
}

/// A pinhole camera's rays, `w x h`, from `eye` toward `at` with half-angle tangent `tan`,
/// in 8 x 8 or 16 x 16 tiles (row-major inside each tile).
pub fn camera(eye: Vec3, at: Vec3, tan: f32, w: u32, h: u32, tile: u32) -> Vec<Ray> {
    let f = (at - eye).normalize();
    let r = f.cross(Vec3::Y).normalize();
    let u = r.cross(f);
    let mut out = Vec::new();
    for ty in (0..h).step_by(tile as usize) {
        for tx in (0..w).step_by(tile as usize) {
            for y in ty..(ty + tile).min(h) {
                for x in tx..(tx + tile).min(w) {
                    let sx = (2.0 * (x as f32 + 0.5) / w as f32 - 1.0) * tan;
                    let sy = (1.0 - 2.0 * (y as f32 + 0.5) / h as f32) * tan;
                    out.push(Ray::infinite(eye, (f + sx * r + sy * u).normalize()));
                }
            }
        }
    }
    out
}

/// Shadow rays from the closest hits of `rays` toward `light`, as the protocol makes them.
pub fn shadow_rays(reference: &BruteForce, rays: &[Ray], light: Vec3, eps: f32) -> Vec<Ray> {
    let mut s = TraversalStats::default();
    rays.iter()
        .filter_map(|r| reference.intersect(r, &mut s).map(|h| r.at(h.t)))
        .map(|p| {
            let d = light - p;
            Ray::new(p, d.normalize(), eps, d.length() * (1.0 - 1e-4))
        })
        .collect()
}

/// What one traversal variant counted on a batch.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counted {
    pub single: TraversalStats,
    pub packet: TraversalStats,
    pub hits: usize,
    pub occluded: usize,
}

/// The packet answers of `rays` (packets of `size`), closest and any hit. The outputs start
/// out wrong (a NaN hit, `true`), so a slot the packet path leaves unwritten shows.
pub fn packet_answers(
    grid: &Grid,
    rays: &[Ray],
    size: usize,
    stats: &mut TraversalStats,
) -> (Vec<Option<Hit>>, Vec<bool>) {
    let garbage = Hit::soup(f32::NAN, f32::NAN, f32::NAN, u32::MAX - 1);
    let mut hits = vec![Some(garbage); rays.len()];
    let mut occ = vec![true; rays.len()];
    for (k, chunk) in rays.chunks(size).enumerate() {
        let p = RayPacket::from_rays(chunk);
        grid.intersect_packet(&p, &mut hits[k * size..][..chunk.len()], stats);
    }
    // A second pass with `false` as the wrong start.
    for (k, chunk) in rays.chunks(size).enumerate() {
        let p = RayPacket::from_rays(chunk);
        grid.occluded_packet(&p, &mut occ[k * size..][..chunk.len()], stats);
    }
    let mut occ2 = vec![false; rays.len()];
    for (k, chunk) in rays.chunks(size).enumerate() {
        let p = RayPacket::from_rays(chunk);
        grid.occluded_packet(
            &p,
            &mut occ2[k * size..][..chunk.len()],
            &mut TraversalStats::default(),
        );
    }
    assert_eq!(occ, occ2, "occluded_packet left slots unwritten");
    (hits, occ)
}

/// Checks `grid` (over `tris`) on `rays`: single rays against brute force (same `t` bit for
/// bit, ties allowed), occlusion against brute force, and packets of `size` against single
/// rays (bit for bit). Returns the counters.
pub fn check_grid(
    tris: &[Triangle],
    grid: &Grid,
    rays: &[Ray],
    size: usize,
) -> Result<Counted, String> {
    let reference = BruteForce::new(tris);
    let mut out = Counted::default();
    let mut s = TraversalStats::default();
    let single: Vec<Option<Hit>> = rays
        .iter()
        .map(|r| grid.intersect(r, &mut out.single))
        .collect();
    let single_occ: Vec<bool> = rays
        .iter()
        .map(|r| grid.occluded(r, &mut out.single))
        .collect();
    let (packet, packet_occ) = packet_answers(grid, rays, size, &mut out.packet);
    for (i, ray) in rays.iter().enumerate() {
        let at = |e: String| format!("ray {i} of {}: {e}", rays.len());
        let want = reference.intersect(ray, &mut s);
        check_closest(tris, ray, single[i], want, watertight_t)
            .map_err(|e| at(format!("single vs brute: {e}")))?;
        check_closest(tris, ray, packet[i], single[i], watertight_t)
            .map_err(|e| at(format!("packet vs single: {e}")))?;
        if single_occ[i] != want.is_some() || packet_occ[i] != want.is_some() {
            return Err(at(format!(
                "{ray:?}: occluded single {} packet {} brute {want:?}",
                single_occ[i], packet_occ[i]
            )));
        }
        out.hits += usize::from(want.is_some());
        out.occluded += usize::from(single_occ[i]);
    }
    let expect = 2 * rays.len() as u64;
    if out.single.rays != expect || out.packet.rays != expect {
        return Err(format!(
            "rays counted {} / {} for {expect}",
            out.single.rays, out.packet.rays
        ));
    }
    Ok(out)
}

/// Builds `tris` with every variant of [`all_settings`], validates, and checks `rays` with
/// [`check_grid`]; panics with the variant on failure. Returns the counts per variant.
pub fn check_all(tris: &[Triangle], rays: &[Ray], size: usize) -> Vec<(GridSettings, Counted)> {
    let mut out = Vec::new();
    for settings in all_settings() {
        let grid = Grid::build(tris, &settings);
        grid.validate()
            .unwrap_or_else(|e| panic!("{settings:?}: {e}"));
        let c = check_grid(tris, &grid, rays, size).unwrap_or_else(|e| panic!("{settings:?}: {e}"));
        out.push((settings, c));
    }
    out
}

/// Checks that every cell whose (slightly shrunk) box the triangle overlaps lists it: the
/// build never misses a cell (brute force over all cells with the public overlap test).
pub fn check_cells(grid: &Grid) -> Result<(), String> {
    let s = grid.space();
    for (i, tri) in grid.triangles().iter().enumerate() {
        if !crate::build::is_finite(tri) {
            continue;
        }
        let mut listed = Vec::new();
        for_each_cell(s, tri, |c, _| listed.push(c));
        for z in 0..s.res.z {
            for y in 0..s.res.y {
                for x in 0..s.res.x {
                    let b = s.cell_box(UVec3::new(x, y, z));
                    let shrink = 1e-3 * s.cell;
                    if tri_box_overlap(b.center(), 0.5 * s.cell - shrink, tri) {
                        let c = s.index(x, y, z);
                        if !grid.cell(c).iter().any(|r| (r & 0x7fff_ffff) as usize == i) {
                            return Err(format!(
                                "triangle {i} {tri:?} not in cell ({x}, {y}, {z})"
                            ));
                        }
                        if !listed.contains(&c) {
                            return Err(format!("enumeration misses cell {c} of triangle {i}"));
                        }
                    }
                }
            }
        }
    }
    Ok(())
}
