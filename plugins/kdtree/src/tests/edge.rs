//! Degenerate scenes and rays, the SAH tree against a spatial-median tree, and the build
//! statistics.

use glam::Vec3;
use kinetrace_engine::{Intersector, Ray, TraversalStats, Triangle};

use super::brute::check_scene;
use super::packet::check_packets;
use super::util::{Rng, all_settings, uv_sphere};
use crate::build::Strategy;
use crate::{KdSettings, KdTree};

/// Rays from every side and from inside `around`, with axis-parallel, zero-component and
/// in-plane directions, plus rays aimed at the soup's corners.
fn rays_for(tris: &[Triangle], rng: &mut Rng, n: usize) -> Vec<Ray> {
    let b = kinetrace_engine::Aabb::from_points(tris.iter().flatten().copied());
    let (c, r) = if b.is_empty() {
        (Vec3::ZERO, 1.0)
    } else {
        (b.center(), 0.6 * b.diagonal().max(1e-3))
    };
    let mut out = Vec::new();
    for i in 0..n {
        let o = c + r * rng.cube() * if i % 3 == 0 { 0.5 } else { 2.0 };
        let target = if tris.is_empty() {
            c
        } else {
            let t = tris[rng.next_u64() as usize % tris.len()];
            let (s, u) = (rng.f32(), rng.f32());
            let (s, u) = if s + u > 1.0 {
                (1.0 - s, 1.0 - u)
            } else {
                (s, u)
            };
            t[0] + s * (t[1] - t[0]) + u * (t[2] - t[0])
        };
        let mut d = target - o;
        match i % 5 {
            1 => d[i % 3] = 0.0,
            2 => {
                let a = i % 3;
                d = Vec3::ZERO;
                d[a] = if i % 2 == 0 { 1.0 } else { -1.0 };
            }
            _ => {}
        }
        if d.length() < 1e-6 {
            d = Vec3::X;
        }
        out.push(Ray::infinite(o, d));
        // The same ray in a plane the triangles' corners define.
        let mut o2 = o;
        o2[i % 3] = target[i % 3];
        let mut d2 = d;
        d2[i % 3] = 0.0;
        if d2.length() > 1e-6 {
            out.push(Ray::infinite(o2, d2));
        }
    }
    out
}

/// Single rays against brute force (with `validate`) and packets against single rays, for
/// every build.
fn check_rays(tris: &[Triangle], rays: &[Ray]) {
    for s in all_settings() {
        check_scene(tris, rays, &s).unwrap();
        check_packets(tris, &KdTree::build(tris, &s), rays).unwrap();
    }
}

fn check_all(tris: &[Triangle], seed: u64) {
    check_rays(tris, &rays_for(tris, &mut Rng(seed), 300));
}

#[test]
fn an_empty_soup_hits_nothing() {
    let kd = KdTree::build(&[], &KdSettings::default());
    let mut s = TraversalStats::default();
    assert!(
        kd.intersect(&Ray::infinite(Vec3::ZERO, Vec3::X), &mut s)
            .is_none()
    );
    assert!(!kd.occluded(&Ray::infinite(Vec3::ZERO, Vec3::X), &mut s));
    assert!(kd.bounds().is_empty());
    kd.validate().unwrap();
    assert_eq!(kd.stats().primitives, 0);
}

#[test]
fn every_triangle_the_same() {
    let t = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.3),
        Vec3::new(0.2, 1.0, -0.4),
    ];
    check_all(&vec![t; 200], 1);
}

#[test]
fn a_flat_scene_with_one_axis_of_zero_extent() {
    let mut rng = Rng(2);
    let tris: Vec<Triangle> = (0..300)
        .map(|_| {
            let a = rng.cube() * 5.0;
            let mut t = [a, a + rng.cube(), a + rng.cube()];
            for p in &mut t {
                p.y = 1.5;
            }
            t
        })
        .collect();
    check_all(&tris, 3);
}

#[test]
fn one_huge_triangle_among_many_small_ones() {
    let mut rng = Rng(4);
    let mut tris: Vec<Triangle> = (0..400)
        .map(|_| {
            let a = rng.cube() * 3.0;
            [a, a + 0.1 * rng.cube(), a + 0.1 * rng.cube()]
        })
        .collect();
    tris.push([
        Vec3::new(-100.0, -100.0, 0.5),
        Vec3::new(100.0, -100.0, -0.5),
        Vec3::new(0.0, 100.0, 0.0),
    ]);
    check_all(&tris, 5);
}

#[test]
fn a_teapot_in_a_stadium() {
    let mut tris = uv_sphere(12, Vec3::new(30.0, 2.0, -40.0), 0.05);
    // The stadium: a floor and four far walls.
    let s = 500.0;
    let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| [[a, b, c], [a, c, d]];
    tris.extend(quad(
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 0.0, s),
        Vec3::new(-s, 0.0, s),
    ));
    tris.extend(quad(
        Vec3::new(-s, 0.0, -s),
        Vec3::new(s, 0.0, -s),
        Vec3::new(s, 80.0, -s),
        Vec3::new(-s, 80.0, -s),
    ));
    tris.extend(quad(
        Vec3::new(-s, 0.0, s),
        Vec3::new(s, 0.0, s),
        Vec3::new(s, 80.0, s),
        Vec3::new(-s, 80.0, s),
    ));
    let kd = KdTree::build(&tris, &KdSettings::default());
    let st = kd.build_stats();
    assert!(
        st.empty_leaves > 0 && st.depth > 10,
        "empty space is cut off around the teapot: {st:?}"
    );
    let mut rng = Rng(6);
    let mut rays = rays_for(&tris, &mut rng, 200);
    // Rays from the stands at the teapot.
    for _ in 0..200 {
        let o = Vec3::new(0.0, 20.0, 300.0) + 50.0 * rng.cube();
        let t = Vec3::new(30.0, 2.0, -40.0) + 0.06 * rng.cube();
        rays.push(Ray::infinite(o, t - o));
    }
    check_rays(&tris, &rays);
}

