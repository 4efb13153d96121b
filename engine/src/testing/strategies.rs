//! The seeded proptest runner and the strategies of random soups and rays.

use glam::Vec3;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::{Ray, Triangle};

/// The seed of every [`runner`]: the same cases in every crate and on every run.
pub const SEED: [u8; 32] = [7; 32];

/// A proptest runner of `cases` cases, seeded with [`SEED`] (ChaCha), without failure
/// persistence.
pub fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &SEED),
    )
}

/// A coordinate of the scenes' range, `[-10, 10)`.
pub fn coord() -> impl Strategy<Value = f32> {
    -10.0f32..10.0
}

/// A point of the scenes' range, `[-10, 10)^3`.
pub fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A triangle: general, small, degenerate (two corners equal, collinear, a point), lying in
/// one of a few shared axis planes (coplanar with others; where split planes and cell
/// boundaries go), or with integer corners in such a plane (edges and corners exactly on
/// other triangles' planes).
pub fn arb_triangle() -> impl Strategy<Value = Triangle> {
    prop_oneof![
        4 => (point(), point(), point()).prop_map(|(a, b, c)| [a, b, c]),
        3 => (point(), point(), point()).prop_map(|(a, b, c)| [a, a + 0.1 * (b - a), a + 0.1 * (c - a)]),
        1 => (point(), point()).prop_map(|(a, b)| [a, b, b]),
        1 => (point(), point(), 0.0f32..1.0).prop_map(|(a, b, s)| [a, b, a + s * (b - a)]),
        1 => point().prop_map(|a| [a, a, a]),
        3 => (0..3usize, -2i32..3, point(), point(), point()).prop_map(|(axis, k, a, b, c)| {
            let mut t = [a, b, c];
            for p in &mut t {
                p[axis] = k as f32;
            }
            t
        }),
        1 => (0..3usize, -2i32..3, -3i32..3, -3i32..3).prop_map(|(axis, k, x, y)| {
            let mut t = [Vec3::ZERO; 3];
            for (i, p) in t.iter_mut().enumerate() {
                p[axis] = k as f32;
                p[(axis + 1) % 3] = (x + (i == 1) as i32 * 2) as f32;
                p[(axis + 2) % 3] = (y + (i == 2) as i32 * 2) as f32;
            }
            t
        }),
    ]
}

/// A soup of [`arb_triangle`]s, its length in `len`.
pub fn arb_triangles(len: core::ops::Range<usize>) -> impl Strategy<Value = Vec<Triangle>> {
    prop::collection::vec(arb_triangle(), len)
}

/// A ray: random, axis-parallel, or with one zero direction component; from a random origin
/// or one in an integer axis plane; over `[0, inf)` or a random finite interval.
pub fn arb_ray() -> impl Strategy<Value = Ray> {
    let dir = prop_oneof![
        3 => point().prop_filter("non-zero", |d| d.length() > 1e-3),
        1 => (0..3usize, prop::bool::ANY).prop_map(|(a, s)| {
            let mut d = Vec3::ZERO;
            d[a] = if s { 1.0 } else { -1.0 };
            d
        }),
        1 => (0..3usize, point()).prop_filter_map("non-zero", |(a, mut d)| {
            d[a] = 0.0;
            (d.length() > 1e-3).then_some(d)
        }),
    ];
    let origin = prop_oneof![
        3 => point().prop_map(|p| 1.5 * p),
        1 => (point(), 0..3usize, -2i32..3).prop_map(|(mut p, a, k)| { p[a] = k as f32; p }),
    ];
    let range = prop_oneof![
        3 => Just((0.0f32, f32::INFINITY)),
        1 => (0.0f32..5.0, 0.0f32..30.0).prop_map(|(a, b)| (a, a + b)),
    ];
    (origin, dir, range).prop_map(|(o, d, (tn, tf))| Ray::new(o, d, tn, tf))
}

/// `n` rays: two parts aimed (over `[0, inf)`) at points inside the soup's triangles, so
/// that most of them hit, one part [`arb_ray`]s. For an empty soup the aimed rays run along
/// `+x` from random points.
pub fn arb_rays_for(tris: &[Triangle], n: usize) -> impl Strategy<Value = Vec<Ray>> + use<> {
    let tris = tris.to_vec();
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
            let target = a + s * (b - a) + t * (c - a);
            let o = 2.0 * o;
            Ray::infinite(o, target - o)
        });
    prop::collection::vec(prop_oneof![2 => aimed, 1 => arb_ray()], n)
}
