//! Refit and the quality monitor: after any number of refits (smooth and incoherent
//! deformations) hits equal brute force over the posed triangles and `validate()` holds;
//! the refitted boxes are the tight ones; degradation is exactly 0 after a build, stays
//! small under smooth motion and grows under incoherent motion until `Auto` rebuilds.

use glam::{Quat, Vec3};
use kinetrace_engine::{BruteForce, Intersector, Ray, TraversalStats, Triangle, UpdateAction};
use proptest::prelude::*;

use super::util::{
    Rng, all_settings, arb_rays_for, arb_triangles, brute_moller_trumbore, check_closest, corners,
    icosphere, indexed_soup, off_triangle, runner, t_on,
};
use crate::build_binned::Bounds;
use crate::{Bvh, BvhSettings, TriangleTest, UpdateSettings};

/// A `n` x `n` grid of quads in the z = 0 plane over `[0, 1]^2`: vertices and faces.
pub fn plane(n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            v.push(Vec3::new(i as f32 / n as f32, j as f32 / n as f32, 0.0));
        }
    }
    let at = |i: u32, j: u32| j * (n + 1) + i;
    let mut f = Vec::new();
    for j in 0..n {
        for i in 0..n {
            f.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            f.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (v, f)
}

/// A smooth deformation: a travelling sine wave of amplitude `amp` along z.
fn wave(v: &[Vec3], amp: f32, phase: f32) -> Vec<Vec3> {
    v.iter()
        .map(|p| *p + Vec3::Z * amp * (6.0 * p.x + phase).sin() * (4.0 * p.y).cos())
        .collect()
}

/// An incoherent deformation: each triangle flies off in its own direction by `t` and spins,
/// as the explode scene does.
fn explode(tris: &[Triangle], dirs: &[Vec3], t: f32) -> Vec<Triangle> {
    tris.iter()
        .zip(dirs)
        .map(|(tri, d)| {
            let c = (tri[0] + tri[1] + tri[2]) / 3.0;
            let spin = Quat::from_axis_angle(d.any_orthonormal_vector(), 3.0 * t);
            tri.map(|p| c + t * *d + spin * (p - c))
        })
        .collect()
}

/// The boxes a refit must produce: each leaf's the box of its triangles, each inner node's
/// the union of its children's.
fn tight_boxes(bvh: &Bvh) -> Vec<Bounds> {
    let nodes = bvh.nodes();
    let mut out = vec![Bounds::EMPTY; nodes.len()];
    for i in (0..nodes.len()).rev() {
        if i == 1 {
            continue;
        }
        let n = nodes[i];
        out[i] = if n.is_leaf() {
            bvh.triangles()[n.prim_range()]
                .iter()
                .fold(Bounds::EMPTY, |b, t| b.union(Bounds::of_points(t)))
        } else {
            out[n.left_first as usize].union(out[n.left_first as usize + 1])
        };
    }
    out
}

/// `validate_against`, and every box the tight one.
pub(super) fn check_refitted(bvh: &Bvh, posed: &[Triangle]) -> Result<(), String> {
    bvh.validate_against(posed).map_err(|e| e.to_string())?;
    for (i, (n, b)) in bvh.nodes().iter().zip(tight_boxes(bvh)).enumerate() {
        if i != 1 && (glam::Vec3A::from(n.min) != b.min || glam::Vec3A::from(n.max) != b.max) {
            return Err(format!("node {i}: {:?} is not the tight {b:?}", n.aabb()));
        }
    }
    Ok(())
}

/// Closest and any hits of `bvh` (wide and binary) against brute force over `tris`.
pub(super) fn check_rays(bvh: &Bvh, tris: &[Triangle], rays: &[Ray]) -> Result<(), String> {
    let test = bvh.triangle_test();
    let reference = BruteForce::new(tris);
    let mut s = TraversalStats::default();
    for ray in rays {
        let want = match test {
            TriangleTest::Watertight => reference.intersect(ray, &mut s),
            TriangleTest::MollerTrumbore => brute_moller_trumbore(tris, ray),
        };
        let (got, binary) = (
            bvh.intersect(ray, &mut s),
            bvh.intersect_binary(ray, &mut s),
        );
        if test == TriangleTest::MollerTrumbore
            && [want, got, binary]
                .iter()
                .any(|&h| off_triangle(tris, ray, h))
        {
            continue;
        }
        check_closest(tris, ray, got, want, t_on(test))?;
        check_closest(tris, ray, binary, want, t_on(test))?;
        if bvh.occluded(ray, &mut s) != want.is_some() {
            return Err(format!("occluded disagrees for {ray:?}"));
        }
        if bvh.occluded_binary(ray, &mut s) != want.is_some() {
            return Err(format!("binary occluded disagrees for {ray:?}"));
        }
    }
    Ok(())
}

/// Random soups, then a few frames of random smooth or incoherent motion.
pub(super) fn arb_motion() -> impl Strategy<Value = (Vec<Triangle>, Vec<Vec<Triangle>>, Vec<Ray>)> {
    arb_triangles(1..300).prop_flat_map(|tris| {
        let n = tris.len();
        let frames = prop::collection::vec(
            (
                prop::bool::ANY,
                0.0f32..6.0,
                prop::collection::vec(-3.0f32..3.0, 3 * n),
            ),
            1..5,
        );
        let rays = arb_rays_for(&tris, 48);
        (Just(tris), frames, rays).prop_map(|(tris, frames, rays)| {
            let posed = frames
                .into_iter()
                .map(|(smooth, k, r)| move_soup(&tris, smooth, k, &r))
                .collect();
            (tris, posed, rays)
        })
    })
}

/// Smooth: every corner moved by a sine field of strength `k`; incoherent: each triangle
/// translated by its own random vector scaled by `k`.
fn move_soup(tris: &[Triangle], smooth: bool, k: f32, r: &[f32]) -> Vec<Triangle> {
    tris.iter()
        .enumerate()
        .map(|(i, t)| {
            let d = Vec3::new(r[3 * i], r[3 * i + 1], r[3 * i + 2]);
            if smooth {
                t.map(|p| p + 0.1 * k * Vec3::new(p.y.sin(), p.z.cos(), p.x.sin()))
            } else {
                t.map(|p| p + k * d)
            }
        })
        .collect()
}

#[test]
fn refits_match_brute_force_under_smooth_and_incoherent_motion() {
    runner(40)
        .run(&arb_motion(), |(tris, frames, rays)| {
            for settings in all_settings() {
                let mut bvh = Bvh::build(&tris, &settings);
                for posed in &frames {
                    bvh.refit(posed);
                    check_refitted(&bvh, posed).map_err(TestCaseError::fail)?;
                    check_rays(&bvh, posed, &rays).map_err(TestCaseError::fail)?;
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn a_large_tree_refits_in_parallel_to_the_tight_boxes() {
    // 20 480 triangles: above the parallel refit threshold.
    let (v, f) = icosphere(5, Vec3::ZERO, 1.0);
    let mut bvh = Bvh::build_indexed(&v, &f, &BvhSettings::default());
    let dirs: Vec<Vec3> = {
        let mut rng = Rng(11);
        (0..f.len()).map(|_| rng.unit()).collect()
    };
    let rest = corners(&v, &f);
    let mut rng = Rng(5);
    for frame in 1..4 {
        let posed = if frame % 2 == 0 {
            corners(&wave(&v, 0.1, frame as f32), &f)
        } else {
            explode(&rest, &dirs, 0.2 * frame as f32)
        };
        bvh.refit(&posed);
        check_refitted(&bvh, &posed).unwrap();
        let rays: Vec<Ray> = (0..64)
            .map(|_| {
                let o = 4.0 * rng.unit();
                Ray::infinite(o, 0.5 * rng.unit() - o)
            })
            .collect();
        check_rays(&bvh, &posed, &rays).unwrap();
    }
}

#[test]
fn refit_to_unchanged_positions_reproduces_the_build_exactly() {
    let mut rng = Rng(3);
    for settings in all_settings() {
        for n in [1, 2, 7, 100, 1000] {
            let tris: Vec<Triangle> = (0..n)
                .map(|_| {
                    let c = 10.0 * rng.unit();
                    [c, c + rng.unit(), c + rng.unit()]
                })
                .collect();
            let mut bvh = Bvh::build(&tris, &settings);
            let built = bvh.clone();
            assert_eq!(bvh.degradation(), 0.0, "0 right after a build");
            assert_eq!(
                bvh.refit(&tris),
                0.0,
                "{settings:?}, {n}: an unchanged refit"
            );
            assert_eq!(bvh.nodes(), built.nodes());
            assert_eq!(bvh.sah_cost(), built.sah_cost());
            assert_eq!(bvh.wide().nodes, built.wide().nodes);
            assert_eq!(bvh.wide().blocks, built.wide().blocks);
            assert_eq!((bvh.refits(), built.refits()), (1, 0));
        }
    }
}

#[test]
fn empty_and_degenerate_trees_refit() {
    let mut empty = Bvh::build(&[], &BvhSettings::default());
    assert_eq!(empty.refit(&[]), 0.0);
    empty.validate().unwrap();
    let a = [Vec3::ZERO, Vec3::X, Vec3::Y];
    let mut one = Bvh::build(&[a], &BvhSettings::default());
    let moved = [a.map(|p| p + Vec3::splat(5.0))];
    assert_eq!(one.refit(&moved), 0.0, "no inner node, nothing to degrade");
    check_refitted(&one, &moved).unwrap();
    // Non-finite and zero-area triangles never poison a refitted box.
    let soup = vec![
        a,
        [Vec3::NAN, Vec3::X, Vec3::Y],
        [Vec3::ONE; 3],
        [Vec3::Z; 3],
    ];
    let mut bvh = Bvh::build(&soup, &BvhSettings::default());
    let mut later = soup.clone();
    later[0] = [Vec3::INFINITY, Vec3::X, Vec3::Y];
    later[1] = a.map(|p| p * 2.0);
    bvh.refit(&later);
    check_refitted(&bvh, &later).unwrap();
    assert!(bvh.degradation().is_finite());
}

#[test]
#[should_panic(expected = "same triangles")]
fn refit_to_other_triangles_panics() {
    let a = [Vec3::ZERO, Vec3::X, Vec3::Y];
    Bvh::build(&[a, a], &BvhSettings::default()).refit(&[a]);
}

#[test]
fn rigid_motions_that_keep_boxes_axis_aligned_do_not_degrade() {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    let mut bvh = Bvh::build_indexed(&v, &f, &BvhSettings::default());
    let turn = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2);
    for (scale, shift) in [(1.0, Vec3::new(3.0, -2.0, 1.0)), (4.0, Vec3::ZERO)] {
        let moved: Vec<Vec3> = v.iter().map(|p| scale * (turn * *p) + shift).collect();
        let d = bvh.refit_indexed(&moved, &f);
        assert!(d < 1e-4, "scale {scale}, shift {shift}: degradation {d}");
        check_refitted(&bvh, &corners(&moved, &f)).unwrap();
    }
}

#[test]
fn degradation_stays_small_under_smooth_deformations() {
    let b = BvhSettings::default();
    // A travelling wave on a subdivided plane, lower than a leaf is wide (a flat plane's
    // boxes have no thickness, so any lift is a large relative change of their areas).
    let (v, f) = plane(64);
    let mut bvh = Bvh::build_indexed(&v, &f, &b);
    for frame in 0..30 {
        let d = bvh.refit_indexed(&wave(&v, 0.002, 0.2 * frame as f32), &f);
        assert!(d < 0.05, "plane, frame {frame}: degradation {d}");
    }
    // A sphere breathing by 10 % of its radius.
    let (v, f) = icosphere(4, Vec3::ZERO, 1.0);
    let mut bvh = Bvh::build_indexed(&v, &f, &b);
    for frame in 0..30 {
        let posed: Vec<Vec3> = v
            .iter()
            .map(|p| *p * (1.0 + 0.1 * (3.0 * p.x + 0.2 * frame as f32).sin()))
            .collect();
        let d = bvh.refit_indexed(&posed, &f);
        assert!(d < 0.05, "sphere, frame {frame}: degradation {d}");
    }
    // Rigidly rotated (a quarter turn keeps the boxes), then bent.
    let bent: Vec<Vec3> = v
        .iter()
        .map(|p| {
            let q = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2) * *p;
            q + Vec3::Y * 0.2 * q.x * q.x
        })
        .collect();
    let d = bvh.refit_indexed(&bent, &f);
    assert!(d < 0.05, "rotated and bent: degradation {d}");
    bvh.validate_against(&corners(&bent, &f)).unwrap();
}

#[test]
fn degradation_grows_under_incoherent_motion_until_auto_rebuilds() {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    let rest = corners(&v, &f);
    let mut rng = Rng(9);
    let dirs: Vec<Vec3> = (0..rest.len()).map(|_| rng.unit()).collect();
    let settings = BvhSettings::default();

    let mut refit_only = Bvh::build(&rest, &settings);
    let mut last = 0.0;
    for frame in 1..=10 {
        let d = refit_only.refit(&explode(&rest, &dirs, 0.1 * frame as f32));
        assert!(d > last, "frame {frame}: {d} after {last}");
        last = d;
    }
    assert!(
        last > UpdateSettings::auto().rebuild_threshold,
        "flying apart degrades the tree: {last}"
    );

    let (auto, build) = (UpdateSettings::auto(), BvhSettings::default());
    let mut bvh = Bvh::build(&rest, &settings);
    let mut rebuilds = 0;
    for frame in 1..=30 {
        let posed = explode(&rest, &dirs, 0.1 * frame as f32);
        let (soup_v, soup_f) = indexed_soup(&posed);
        let done = bvh.update_indexed(&soup_v, &soup_f, &auto, &build);
        bvh.validate_against(&posed).unwrap();
        if done.action == UpdateAction::Rebuild {
            rebuilds += 1;
            assert!(done.degradation > auto.rebuild_threshold, "{done:?}");
            assert_eq!(bvh.degradation(), 0.0, "a rebuild resets it");
        } else {
            assert!(done.degradation <= auto.rebuild_threshold, "{done:?}");
        }
    }
    assert!(rebuilds >= 2, "explode keeps rebuilding: {rebuilds}");
}

#[test]
fn update_modes_refit_rebuild_or_decide() {
    let (v, f) = icosphere(2, Vec3::ZERO, 1.0);
    let build = BvhSettings::default();
    let far: Vec<Vec3> = v
        .iter()
        .enumerate()
        .map(|(i, p)| *p * (1.0 + (i % 7) as f32))
        .collect();
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    for _ in 0..3 {
        let done = bvh.update_indexed(&far, &f, &UpdateSettings::rebuild(), &build);
        assert_eq!(
            (done.action, done.degradation),
            (UpdateAction::Rebuild, 0.0)
        );
        assert_eq!(bvh.refits(), 0);
    }
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    let refit = UpdateSettings::refit().with_threshold(0.0);
    let done = bvh.update_indexed(&far, &f, &refit, &build);
    assert_eq!(done.action, UpdateAction::Refit, "Refit never rebuilds");
    assert!(done.degradation > refit.rebuild_threshold && bvh.degradation() == done.degradation);
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    let done = bvh.update_indexed(&far, &f, &UpdateSettings::auto(), &build);
    assert!(
        matches!(
            done.action,
            UpdateAction::Rebuild | UpdateAction::Restructure
        ),
        "{done:?}"
    );
    bvh.validate_against(&corners(&far, &f)).unwrap();
    let from_scratch = UpdateSettings::auto().with_restructure_tolerance(0.0);
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    let done = bvh.update_indexed(&far, &f, &from_scratch, &build);
    assert_eq!(done.action, UpdateAction::Rebuild);
    assert_eq!(bvh.degradation(), 0.0);
    let lenient = UpdateSettings::auto().with_threshold(f32::INFINITY);
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    let done = bvh.update_indexed(&far, &f, &lenient, &build);
    assert_eq!(done.action, UpdateAction::Refit);
    bvh.validate_against(&corners(&far, &f)).unwrap();
}
