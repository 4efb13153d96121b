//! The packet path (`intersect_many` and `occluded_many` of [`Bvh`] and [`Tlas`]) against
//! the single-ray path, exactly (the same `t`, `u`, `v` bit for bit, the same triangle
//! unless another lies on the ray at the same `t`, the same occlusion), and against brute
//! force as `brute.rs` compares: random soups and rays of every packet size (proptest),
//! camera tiles that hit, half hit, start inside boxes, run in box planes or spread over
//! every octant, axis-parallel and signed-zero directions, shadow rays between surface
//! points and a light, two-level scenes of transformed instances, packets with inactive rays
//! (`tfar = -inf`, `tnear > tfar`), empty structures, and every SIMD level (the baseline
//! forced) against the others.
//!
//! The SIMD level is process-global: only `every_simd_level_reports_the_same_hits` changes
//! it; the other tests hold at any level.

use std::sync::Arc;

use bevy_ecs::entity::Entity;
use glam::{Affine3A, Quat, Vec3};
use kinetrace_engine::{BruteForce, Hit, Intersector, Ray, TraversalStats, Triangle};
use proptest::prelude::*;

use super::util::{
    Rng, all_settings, arb_rays_for, arb_triangles, brute_moller_trumbore, camera, check_closest,
    close, corners, icosphere, off_triangle, runner, t_on, watertight_t,
};
use crate::{
    Bvh, BvhSettings, Instance, MAX_PACKET, MIN_PACKET, SimdLevel, Tlas, TriangleTest,
    set_simd_level, simd_level,
};

// ---------------------------------------------------------------------------------------
// Tracing both ways and comparing.

/// What a structure answers for a batch of rays, through the packet path and ray by ray.
struct Answers {
    many: Vec<Option<Hit>>,
    single: Vec<Option<Hit>>,
    many_occluded: Vec<bool>,
    single_occluded: Vec<bool>,
}

/// Traces `rays` through `accel` both ways. The packet path's outputs start out wrong (a NaN
/// hit, the negated occlusion), so a slot it leaves unwritten shows.
fn answers(accel: &impl Intersector, rays: &[Ray]) -> Result<Answers, String> {
    let mut s = TraversalStats::default();
    let single: Vec<Option<Hit>> = rays.iter().map(|r| accel.intersect(r, &mut s)).collect();
    let single_occluded: Vec<bool> = rays.iter().map(|r| accel.occluded(r, &mut s)).collect();
    let garbage = Hit::soup(f32::NAN, f32::NAN, f32::NAN, u32::MAX - 1);
    let mut many = vec![Some(garbage); rays.len()];
    let mut many_occluded: Vec<bool> = single_occluded.iter().map(|o| !o).collect();
    let mut s = TraversalStats::default();
    accel.intersect_many(rays, &mut many, &mut s);
    accel.occluded_many(rays, &mut many_occluded, &mut s);
    if s.rays != 2 * rays.len() as u64 {
        return Err(format!("{} rays counted for 2 x {}", s.rays, rays.len()));
    }
    Ok(Answers {
        many,
        single,
        many_occluded,
        single_occluded,
    })
}

/// `got` (packet) and `want` (single ray) agree bit for bit on `t`, and on `u`, `v` when
/// they name the same triangle of the same entity (when they do not, the caller checks the
/// tie).
fn same_bits(ray: &Ray, got: Option<Hit>, want: Option<Hit>) -> Result<(), String> {
    match (got, want) {
        (None, None) => Ok(()),
        (Some(g), Some(w)) => {
            let same_tri = (g.prim, g.entity) == (w.prim, w.entity);
            let uv = |h: Hit| (h.u.to_bits(), h.v.to_bits());
            if g.t.to_bits() != w.t.to_bits() || same_tri && uv(g) != uv(w) {
                Err(format!("{ray:?}: packet {g:?} vs single ray {w:?}"))
            } else {
                Ok(())
            }
        }
        (g, w) => Err(format!("{ray:?}: packet {g:?} vs single ray {w:?}")),
    }
}

/// Brute-force closest hits of `rays` with `test`: the engine's reference for the watertight
/// test, [`brute_moller_trumbore`] for Möller–Trumbore.
fn references(tris: &[Triangle], test: TriangleTest, rays: &[Ray]) -> Vec<Option<Hit>> {
    let reference = BruteForce::new(tris);
    let mut s = TraversalStats::default();
    rays.iter()
        .map(|r| match test {
            TriangleTest::Watertight => reference.intersect(r, &mut s),
            TriangleTest::MollerTrumbore => brute_moller_trumbore(tris, r),
        })
        .collect()
}

/// Both tests' references for `rays`, so that every preset reuses them.
struct References([Vec<Option<Hit>>; 2]);

impl References {
    fn new(tris: &[Triangle], rays: &[Ray]) -> Self {
        Self(
            [TriangleTest::Watertight, TriangleTest::MollerTrumbore]
                .map(|t| references(tris, t, rays)),
        )
    }

    fn of(&self, test: TriangleTest) -> &[Option<Hit>] {
        match test {
            TriangleTest::Watertight => &self.0[0],
            TriangleTest::MollerTrumbore => &self.0[1],
        }
    }
}

/// Rays that hit and rays occluded (single-ray answers) in a checked batch.
#[derive(Clone, Copy, Debug, Default)]
struct Counts {
    hits: usize,
    occluded: usize,
}

/// Checks the packet path of `bvh` (built over `tris`) on `rays` against its single-ray
/// path exactly and against `want` (brute force, as `brute.rs` does: exactly, with
/// [`check_closest`], and Möller–Trumbore's off-triangle false positives skipped).
fn check_bvh(
    tris: &[Triangle],
    bvh: &Bvh,
    rays: &[Ray],
    want: &[Option<Hit>],
) -> Result<Counts, String> {
    let test = bvh.triangle_test();
    let a = answers(bvh, rays)?;
    for (i, ray) in rays.iter().enumerate() {
        let (got, single, w) = (a.many[i], a.single[i], want[i]);
        let at = |e: String| format!("ray {i} of {}: {e}", rays.len());
        // An any-hit walk tests the same boxes with the same `tfar` either way.
        if a.many_occluded[i] != a.single_occluded[i] {
            return Err(at(format!(
                "{ray:?}: occluded_many {} vs occluded {}",
                a.many_occluded[i], a.single_occluded[i]
            )));
        }
        if test == TriangleTest::MollerTrumbore
            && [got, single, w].iter().any(|&h| off_triangle(tris, ray, h))
        {
            continue;
        }
        same_bits(ray, got, single).map_err(at)?;
        check_closest(tris, ray, got, single, t_on(test))
            .map_err(|e| at(format!("vs single: {e}")))?;
        check_closest(tris, ray, got, w, t_on(test))
            .map_err(|e| at(format!("vs brute force: {e}")))?;
        if a.single_occluded[i] != w.is_some() {
            return Err(at(format!("{ray:?}: occluded, brute force {w:?}")));
        }
    }
    Ok(Counts {
        hits: a.single.iter().filter(|h| h.is_some()).count(),
        occluded: a.single_occluded.iter().filter(|&&o| o).count(),
    })
}

