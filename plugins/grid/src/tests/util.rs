//! Generators and checks shared by the tests.

use glam::{UVec3, Vec3};
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, RayPacket, TraversalStats, Triangle};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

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

fn coord() -> impl Strategy<Value = f32> {
    -10.0f32..10.0
}

fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A triangle: general, small, degenerate (two corners equal, collinear, a point), or in
/// one of a few shared axis planes (coplanar with others, on cell boundaries).
pub fn arb_triangle() -> impl Strategy<Value = Triangle> {
    prop_oneof![
        4 => (point(), point(), point()).prop_map(|(a, b, c)| [a, b, c]),
        3 => (point(), point(), point()).prop_map(|(a, b, c)| [a, a + 0.1 * (b - a), a + 0.1 * (c - a)]),
        1 => (point(), point()).prop_map(|(a, b)| [a, b, b]),
        1 => (point(), point(), 0.0f32..1.0).prop_map(|(a, b, s)| [a, b, a + s * (b - a)]),
        1 => point().prop_map(|a| [a, a, a]),
        2 => (0..3usize, -2i32..3, point(), point(), point()).prop_map(|(axis, k, a, b, c)| {
            let mut t = [a, b, c];
            for p in &mut t {
                p[axis] = k as f32;
            }
            t
        }),
    ]
}

/// A soup of triangles.
pub fn arb_triangles(len: core::ops::Range<usize>) -> impl Strategy<Value = Vec<Triangle>> {
    prop::collection::vec(arb_triangle(), len)
}

/// A ray: random, axis-parallel, with zero components, or aimed at a triangle; over
/// `[0, inf)` or a finite interval.
pub fn arb_rays_for(tris: &[Triangle], n: usize) -> impl Strategy<Value = Vec<Ray>> + use<> {
    let tris = tris.to_vec();
    let dir = prop_oneof![
        3 => point().prop_filter("non-zero", |d| d.length() > 1e-3),
        1 => (0..3usize, prop::bool::ANY).prop_map(|(a, s)| {
            let mut d = Vec3::ZERO;
            d[a] = if s { 1.0 } else { -1.0 };
            d
        }),
        1 => (0..3usize, point()).prop_map(|(a, mut d)| { d[a] = 0.0; d }),
    ];
    let origin = point().prop_map(|p| 1.5 * p);
    let range = prop_oneof![
        3 => Just((0.0f32, f32::INFINITY)),
        1 => (0.0f32..5.0, 0.0f32..30.0).prop_map(|(a, b)| (a, a + b)),
    ];
    let free = (origin, dir, range).prop_map(|(o, d, (tn, tf))| Ray::new(o, d, tn, tf));
    let aimed =
        (point(), 0..tris.len().max(1), 0.0f32..1.0, 0.0f32..1.0).prop_map(move |(o, i, s, t)| {
            if tris.is_empty() {
                return Ray::infinite(o, Vec3::X);
            }
            let [a, b, c] = tris[i % tris.len()];
            let (s, t) = if s + t > 1.0 {
                (1.0 - s, 1.0 - t)
            } else {
                (s, t)
            };
            let o = 2.0 * o;
            Ray::infinite(o, a + s * (b - a) + t * (c - a) - o)
        });
    prop::collection::vec(prop_oneof![2 => aimed, 1 => free], n)
}

/// A seeded proptest runner without failure persistence.
pub fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]),
    )
}

/// The shared seeded generator (splitmix64).
pub use kinetrace_engine::testing::Rng;

/// A UV sphere of `n x 2n` quads (as triangles) of radius `r` around `c`.
pub fn sphere(c: Vec3, r: f32, n: u32) -> Vec<Triangle> {
    let at = |i: u32, j: u32| {
        let th = std::f32::consts::PI * i as f32 / n as f32;
        let ph = std::f32::consts::PI * j as f32 / n as f32;
        c + r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..2 * n {
            let (a, b, cc, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            out.push([a, b, cc]);
            out.push([a, cc, d]);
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

/// The watertight `t` of `ray` on `tri` within the ray's range.
pub fn t_on(ray: &Ray, tri: &Triangle) -> Option<f32> {
    intersect_watertight(
        &WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar),
        tri,
    )
    .map(|h| h.0)
}

/// `got` has exactly `want`'s `t`, and its triangle, or another triangle the ray meets at
/// that very `t` (a tie).
pub fn same_closest(
    tris: &[Triangle],
    ray: &Ray,
    got: Option<Hit>,
    want: Option<Hit>,
) -> Result<(), String> {
    match (got, want) {
        (None, None) => Ok(()),
        (Some(g), Some(w)) if g.t.to_bits() == w.t.to_bits() => {
            if g.prim == w.prim {
                if (g.u.to_bits(), g.v.to_bits()) != (w.u.to_bits(), w.v.to_bits()) {
                    return Err(format!("{ray:?}: barycentrics {g:?} vs {w:?}"));
                }
                return Ok(());
            }
            match t_on(ray, &tris[g.prim as usize]) {
                Some(t) if t.to_bits() == w.t.to_bits() => Ok(()),
                t => Err(format!(
                    "{ray:?}: prim {} vs {} without a tie ({t:?})",
                    g.prim, w.prim
                )),
            }
        }
        (g, w) => Err(format!("{ray:?}: got {g:?}, want {w:?}")),
    }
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
        same_closest(tris, ray, single[i], want)
            .map_err(|e| at(format!("single vs brute: {e}")))?;
        same_closest(tris, ray, packet[i], single[i])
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
