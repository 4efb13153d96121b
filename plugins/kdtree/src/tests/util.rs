//! Scene and ray generators and comparisons shared by the tests.

use glam::Vec3;
use kinetrace_engine::geometry::{WatertightRay, intersect_watertight};
use kinetrace_engine::{Hit, Ray, Triangle};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

use crate::{KdMode, KdSettings};

/// Every build: exact, approximate (few samples, so the sampled path runs on small soups),
/// lazy of both, without clipping, and with tiny parallel and lazy thresholds.
pub fn all_settings() -> Vec<KdSettings> {
    let approx = KdSettings {
        mode: KdMode::Approximate { samples: 4 },
        exact_below: 6,
        ..KdSettings::exact()
    };
    let mut par = KdSettings::exact();
    par.parallel_threshold = 2;
    let lazy_small = KdSettings {
        lazy_below: 8,
        ..KdSettings::exact().with_lazy(true)
    };
    vec![
        KdSettings::exact(),
        approx,
        KdSettings::approximate(),
        KdSettings::exact().with_lazy(true),
        lazy_small,
        KdSettings {
            lazy_below: 8,
            ..approx.with_lazy(true)
        },
        KdSettings {
            clip: false,
            ..KdSettings::exact()
        },
        KdSettings {
            clip: false,
            ..approx
        },
        par,
    ]
}

fn coord() -> impl Strategy<Value = f32> {
    -10.0f32..10.0
}

fn point() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A triangle: general, small, degenerate (two corners equal, collinear, a point), or lying
/// in one of a few shared axis-aligned planes (where split planes go).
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
            // Integer corners: edges and corners exactly on other triangles' planes.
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

/// A soup of `len` triangles.
pub fn arb_triangles(len: core::ops::Range<usize>) -> impl Strategy<Value = Vec<Triangle>> {
    prop::collection::vec(arb_triangle(), len)
}

/// A ray: random, axis-parallel (in integer planes too), or with zero components; over
/// `[0, inf)` or a random finite interval.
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

/// `a` and `b` within `rel` relative difference.
pub fn close(a: f32, b: f32, rel: f32) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-30)
}

/// Checks a closest hit against the reference: same hit or miss, the same `t` bit for bit,
/// and the same triangle unless the reported one ties in `t` (the test gives it the same
/// `t`).
pub fn check_closest(
    tris: &[Triangle],
    ray: &Ray,
    got: Option<Hit>,
    want: Option<Hit>,
) -> Result<(), String> {
    match (got, want) {
        (None, None) => Ok(()),
        (Some(g), Some(w)) => {
            if g.t.to_bits() != w.t.to_bits() {
                return Err(format!(
                    "{ray:?}: t {} (prim {}) vs reference {} (prim {})",
                    g.t, g.prim, w.t, w.prim
                ));
            }
            if g.prim != w.prim {
                let wr = WatertightRay::new(ray.origin, ray.dir, ray.tnear, ray.tfar);
                let tg = intersect_watertight(&wr, &tris[g.prim as usize]).map(|h| h.0);
                if tg.is_none_or(|t| !close(t, w.t, 1e-6)) {
                    return Err(format!(
                        "{ray:?}: prim {} vs reference {} (no tie: {tg:?})",
                        g.prim, w.prim
                    ));
                }
            }
            Ok(())
        }
        (g, w) => Err(format!("{ray:?}: got {g:?}, reference {w:?}")),
    }
}

/// The shared seeded generator (splitmix64).
pub use kinetrace_engine::testing::Rng;

/// A closed UV sphere of radius `r` around `c`: `n` rings of `2n` quads.
pub fn sphere(n: usize, c: Vec3, r: f32) -> Vec<Triangle> {
    let p = |i: usize, j: usize| {
        let th = core::f32::consts::PI * i as f32 / n as f32;
        let ph = core::f32::consts::PI * j as f32 / n as f32;
        c + r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin())
    };
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..2 * n {
            let (a, b, cc, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
            out.push([a, b, cc]);
            out.push([a, cc, d]);
        }
    }
    out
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