/// Builds `tris` with every preset and both tests and checks each batch with [`check_bvh`];
/// returns the counts per batch (of the last preset).
fn check_all(tris: &[Triangle], batches: &[(&str, Vec<Ray>)]) -> Vec<Counts> {
    let refs: Vec<References> = batches
        .iter()
        .map(|(_, rays)| References::new(tris, rays))
        .collect();
    let mut counts = vec![Counts::default(); batches.len()];
    for settings in all_settings() {
        let bvh = Bvh::build(tris, &settings);
        for (k, (name, rays)) in batches.iter().enumerate() {
            counts[k] = check_bvh(tris, &bvh, rays, refs[k].of(settings.triangle_test))
                .unwrap_or_else(|e| panic!("{settings:?}, {name}: {e}"));
        }
    }
    counts
}

// ---------------------------------------------------------------------------------------
// Scenes and packets.

/// A closed icosphere of radius 1 at the origin (1280 triangles).
fn sphere() -> Vec<Triangle> {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    corners(&v, &f)
}

/// `n` random triangles of edge about 0.3 in `[-1.5, 1.5]^3`.
fn soup(rng: &mut Rng, n: usize) -> Vec<Triangle> {
    (0..n)
        .map(|_| {
            let c = (Vec3::new(rng.f32(), rng.f32(), rng.f32()) - 0.5) * 3.0;
            [c, c + 0.3 * rng.unit(), c + 0.3 * rng.unit()]
        })
        .collect()
}

/// Unit quads of `z = 0` over `[0, n]^2` and a wall across them at `x = n / 2`: node boxes
/// with faces on integer planes (and flat in z).
fn grid(n: usize) -> Vec<Triangle> {
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let p = |dx: f32, dy: f32| Vec3::new(i as f32 + dx, j as f32 + dy, 0.0);
            out.push([p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)]);
            out.push([p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]);
        }
    }
    let (h, m) = (n as f32 / 2.0, n as f32);
    out.push([
        Vec3::new(h, -1.0, -1.0),
        Vec3::new(h, m + 1.0, -1.0),
        Vec3::new(h, h, 3.0),
    ]);
    out
}

/// [`camera`] with unit directions, as the trace stage's view makes them.
fn unit_camera(eye: Vec3, target: Vec3, fov: f32, w: usize, h: usize) -> Vec<Ray> {
    camera(eye, target, fov, w, h)
        .into_iter()
        .map(|r| Ray::infinite(r.origin, r.dir.normalize()))
        .collect()
}