#[test]
fn rays_parallel_to_and_lying_in_split_planes() {
    // A grid of axis-aligned unit squares: split planes fall on the integer planes.
    let mut tris = Vec::new();
    for i in -3i32..3 {
        for j in -3..3 {
            for axis in 0..3 {
                let mut q = [Vec3::ZERO; 4];
                for (k, p) in q.iter_mut().enumerate() {
                    p[axis] = (i + j).rem_euclid(3) as f32 - 1.0;
                    p[(axis + 1) % 3] = (i + (k == 1 || k == 2) as i32) as f32;
                    p[(axis + 2) % 3] = (j + (k >= 2) as i32) as f32;
                }
                tris.push([q[0], q[1], q[2]]);
                tris.push([q[0], q[2], q[3]]);
            }
        }
    }
    let mut rays = Vec::new();
    for a in 0..3 {
        for k in -4..=4 {
            for m in -4..=4 {
                let mut o = Vec3::splat(-7.0);
                o[(a + 1) % 3] = k as f32 * 0.5;
                o[(a + 2) % 3] = m as f32 * 0.5;
                let mut d = Vec3::ZERO;
                d[a] = 1.0;
                rays.push(Ray::infinite(o, d));
                rays.push(Ray::infinite(-o, -d));
                let mut d2 = d;
                d2[(a + 1) % 3] = 0.3;
                rays.push(Ray::infinite(o, d2));
            }
        }
    }
    check_rays(&tris, &rays);
}

#[test]
fn the_sah_tree_costs_no_more_than_a_median_tree() {
    let mut rng = Rng(7);
    let mut tris = uv_sphere(20, Vec3::ZERO, 1.0);
    tris.extend(uv_sphere(6, Vec3::new(5.0, 0.0, 0.0), 0.2));
    for _ in 0..300 {
        let a = Vec3::new(-8.0, -3.0, -3.0) + rng.cube();
        tris.push([a, a + 0.05 * rng.cube(), a + 0.05 * rng.cube()]);
    }
    let exact = KdTree::build(&tris, &KdSettings::default());
    let median = KdTree::build_with(&tris, &KdSettings::default(), Some(Strategy::Median));
    let approx = KdTree::build(&tris, &KdSettings::approximate());
    median.validate().unwrap();
    exact.validate().unwrap();
    let (e, m, a) = (
        exact.build_stats(),
        median.build_stats(),
        approx.build_stats(),
    );
    assert!(e.sah_cost < m.sah_cost, "exact {e:?} vs median {m:?}");
    assert!(
        a.sah_cost < m.sah_cost && a.sah_cost < 1.15 * e.sah_cost,
        "approximate {a:?} vs exact {e:?}"
    );
    let leaf_only = tris.len() as f32 * KdSettings::default().intersection_cost;
    assert!(e.sah_cost < 0.1 * leaf_only, "{e:?}");
    assert!(e.depth <= KdSettings::default().depth_limit(tris.len()));
}

#[test]
fn build_statistics_add_up() {
    let tris = uv_sphere(16, Vec3::ZERO, 1.0);
    let kd = KdTree::build(&tris, &KdSettings::default());
    let s = kd.build_stats();
    assert_eq!(s.leaves, s.inner_nodes + 1, "{s:?}");
    assert_eq!(kd.stats().nodes, kd.nodes().len());
    assert!(s.references >= tris.len() && s.refs_per_leaf > 0.5, "{s:?}");
    let lazy = KdTree::build(
        &tris,
        &KdSettings {
            lazy_below: 64,
            ..KdSettings::lazy()
        },
    );
    let before = lazy.build_stats();
    assert!(before.unbuilt > 0, "{before:?}");
    let mut st = TraversalStats::default();
    lazy.intersect(&Ray::infinite(Vec3::new(0.0, 0.0, -5.0), Vec3::Z), &mut st);
    let (built, total) = lazy.lazy_subtrees();
    assert!(
        built >= 1 && built < total,
        "one ray builds only what it reaches: {built} of {total}"
    );
    lazy.build_all();
    assert_eq!(lazy.lazy_subtrees(), (total, total));
    assert_eq!(lazy.build_stats().unbuilt, 0);
}

#[test]
fn parallel_and_sequential_builds_make_the_same_tree() {
    let mut tris = uv_sphere(24, Vec3::ZERO, 1.0);
    tris.extend(uv_sphere(8, Vec3::new(3.0, 0.0, 0.0), 0.3));
    for base in [KdSettings::exact(), KdSettings::approximate()] {
        let seq = KdTree::build(
            &tris,
            &KdSettings {
                parallel_threshold: usize::MAX,
                ..base
            },
        );
        let par = KdTree::build(
            &tris,
            &KdSettings {
                parallel_threshold: 2,
                ..base
            },
        );
        assert!(seq.nodes().len() > 100);
        assert_eq!(seq.nodes(), par.nodes(), "{base:?}");
        assert_eq!(seq.main.ids, par.main.ids, "{base:?}");
    }
}
