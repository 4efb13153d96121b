//! Scene and ray generators shared by the tests.

use glam::Vec3;
use kinetrace_engine::geometry::intersect_moller_trumbore;
use kinetrace_engine::{Hit, Ray, Triangle};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::{BvhSettings, TriangleTest};

/// Every preset with both leaf tests.
pub fn all_settings() -> Vec<BvhSettings> {
    let mut out = Vec::new();
    for s in [
        BvhSettings::fast(),
        BvhSettings::medium(),
        BvhSettings::high(),
    ] {
        for t in [TriangleTest::Watertight, TriangleTest::MollerTrumbore] {
            out.push(s.with_triangle_test(t));
        }
    }
    // Tiny parallel thresholds, so that the parallel paths run on small inputs too.
    let mut par = BvhSettings::medium();
    par.parallel_threshold = 2;
    par.parallel_binning_threshold = 0;
    out.push(par);
    out
}

fn coord() -> impl Strategy<Value = f32> {
    -10.0f32..10.0
}

fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A triangle: general, small, degenerate (two corners equal, collinear, a point), or lying
/// in one of a few shared planes (coplanar with others).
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

/// A soup of `len` triangles.
pub fn arb_triangles(len: core::ops::Range<usize>) -> impl Strategy<Value = Vec<Triangle>> {
    prop::collection::vec(arb_triangle(), len)
}

/// A ray: random, axis-parallel, or aimed at a point of the scene's range; over `[0, inf)`
/// or a random finite interval.
pub fn arb_ray() -> impl Strategy<Value = Ray> {
    let dir = prop_oneof![
        3 => point().prop_filter("non-zero", |d| d.length() > 1e-3),
        1 => (0..3usize, prop::bool::ANY).prop_map(|(a, s)| {
            let mut d = Vec3::ZERO;
            d[a] = if s { 1.0 } else { -1.0 };
            d
        }),
    ];
    let origin = (coord(), coord(), coord()).prop_map(|(x, y, z)| 1.5 * Vec3::new(x, y, z));
    let range = prop_oneof![
        3 => Just((0.0f32, f32::INFINITY)),
        1 => (0.0f32..5.0, 0.0f32..30.0).prop_map(|(a, b)| (a, a + b)),
    ];
    (origin, dir, range).prop_map(|(o, d, (tn, tf))| Ray::new(o, d, tn, tf))
}

/// Rays aimed at points inside the soup's triangles (so that most of them hit), plus
/// `arb_ray`s.
pub fn arb_rays_for(tris: &[Triangle], n: usize) -> impl Strategy<Value = Vec<Ray>> + use<> {
    let tris = tris.to_vec();
    let aimed =
        (point(), 0..tris.len().max(1), 0.0f32..1.0, 0.0f32..1.0).prop_map(move |(o, i, s, t)| {
            let [a, b, c] = tris[i % tris.len()];
            let (s, t) = if s + t > 1.0 {
                (1.0 - s, 1.0 - t)
            } else {
                (s, t)
            };
            let target = a + s * (b - a) + t * (c - a);
            let o = 2.0 * o;
            Ray::infinite(o, target - o)
        });
    prop::collection::vec(prop_oneof![2 => aimed, 1 => arb_ray()], n)
}

/// Brute-force closest hit with Möller–Trumbore, the reference for BVHs built for it.
pub fn brute_moller_trumbore(tris: &[Triangle], ray: &Ray) -> Option<Hit> {
    let mut tfar = ray.tfar;
    let mut best = None;
    for (i, t) in tris.iter().enumerate() {
        if let Some((th, u, v)) = intersect_moller_trumbore(ray.origin, ray.dir, ray.tnear, tfar, t)
        {
            tfar = th;
            best = Some(Hit::soup(th, u, v, i as u32));
        }
    }
    best
}

/// `a` and `b` within `rel` relative difference.
pub fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-30)
}

/// The shared seeded generator (splitmix64).
pub use kinetrace_engine::testing::Rng;

/// A closed icosphere of radius `r` around `c`, subdivided `levels` times: vertices and
/// faces (shared vertices, consistent outward winding).
pub fn icosphere(levels: u32, c: Vec3, r: f32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut split = |a: u32, b: u32, v: &mut Vec<Vec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (
                split(a, b, &mut v),
                split(b, c, &mut v),
                split(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v.into_iter().map(|p| c + r * p).collect(), f)
}

/// A soup as indexed vertices and faces (three vertices a triangle, in order), for the
/// indexed update.
pub fn indexed_soup(tris: &[Triangle]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v = tris.iter().flatten().copied().collect();
    let f = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    (v, f)
}

/// Corners of indexed faces.
pub fn corners(v: &[Vec3], f: &[[u32; 3]]) -> Vec<Triangle> {
    f.iter().map(|t| t.map(|i| v[i as usize])).collect()
}

/// True when `hit` is one of Möller–Trumbore's false positives: on a (nearly) collinear
/// triangle the determinant is rounding noise rather than zero, and the "hit" lies off the
/// triangle, outside its box. Brute force reports such hits wherever they fall; a BVH only
/// where the ray also enters the triangle's box, so the comparison skips these rays.
pub fn off_triangle(tris: &[Triangle], ray: &Ray, hit: Option<Hit>) -> bool {
    hit.is_some_and(|h| {
        let b = kinetrace_engine::Aabb::from_points(tris[h.prim as usize]);
        let pad = 1e-3 * (1.0 + b.diagonal());
        let p = ray.at(h.t);
        !(p.cmpge(b.min - pad).all() && p.cmple(b.max + pad).all())
    })
}

/// A proptest runner with a fixed seed and no failure persistence.
pub fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

/// A pinhole camera's `w x h` tile from `eye` towards `target`, `fov` radians across:
/// unnormalised directions `forward + x right + y up`.
pub fn camera(eye: Vec3, target: Vec3, fov: f32, w: usize, h: usize) -> Vec<Ray> {
    let f = (target - eye).normalize();
    let right = f
        .cross(if f.y.abs() < 0.9 { Vec3::Y } else { Vec3::X })
        .normalize();
    let up = right.cross(f);
    let half = (0.5 * fov).tan();
    let s = |k: usize, n: usize| ((k as f32 + 0.5) / n as f32 * 2.0 - 1.0) * half;
    (0..h)
        .flat_map(|y| (0..w).map(move |x| Ray::infinite(eye, f + s(x, w) * right + s(y, h) * up)))
        .collect()
}