/// Directions with one or two components exactly `0.0` or `-0.0`, axis-parallel ones first.
fn zero_component_dirs() -> Vec<Vec3> {
    vec![
        Vec3::X,
        Vec3::NEG_X,
        Vec3::Y,
        Vec3::NEG_Y,
        Vec3::Z,
        Vec3::NEG_Z,
        Vec3::new(-0.0, 0.0, 1.0),
        Vec3::new(0.0, -0.0, -1.0),
        Vec3::new(2.0, -0.0, -0.0),
        Vec3::new(-0.0, -3.0, -0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(0.5, -0.0, 0.5),
        Vec3::new(-0.0, -0.3, 0.7),
        Vec3::new(0.3, -0.6, -0.0),
        // Subnormal components: `1 / d` overflows to infinity although `d != 0`.
        Vec3::new(1e-40, -1e-39, 1.0),
        Vec3::new(-0.7, 3e-41, -0.0),
    ]
}

/// [`zero_component_dirs`] from `o` and two points near it: 51 rays in one packet.
fn axis_parallel(o: Vec3) -> Vec<Ray> {
    (0..3)
        .flat_map(|k| {
            let o = o + k as f32 * Vec3::new(0.01, 0.02, -0.015);
            zero_component_dirs()
                .into_iter()
                .map(move |d| Ray::infinite(o, d))
        })
        .collect()
}

/// An orthographic 16 x 16 tile: origins on a grid of `z = -3` over `[-1.5, 1.5]^2`,
/// directions `dir(x, y)`.
fn ortho(dir: impl Fn(usize, usize) -> Vec3) -> Vec<Ray> {
    let c = |k: usize| -1.5 + 3.0 * (k as f32 + 0.5) / 16.0;
    (0..16)
        .flat_map(|y| (0..16).map(move |x| (x, y)))
        .map(|(x, y)| Ray::infinite(Vec3::new(c(x), c(y), -3.0), dir(x, y)))
        .collect()
}

/// Coherent and diverging packets for a scene of radius about 1.5 around the origin.
fn packets() -> Vec<(&'static str, Vec<Ray>)> {
    let mut rng = Rng(21);
    let eye = Vec3::new(0.0, 0.0, -5.0);
    let inside = Vec3::new(0.1, 0.2, -0.3);
    vec![
        ("8x8 on the sphere", camera(eye, Vec3::ZERO, 0.2, 8, 8)),
        (
            "16x16 over the silhouette",
            camera(Vec3::new(0.3, -0.2, -4.0), Vec3::ZERO, 0.6, 16, 16),
        ),
        (
            "16x16 half off the side, unit directions",
            unit_camera(eye, Vec3::new(1.0, 0.3, 0.0), 0.4, 16, 16),
        ),
        (
            "16x16 from inside",
            camera(inside, Vec3::new(1.0, -0.5, 0.2), 2.0, 16, 16),
        ),
        (
            "16x16 at 143 degrees",
            camera(Vec3::new(0.2, 0.1, -2.5), Vec3::ZERO, 2.5, 16, 16),
        ),
        (
            "every octant from inside",
            (0..256)
                .map(|_| Ray::infinite(inside, rng.unit()))
                .collect(),
        ),
        (
            "every octant from outside, two packets",
            (0..300)
                .map(|_| {
                    let d = rng.unit() * (0.5 + rng.f32());
                    Ray::infinite(Vec3::new(-2.0, 1.5, -2.5), d)
                })
                .collect(),
        ),
        ("4 rays", camera(eye, Vec3::ZERO, 0.3, 4, 1)),
        ("5 rays", camera(eye, Vec3::ZERO, 0.3, 5, 1)),
        ("17 rays", camera(eye, Vec3::new(0.5, 0.0, 0.0), 0.5, 17, 1)),
        (
            "7x9",
            camera(Vec3::new(-3.0, 2.0, -3.0), Vec3::ZERO, 0.5, 7, 9),
        ),
        ("axis-parallel from inside", axis_parallel(inside)),
        (
            "axis-parallel from outside",
            axis_parallel(Vec3::new(0.25, -0.125, -3.0)),
        ),
        ("orthographic +z", ortho(|_, _| Vec3::Z)),
        (
            "orthographic (-0, 0, 1)",
            ortho(|_, _| Vec3::new(-0.0, 0.0, 1.0)),
        ),
        (
            "orthographic, signed zeros mixed",
            ortho(|x, y| {
                let z = |b: bool| if b { 0.0 } else { -0.0 };
                Vec3::new(z((x + y) % 2 == 0), z(x % 3 == 0), 1.0)
            }),
        ),
    ]
}

/// Packets for [`grid`]`(8)`: in the plane of every box's bottom face, through vertices and
/// edges, from inside the boxes.
fn grid_packets() -> Vec<(&'static str, Vec<Ray>)> {
    let mut rng = Rng(23);
    let lines = |f: fn(f32) -> Ray| (0..=8).map(|k| f(k as f32)).collect::<Vec<Ray>>();
    let mut mixed = Vec::new();
    for k in 0..=8 {
        let k = k as f32;
        mixed.push(Ray::infinite(Vec3::new(-1.0, k, 0.0), Vec3::X));
        mixed.push(Ray::infinite(
            Vec3::new(9.0, k + 0.5, 0.0),
            Vec3::new(-1.0, -0.0, 0.0),
        ));
        mixed.push(Ray::infinite(
            Vec3::new(-1.0, k + 0.25, 0.0),
            Vec3::new(1.0, 0.0, -0.0),
        ));
    }
    vec![
        (
            "+x along box faces",
            lines(|k| Ray::infinite(Vec3::new(-1.0, k, 0.0), Vec3::X)),
        ),
        (
            "(1, 0, -0) between box faces",
            lines(|k| Ray::infinite(Vec3::new(-1.0, k + 0.5, 0.0), Vec3::new(1.0, 0.0, -0.0))),
        ),
        ("both ways, signed zeros", mixed),
        (
            "-z through vertices and edges, two packets",
            (0..17 * 17)
                .map(|i| {
                    let (x, y) = (i % 17, i / 17);
                    let z = |b: bool| if b { 0.0 } else { -0.0 };
                    Ray::infinite(
                        Vec3::new(x as f32 * 0.5, y as f32 * 0.5, 1.0),
                        Vec3::new(z(i % 2 == 0), z(i % 3 == 0), -1.0),
                    )
                })
                .collect(),
        ),
        (
            "16x16 from below",
            camera(
                Vec3::new(4.0, 4.0, -3.0),
                Vec3::new(4.0, 4.0, 0.0),
                1.5,
                16,
                16,
            ),
        ),
        (
            "every octant from inside the boxes",
            (0..100)
                .map(|_| Ray::infinite(Vec3::new(2.5, 3.5, 0.5), rng.unit()))
                .collect(),
        ),
    ]
}

// ---------------------------------------------------------------------------------------
// One level.

/// Marks ray `r` per `e`: inactive (`tfar < tnear`), one or two direction components set
/// to `0.0` or `-0.0` (unless that leaves none), or unchanged. (`tfar = -inf` is tested on
/// its own: `rays_with_tfar_minus_infinity_are_not_occluded`.)
fn edit(mut r: Ray, e: u8) -> Ray {
    let zero = |r: &mut Ray, axes: &[(usize, f32)]| {
        let mut d = r.dir;
        for &(a, z) in axes {
            d[a] = z;
        }
        if d != Vec3::ZERO {
            r.dir = d;
        }
    };
    match e {
        0 => (r.tnear, r.tfar) = (0.0, -1.0),
        1 => (r.tnear, r.tfar) = (7.0, 3.0),
        2 => zero(&mut r, &[(0, 0.0)]),
        3 => zero(&mut r, &[(1, -0.0)]),
        4 => zero(&mut r, &[(2, 0.0), (0, -0.0)]),
        5 => zero(&mut r, &[(1, 0.0), (2, -0.0)]),
        _ => {}
    }
    r
}

/// A random soup and a batch of 1 to 256 rays (sizes around multiples of 16 and of the
/// minimum packet drawn often), sometimes more than one packet; some rays inactive, some
/// with zero direction components.
fn arb_batch() -> impl Strategy<Value = (Vec<Triangle>, Vec<Ray>)> {
    let size = prop_oneof![
        3 => 1usize..=MAX_PACKET,
        2 => prop::sample::select(vec![
            1usize, MIN_PACKET - 1, MIN_PACKET, MIN_PACKET + 1, 15, 16, 17, 31, 33, 63, 64,
            65, 100, 255, 256,
        ]),
        1 => (MAX_PACKET + 1)..(2 * MAX_PACKET + 100),
    ];
    (arb_triangles(1..300), size)
        .prop_flat_map(|(t, n)| {
            let rays = arb_rays_for(&t, n);
            (Just(t), rays, prop::collection::vec(0u8..20, n))
        })
        .prop_map(|(t, rays, edits)| {
            let rays = rays
                .into_iter()
                .zip(edits)
                .map(|(r, e)| edit(r, e))
                .collect();
            (t, rays)
        })
}

#[test]
fn packets_of_every_size_match_single_rays_and_brute_force() {
    runner(32)
        .run(&arb_batch(), |(tris, rays)| {
            let refs = References::new(&tris, &rays);
            for settings in all_settings() {
                let bvh = Bvh::build(&tris, &settings);
                check_bvh(&tris, &bvh, &rays, refs.of(settings.triangle_test))
                    .map_err(|e| TestCaseError::fail(format!("{settings:?}: {e}")))?;
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn coherent_and_diverging_packets_on_a_sphere() {
    let batches = packets();
    let counts = check_all(&sphere(), &batches);
    // The packets do what their names say (so that each case is exercised).
    let by_name = |name: &str| {
        let k = batches.iter().position(|(n, _)| *n == name);
        let k = k.unwrap_or_else(|| panic!("no packet {name}"));
        (counts[k].hits, batches[k].1.len())
    };
    for all in [
        "8x8 on the sphere",
        "16x16 from inside",
        "every octant from inside",
    ] {
        let (hits, n) = by_name(all);
        assert_eq!(hits, n, "{all}: every ray hits");
    }
    for some in [
        "16x16 over the silhouette",
        "16x16 half off the side, unit directions",
        "16x16 at 143 degrees",
        "every octant from outside, two packets",
        "axis-parallel from outside",
        "orthographic +z",
        "orthographic, signed zeros mixed",
    ] {
        let (hits, n) = by_name(some);
        assert!(0 < hits && hits < n, "{some}: {hits} of {n} hit");
    }
}

#[test]
fn coherent_and_diverging_packets_in_a_soup() {
    let mut rng = Rng(22);
    let tris = soup(&mut rng, 400);
    let counts = check_all(&tris, &packets());
    let hits: usize = counts.iter().map(|c| c.hits).sum();
    let rays: usize = packets().iter().map(|(_, r)| r.len()).sum();
    assert!(rays / 8 < hits && hits < rays, "{hits} of {rays} hit");
}

#[test]
fn packets_in_box_planes_of_a_grid() {
    let counts = check_all(&grid(8), &grid_packets());
    // Rays in the grid's plane reach the wall (which crosses z = 0 over 0.25 < y < 7.75)
    // only through box faces where `0 * inf = NaN`.
    assert_eq!(counts[0].hits, 7, "+x rays in the plane hit the wall");
    assert!(counts.iter().all(|c| c.hits > 0), "{counts:?}");
    // Fences standing on z = 0 (as in `edge.rs`): every box has `min.z = 0`, so rays in that
    // plane with `dir.z = 0` compute `0 * inf = NaN` for it, in the slab test and in the
    // frustum, and reach the fences only through their bottom edges.
    let fences: Vec<Triangle> = (0..64)
        .map(|i| {
            let x = i as f32 * 0.5;
            [
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x, 4.0, 0.0),
                Vec3::new(x, 2.0, 1.0 + x * 0.01),
            ]
        })
        .collect();
    let row = |o: f32, d: Vec3| -> Vec<Ray> {
        (0..40)
            .map(|k| Ray::infinite(Vec3::new(o, 0.05 + k as f32 * 0.097, 0.0), d))
            .collect()
    };
    let mixed: Vec<Ray> = row(-1.0, Vec3::X)
        .into_iter()
        .zip(row(40.0, Vec3::new(-1.0, -0.0, 0.0)))
        .flat_map(|(a, b)| [a, b])
        .collect();
    let batches = [
        ("+x", row(-1.0, Vec3::X)),
        ("-x", row(40.0, Vec3::NEG_X)),
        ("(1, 0, -0)", row(-1.0, Vec3::new(1.0, 0.0, -0.0))),
        ("both ways", mixed),
    ];
    let counts = check_all(&fences, &batches);
    for ((name, rays), c) in batches.iter().zip(&counts) {
        assert_eq!(c.hits, rays.len(), "{name}: every ray hits a bottom edge");
    }
}

#[test]
fn packets_in_deep_and_tiny_trees() {
    // Exponentially spaced triangles make deep trees (as in `edge.rs`): long stacks.
    let deep: Vec<Triangle> = (0..2000)
        .map(|i| {
            let x = 1.01f32.powi(i);
            [
                Vec3::new(x, 0.0, 0.0),
                Vec3::new(x * 1.001, 1.0, 0.0),
                Vec3::new(x, 0.0, 1.0),
            ]
        })
        .collect();
    let along: Vec<Ray> = (0..64)
        .map(|i| {
            let o = Vec3::new(0.5, 0.2 + 0.01 * i as f32, 0.3);
            Ray::infinite(o, Vec3::new(1.0, 0.001 * (i % 5) as f32, -0.0))
        })
        .collect();
    // Parallel rays that cross one triangle each, far apart in the tree.
    let across: Vec<Ray> = (0..50)
        .map(|i| {
            Ray::infinite(
                Vec3::new(1.01f32.powi(i * 40) * 1.0005, 2.0, 0.3),
                Vec3::NEG_Y,
            )
        })
        .collect();
    let counts = check_all(&deep, &[("along", along), ("across", across)]);
    assert!(counts.iter().all(|c| c.hits > 0), "{counts:?}");
    // One triangle (a root leaf) and three.
    let tri = [
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];
    let rays = camera(Vec3::new(0.0, 0.0, -3.0), Vec3::ZERO, 1.0, 8, 8);
    for tris in [
        vec![tri],
        vec![tri, tri.map(|p| p + Vec3::Z), tri.map(|p| p * 2.0)],
    ] {
        let counts = check_all(&tris, &[("8x8", rays.clone())]);
        assert!(0 < counts[0].hits && counts[0].hits < rays.len());
    }
}

/// A ray whose `tfar` is `-inf` has nothing to hit (no `t` has `tnear < t <= -inf`), so
/// `occluded_many` must report it unoccluded, as `occluded` does and as `occluded_many`
/// does for batches smaller than [`MIN_PACKET`] (which it traces one by one).
#[test]
fn rays_with_tfar_minus_infinity_are_not_occluded() {
    let bvh = Arc::new(Bvh::build(&sphere(), &BvhSettings::default()));
    let inst = Instance::new(Affine3A::IDENTITY, &bvh.bounds(), 0, Entity::PLACEHOLDER);
    let tlas = Tlas::build(&[inst], vec![bvh.clone()]);
    // Sixteen rays at the sphere, every one of which hits; ray 5 inactive.
    let mut rays = camera(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO, 0.2, 4, 4);
    rays[5].tfar = f32::NEG_INFINITY;
    let want: Vec<bool> = (0..rays.len()).map(|i| i != 5).collect();
    let accels: [(&str, &dyn Intersector); 2] = [("bvh", &*bvh), ("tlas", &tlas)];
    let mut wrong = Vec::new();
    for (name, accel) in accels {
        let mut s = TraversalStats::default();
        let single: Vec<bool> = rays.iter().map(|r| accel.occluded(r, &mut s)).collect();
        assert_eq!(single, want, "{name}: occluded");
        let mut few = [true; MIN_PACKET - 1];
        accel.occluded_many(&rays[3..3 + few.len()], &mut few, &mut s);
        assert_eq!(
            few,
            want[3..3 + few.len()],
            "{name}: occluded_many below MIN_PACKET"
        );
        let mut hits = vec![None; rays.len()];
        accel.intersect_many(&rays, &mut hits, &mut s);
        assert!(hits[5].is_none(), "{name}: intersect_many {:?}", hits[5]);
        let mut many = vec![true; rays.len()];
        accel.occluded_many(&rays, &mut many, &mut s);
        if many != want {
            wrong.push(format!("{name}: {many:?}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "occluded_many of 16 rays, ray 5 with tfar = -inf, should be {want:?}; got {wrong:?}"
    );
}

/// A sphere inside a shell of small occluders (radius 1.3 to 2).
fn shadowed_sphere(rng: &mut Rng) -> Vec<Triangle> {
    let mut tris = sphere();
    tris.extend((0..150).map(|_| {
        let c = rng.unit() * (1.3 + 0.7 * rng.f32());
        [c, c + 0.3 * rng.unit(), c + 0.3 * rng.unit()]
    }));
    tris
}

/// Points where `primary` hits `accel`.
fn surface_points(accel: &impl Intersector, primary: &[Ray]) -> Vec<Vec3> {
    let mut s = TraversalStats::default();
    primary
        .iter()
        .filter_map(|r| accel.intersect(r, &mut s).map(|h| r.at(h.t)))
        .collect()
}

/// Shadow rays between `points` and `light` over `(tnear, tfar)` strictly inside the
/// segment: unit directions from the points, unnormalised ones from the points, unnormalised
/// ones from the light (a common origin), and the trace stage's (unit, from the light).
fn shadow_rays(points: &[Vec3], light: Vec3, tnear: f32) -> Vec<(&'static str, Vec<Ray>)> {
    let stage = points
        .iter()
        .map(|&p| {
            let l = light - p;
            let dist = l.length();
            Ray::new(p, l / dist, tnear, dist * (1.0 - 1e-4))
        })
        .collect();
    let to = points
        .iter()
        .map(|&p| Ray::new(p, light - p, 1e-4, 1.0 - 1e-4))
        .collect();
    let from = points
        .iter()
        .map(|&p| Ray::new(light, p - light, 1e-4, 1.0 - 1e-4))
        .collect();
    let stage_from = points
        .iter()
        .map(|&p| {
            let l = light - p;
            let dist = l.length();
            Ray::new(light, -(l / dist), dist * 1e-4, dist - tnear)
        })
        .collect();
    vec![
        ("unit, to the light", stage),
        ("to the light", to),
        ("from the light", from),
        ("unit, from the light (the trace stage's)", stage_from),
    ]
}

#[test]
fn shadow_packets_from_surface_points() {
    let mut rng = Rng(31);
    let tris = shadowed_sphere(&mut rng);
    let bvh = Bvh::build(&tris, &BvhSettings::default());
    // Surface points of two tiles (not all pixels hit: packets of uneven size).
    let mut points = surface_points(
        &bvh,
        &camera(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO, 0.5, 16, 16),
    );
    points.truncate(MAX_PACKET - 3);
    let side = surface_points(
        &bvh,
        &camera(Vec3::new(4.0, 1.0, -1.0), Vec3::ZERO, 0.6, 8, 8),
    );
    for light in [Vec3::new(3.0, 4.0, -5.0), Vec3::new(0.2, -0.1, -1.7)] {
        for pts in [&points, &side] {
            let batches = shadow_rays(pts, light, 1e-3);
            let counts = check_all(&tris, &batches);
            for ((name, rays), c) in batches.iter().zip(&counts) {
                assert!(
                    0 < c.occluded && c.occluded < rays.len(),
                    "{name}, light {light}: {} of {} occluded",
                    c.occluded,
                    rays.len()
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Two levels.

/// Instances of a few meshes and the flattened world-space soup.
struct World {
    tlas: Tlas,
    meshes: Vec<Vec<Triangle>>,
    /// Per instance: entity, world to object, mesh.
    placed: Vec<(Entity, Affine3A, usize)>,
    reference: BruteForce,
    /// For each reference triangle: (entity, triangle index in its mesh).
    owner: Vec<(Entity, u32)>,
}

impl World {
    /// `t` at which `ray` (world space) meets triangle `hit.prim` of `hit.entity`'s mesh, in
    /// that instance's object space.
    fn t_on(&self, ray: &Ray, hit: &Hit) -> Option<f32> {
        let &(_, object_from_world, m) = self.placed.iter().find(|p| p.0 == hit.entity)?;
        let tri = self.meshes[m].get(hit.prim as usize)?;
        watertight_t(&ray.transformed(&object_from_world), tri)
    }
}

/// Twelve instances of a sphere, a soup and a grid on a 4 x 3 lattice, 5 apart, rotated,
/// scaled (some non-uniformly, some mirrored); instance 10 repeats instance 0's placement
/// exactly (ties in `t` between entities) and instance 11 overlaps instance 1.
fn world(rng: &mut Rng) -> World {
    let (v, f) = icosphere(2, Vec3::ZERO, 1.0);
    let meshes = vec![corners(&v, &f), soup(rng, 150), {
        let g = grid(10);
        g.iter().map(|t| t.map(|p| p * 0.2 - Vec3::ONE)).collect()
    }];
    let blases: Vec<Arc<Bvh>> = meshes
        .iter()
        .map(|m| Arc::new(Bvh::build(m, &BvhSettings::default())))
        .collect();
    let mut instances = Vec::new();
    let mut reference = BruteForce::default();
    let (mut placed, mut owner) = (Vec::new(), Vec::new());
    let mut transforms = Vec::new();
    for k in 0..14u32 {
        let (m, world_from_object) = match k {
            10 => (0, transforms[0]),
            // Instances under the identity take the packet path that skips object space.
            12 => (1, Affine3A::IDENTITY),
            13 => (2, Affine3A::IDENTITY),
            11 => {
                let rotation = Quat::from_axis_angle(rng.unit(), rng.f32() * 6.0);
                let t: Affine3A = transforms[1];
                let shift = Affine3A::from_translation(Vec3::new(0.3, 0.2, 0.1));
                (1, shift * t * Affine3A::from_quat(rotation))
            }
            _ => {
                let scale = match k % 4 {
                    0 => Vec3::splat(1.5),
                    1 => Vec3::new(0.5, 2.0, 1.0),
                    2 => Vec3::new(-1.0, 1.0, 1.3),
                    _ => Vec3::new(1.0, 0.7, -0.3),
                };
                let rotation = Quat::from_axis_angle(rng.unit(), rng.f32() * 6.0);
                let translation = Vec3::new((k % 4) as f32 * 5.0, (k / 4) as f32 * 5.0, rng.f32());
                let m = Affine3A::from_scale_rotation_translation(scale, rotation, translation);
                ((k % 3) as usize, m)
            }
        };
        transforms.push(world_from_object);
        let entity = Entity::from_raw_u32(100 + k).expect("a valid entity index");
        instances.push(Instance::new(
            world_from_object,
            &blases[m].bounds(),
            m as u32,
            entity,
        ));
        placed.push((entity, world_from_object.inverse(), m));
        reference.push_transformed(&meshes[m], &world_from_object);
        owner.extend((0..meshes[m].len() as u32).map(|i| (entity, i)));
    }
    let tlas = Tlas::build(&instances, blases);
    // The object-space rays of the check must be the traversal's: the same inverse.
    for inst in tlas.instances() {
        let p = placed.iter_mut().find(|p| p.0 == inst.entity);
        p.expect("every instance placed").1 = inst.object_from_world;
    }
    World {
        tlas,
        meshes,
        placed,
        reference,
        owner,
    }
}

/// Checks the packet path of `w.tlas` on `rays` against its single-ray path exactly
/// (entity and triangle equal unless the packet's triangle lies on the ray at the same
/// `t`) and against brute force over the flattened scene (`t` within 1e-4).
fn check_tlas(w: &World, rays: &[Ray]) -> Result<Counts, String> {
    let a = answers(&w.tlas, rays)?;
    let mut s = TraversalStats::default();
    for (i, ray) in rays.iter().enumerate() {
        let (got, single) = (a.many[i], a.single[i]);
        let want = w.reference.intersect(ray, &mut s);
        let at = |e: String| format!("ray {i} of {}: {e}", rays.len());
        if a.many_occluded[i] != a.single_occluded[i] {
            return Err(at(format!(
                "{ray:?}: occluded_many {} vs occluded {}",
                a.many_occluded[i], a.single_occluded[i]
            )));
        }
        same_bits(ray, got, single).map_err(at)?;
        if let (Some(g), Some(s1)) = (got, single)
            && (g.entity, g.prim) != (s1.entity, s1.prim)
            && w.t_on(ray, &g).is_none_or(|t| !close(t, s1.t, 1e-5))
        {
            return Err(at(format!("{ray:?}: packet {g:?} vs {s1:?}, no tie")));
        }
        match (got, want) {
            (None, None) => {}
            (Some(g), Some(r)) => {
                let (entity, prim) = w.owner[r.prim as usize];
                if !close(g.t, r.t, 1e-4)
                    || (g.entity, g.prim) != (entity, prim)
                        && w.t_on(ray, &g).is_none_or(|t| !close(t, r.t, 1e-4))
                {
                    return Err(at(format!(
                        "{ray:?}: packet {g:?} vs brute force {r:?} ({entity:?}, {prim})"
                    )));
                }
            }
            (g, r) => return Err(at(format!("{ray:?}: packet {g:?} vs brute force {r:?}"))),
        }
        if a.single_occluded[i] != want.is_some() {
            return Err(at(format!("{ray:?}: occluded, brute force {want:?}")));
        }
    }
    Ok(Counts {
        hits: a.single.iter().filter(|h| h.is_some()).count(),
        occluded: a.single_occluded.iter().filter(|&&o| o).count(),
    })
}

/// Packets over [`world`]: the whole lattice in one tile, the duplicated instance, random
/// rays, rays from inside an instance, axis-parallel ones, shadow rays to a light.
fn world_packets(w: &World, rng: &mut Rng) -> Vec<(&'static str, Vec<Ray>)> {
    let center = Vec3::new(7.5, 5.0, 0.0);
    let lattice = camera(center - 30.0 * Vec3::Z, center, 0.8, 16, 16);
    let random = (0..300)
        .map(|i| {
            let o = center + 20.0 * rng.unit();
            let target = Vec3::new(
                rng.f32() * 17.0 - 1.0,
                rng.f32() * 12.0 - 1.0,
                rng.f32() * 2.0 - 1.0,
            );
            let tfar = if i % 5 == 0 {
                rng.f32() * 25.0
            } else {
                f32::INFINITY
            };
            Ray::new(o, (target - o) * (0.5 + rng.f32()), 0.0, tfar)
        })
        .collect();
    let inside = w.tlas.instances()[3].world_bounds.center();
    let points = surface_points(&w.tlas, &lattice);
    let mut out = vec![
        ("16x16 over the lattice", lattice),
        (
            "8x8 on the duplicated instance",
            camera(Vec3::new(0.5, 0.5, -8.0), Vec3::ZERO, 0.4, 8, 8),
        ),
        ("random, two packets", random),
        (
            "every octant from inside an instance",
            (0..256)
                .map(|_| Ray::infinite(inside, rng.unit()))
                .collect(),
        ),
        (
            "axis-parallel between instances",
            axis_parallel(Vec3::new(5.1, 4.9, 0.2)),
        ),
        ("axis-parallel inside an instance", axis_parallel(inside)),
    ];
    out.extend(shadow_rays(&points, Vec3::new(7.0, 6.0, -12.0), 1e-3));
    out
}

#[test]
fn two_level_packets_match_single_rays_and_the_flattened_scene() {
    let mut rng = Rng(51);
    let w = world(&mut rng);
    w.tlas.validate().unwrap();
    assert_eq!(w.tlas.instances().len(), 14);
    let batches = world_packets(&w, &mut rng);
    for (name, rays) in &batches {
        let c = check_tlas(&w, rays).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(c.hits > 0 || c.occluded > 0, "{name}: nothing hit");
        if *name == "16x16 over the lattice" {
            assert!(c.hits < rays.len(), "{name}: rays between instances miss");
        }
    }
}

// ---------------------------------------------------------------------------------------
// Inactive rays, empty structures.

/// An inactive copy of `r` of kind `k`: `tfar = -inf`, `tnear > tfar`, the empty range
/// `(t, t]` at its own hit `t`, a NaN `tfar`, `tnear = tfar = inf`.
fn hole(r: &Ray, k: usize, own_t: Option<f32>) -> Ray {
    let mut h = *r;
    match k % 5 {
        0 => h.tfar = f32::NEG_INFINITY,
        1 => (h.tnear, h.tfar) = (6.0, 2.0),
        2 => {
            let t = own_t.unwrap_or(4.0);
            (h.tnear, h.tfar) = (t, t);
        }
        3 => h.tfar = f32::NAN,
        _ => (h.tnear, h.tfar) = (f32::INFINITY, f32::INFINITY),
    }
    h
}

/// Checks that `live` traced with inactive rays mixed in (after every second ray, and as
/// the only company of one ray) reports for the live rays what they report alone, and
/// nothing for the inactive ones; and that a packet of inactive rays reports nothing.
fn check_holes(
    accel: &impl Intersector,
    live: &[Ray],
    tie: impl Fn(&Ray, &Hit, &Hit) -> bool,
) -> Result<(), String> {
    let alone = answers(accel, live)?;
    let (mut mixed, mut is_live) = (Vec::new(), Vec::new());
    for (i, r) in live.iter().enumerate() {
        mixed.push(*r);
        is_live.push(Some(i));
        if i % 2 == 0 {
            mixed.push(hole(r, i / 2, alone.single[i].map(|h| h.t)));
            is_live.push(None);
        }
    }
    let a = answers(accel, &mixed)?;
    for (j, ray) in mixed.iter().enumerate() {
        let (got, occ) = (a.many[j], a.many_occluded[j]);
        let at = |e: String| format!("ray {j} of {}: {e}", mixed.len());
        match is_live[j] {
            None => {
                if got.is_some() || occ || a.single[j].is_some() || a.single_occluded[j] {
                    return Err(at(format!(
                        "inactive {ray:?}: {got:?} / {occ}, single {:?} / {}",
                        a.single[j], a.single_occluded[j]
                    )));
                }
            }
            Some(i) => {
                let want = alone.many[i];
                same_bits(ray, got, want).map_err(at)?;
                same_bits(ray, got, alone.single[i]).map_err(at)?;
                if let (Some(g), Some(w)) = (got, want)
                    && (g.prim, g.entity) != (w.prim, w.entity)
                    && !tie(ray, &g, &w)
                {
                    return Err(at(format!("{ray:?}: {g:?} with holes, {w:?} without")));
                }
                if occ != alone.many_occluded[i] || occ != alone.single_occluded[i] {
                    return Err(at(format!("{ray:?}: occluded {occ} with holes")));
                }
            }
        }
    }
    // One live ray among inactive ones (the packet's lone ray from the root on).
    let lone = live.len() / 2;
    let mut one: Vec<Ray> = (0..20).map(|k| hole(&live[lone], k, None)).collect();
    one.insert(7, live[lone]);
    let a = answers(accel, &one)?;
    same_bits(&live[lone], a.many[7], alone.single[lone])?;
    if a.many_occluded[7] != alone.single_occluded[lone] {
        return Err(format!(
            "lone {:?}: occluded {}",
            live[lone], a.many_occluded[7]
        ));
    }
    // Inactive rays only.
    let none: Vec<Ray> = (0..40)
        .map(|k| hole(&live[k % live.len()], k, None))
        .collect();
    let a = answers(accel, &none)?;
    if a.many.iter().any(Option::is_some) || a.many_occluded.iter().any(|&o| o) {
        return Err("a packet of inactive rays reports a hit".into());
    }
    if [one.len(), none.len()].iter().any(|&n| n < MIN_PACKET) {
        return Err("the batches are packets".into());
    }
    Ok(())
}

#[test]
fn inactive_rays_report_nothing_and_leave_the_others_alone() {
    let mut rng = Rng(61);
    let mut tris = sphere();
    tris.extend(soup(&mut rng, 200));
    let mut live = camera(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO, 0.7, 16, 8);
    live.extend(axis_parallel(Vec3::new(0.1, 0.2, -0.3)));
    for settings in all_settings() {
        let bvh = Bvh::build(&tris, &settings);
        let tie = |ray: &Ray, g: &Hit, w: &Hit| {
            check_closest(&tris, ray, Some(*g), Some(*w), t_on(settings.triangle_test)).is_ok()
        };
        check_holes(&bvh, &live, tie).unwrap_or_else(|e| panic!("{settings:?}: {e}"));
    }
    let w = world(&mut rng);
    let center = Vec3::new(7.5, 5.0, 0.0);
    let live = camera(center - 30.0 * Vec3::Z, center, 0.8, 16, 8);
    let tie = |ray: &Ray, g: &Hit, h: &Hit| w.t_on(ray, g).is_some_and(|t| close(t, h.t, 1e-5));
    check_holes(&w.tlas, &live, tie).unwrap_or_else(|e| panic!("two levels: {e}"));
}

#[test]
fn empty_structures_answer_every_packet_ray() {
    let rays = camera(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO, 0.5, 8, 4);
    for settings in all_settings() {
        let a = answers(&Bvh::build(&[], &settings), &rays).unwrap();
        assert!(a.many.iter().all(Option::is_none) && a.many_occluded.iter().all(|&o| !o));
    }
    let a = answers(&Tlas::empty(), &rays).unwrap();
    assert!(a.many.iter().all(Option::is_none) && a.many_occluded.iter().all(|&o| !o));
}

// ---------------------------------------------------------------------------------------
// SIMD levels.

/// Everything a batch reports through the packet path, bit for bit.
type Digest = (Vec<Option<(u32, u32, u32, u32, Entity)>>, Vec<bool>);

fn digest(accel: &impl Intersector, rays: &[Ray]) -> Digest {
    let mut s = TraversalStats::default();
    let mut hits = vec![None; rays.len()];
    let mut occ = vec![false; rays.len()];
    accel.intersect_many(rays, &mut hits, &mut s);
    accel.occluded_many(rays, &mut occ, &mut s);
    let bits = |h: Hit| {
        (
            h.t.to_bits(),
            h.u.to_bits(),
            h.v.to_bits(),
            h.prim,
            h.entity,
        )
    };
    (hits.into_iter().map(|h| h.map(bits)).collect(), occ)
}

#[test]
fn every_simd_level_reports_the_same_hits() {
    /// Puts the level back to the best available however the test ends.
    struct Restore;
    impl Drop for Restore {
        fn drop(&mut self) {
            set_simd_level(None);
        }
    }
    let _restore = Restore;

    let mut rng = Rng(71);
    let mut tris = shadowed_sphere(&mut rng);
    tris.extend(soup(&mut rng, 200));
    tris.extend(
        grid(6)
            .iter()
            .map(|t| t.map(|p| p * 0.25 - Vec3::splat(0.75))),
    );
    let mut batches = packets();
    let points = surface_points(
        &Bvh::build(&tris, &BvhSettings::default()),
        &camera(Vec3::new(0.0, 0.0, -5.0), Vec3::ZERO, 0.5, 16, 16),
    );
    batches.extend(shadow_rays(&points, Vec3::new(3.0, 4.0, -5.0), 1e-3));
    let holed: Vec<Ray> = batches[1]
        .1
        .iter()
        .enumerate()
        .map(|(i, r)| {
            // Every kind of hole but `tfar = -inf` (see
            // `rays_with_tfar_minus_infinity_are_not_occluded`).
            if i % 3 == 0 {
                hole(r, 1 + i / 3 % 4, None)
            } else {
                *r
            }
        })
        .collect();
    batches.push(("16x16 with holes", holed));
    let random: Vec<Ray> = (0..200)
        .map(|_| Ray::infinite(2.0 * rng.unit(), rng.unit()))
        .collect();
    batches.push(("random", random));
    let refs: Vec<References> = batches
        .iter()
        .map(|(_, rays)| References::new(&tris, rays))
        .collect();
    let bvhs: Vec<(BvhSettings, Bvh)> = all_settings()
        .into_iter()
        .map(|s| (s, Bvh::build(&tris, &s)))
        .collect();
    let w = world(&mut rng);
    let world_batches = world_packets(&w, &mut rng);

    let mut first: Option<(SimdLevel, Vec<Digest>)> = None;
    let mut used = Vec::new();
    for level in [SimdLevel::Baseline, SimdLevel::Avx2, SimdLevel::Avx512] {
        let now = set_simd_level(Some(level));
        assert!(now <= level, "{level:?} capped to {now:?}");
        if now != level {
            eprintln!(
                "{level:?} is not available on this CPU: its copy is not tested here (capped to {now:?})"
            );
        }
        assert_eq!(simd_level(), now);
        used.push(now);
        // At every level: the packet path against single rays and brute force...
        let mut run = Vec::new();
        for (settings, bvh) in &bvhs {
            for (k, (name, rays)) in batches.iter().enumerate() {
                check_bvh(&tris, bvh, rays, refs[k].of(settings.triangle_test))
                    .unwrap_or_else(|e| panic!("{now:?}, {settings:?}, {name}: {e}"));
                run.push(digest(bvh, rays));
            }
        }
        for (name, rays) in &world_batches {
            check_tlas(&w, rays).unwrap_or_else(|e| panic!("{now:?}, two levels, {name}: {e}"));
            run.push(digest(&w.tlas, rays));
        }
        // ...and bit for bit what the first level reported.
        match &first {
            None => first = Some((now, run)),
            Some((base, want)) => {
                assert_eq!(run.len(), want.len());
                for (k, (g, w)) in run.iter().zip(want).enumerate() {
                    let bad = (0..g.0.len()).find(|&i| g.0[i] != w.0[i] || g.1[i] != w.1[i]);
                    assert!(
                        bad.is_none(),
                        "batch {k}, ray {bad:?}: {now:?} reports {:?} / {:?}, {base:?} {:?} / {:?}",
                        bad.map(|i| g.0[i]),
                        bad.map(|i| g.1[i]),
                        bad.map(|i| w.0[i]),
                        bad.map(|i| w.1[i]),
                    );
                }
            }
        }
    }
    assert_eq!(
        used[0],
        SimdLevel::Baseline,
        "the fallback is always available"
    );
    assert_eq!(
        *used.last().expect("three levels"),
        crate::detected_simd_level()
    );
}

/// A top level of one instance under the identity (the path that skips the top level)
/// answers as the object's own BVH does, with the instance's entity.
#[test]
fn a_lone_identity_instance_answers_as_its_bvh() {
    let tris = sphere();
    let bvh = Arc::new(Bvh::build(&tris, &BvhSettings::default()));
    let entity = Entity::from_raw_u32(7).expect("a valid entity index");
    let inst = Instance::new(Affine3A::IDENTITY, &bvh.bounds(), 0, entity);
    let tlas = Tlas::build(&[inst], vec![bvh.clone()]);
    for (name, rays) in packets() {
        let mut c = TraversalStats::default();
        let mut got = vec![None; rays.len()];
        tlas.intersect_many(&rays, &mut got, &mut c);
        let mut single = vec![None; rays.len()];
        tlas.intersect_each(&rays, &mut single, &mut c);
        let mut occ = vec![false; rays.len()];
        tlas.occluded_many(&rays, &mut occ, &mut c);
        for (i, r) in rays.iter().enumerate() {
            let want = bvh.intersect(r, &mut c);
            let bits = |h: Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim));
            assert_eq!(bits(got[i]), bits(want), "{name}: ray {i}");
            assert_eq!(bits(single[i]), bits(want), "{name}: ray {i} (single)");
            for h in got[i].iter().chain(&single[i]) {
                assert_eq!(h.entity, entity, "{name}: ray {i}");
            }
            assert_eq!(occ[i], bvh.occluded(r, &mut c), "{name}: ray {i} occluded");
        }
    }
}
