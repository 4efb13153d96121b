//! Restructuring (a rebuild that keeps a refitted tree's intact subtrees): the trees it
//! makes are valid and trace as brute force over the posed triangles does, after any number
//! of restructures; rigid pieces moving apart keep their subtrees and end up with a tree as
//! good as a fresh build's; triangles that all fly apart make it give way to a full build.

use glam::{Quat, Vec3};
use kinetrace_engine::{Ray, Triangle, UpdateAction};
use proptest::prelude::*;

use super::refit::{arb_motion, check_rays, check_refitted};
use super::util::{Rng, all_settings, corners, icosphere, indexed_soup, runner};
use crate::{Bvh, BvhSettings, MAX_PIECES, MIN_PIECE_TRIANGLES, UpdateSettings};

/// `count` icospheres in one mesh (the marbles scene in small), vertices and faces.
fn marbles(count: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let (mut v, mut f) = (Vec::new(), Vec::new());
    for k in 0..count {
        let c = Vec3::new((k % 4) as f32 * 2.5, (k / 4) as f32 * 2.5, 0.0);
        let (sv, sf) = icosphere(2, c, 1.0);
        let base = v.len() as u32;
        v.extend(sv);
        f.extend(sf.iter().map(|t| t.map(|i| i + base)));
    }
    (v, f)
}

/// Frame `t` of the marbles: each sphere (`per` vertices) moved rigidly along its own
/// direction and turned a little about its own axis.
fn bounce(rest: &[Vec3], per: usize, dirs: &[Vec3], t: f32) -> Vec<Vec3> {
    rest.chunks(per)
        .zip(dirs)
        .flat_map(|(sphere, d)| {
            let c = sphere.iter().copied().sum::<Vec3>() / sphere.len() as f32;
            let spin = Quat::from_axis_angle(d.any_orthonormal_vector(), 0.05 * t);
            sphere
                .iter()
                .map(move |p| c + 4.0 * t * *d + spin * (*p - c))
        })
        .collect()
}

/// Rays from around the scene's box through random points of it.
fn rays_through(tris: &[Triangle], n: usize, rng: &mut Rng) -> Vec<Ray> {
    let b = kinetrace_engine::Aabb::from_points(tris.iter().flatten().copied());
    let (c, r) = (b.center(), b.diagonal());
    (0..n)
        .map(|_| {
            let o = c + rng.unit() * r;
            let target = b.min + (b.max - b.min) * Vec3::new(rng.f32(), rng.f32(), rng.f32());
            Ray::infinite(o, (target - o).normalize())
        })
        .collect()
}

#[test]
fn rigid_pieces_keep_their_subtrees_and_trace_as_brute_force() {
    let (rest, f) = marbles(12);
    let per = icosphere(2, Vec3::ZERO, 1.0).0.len();
    let mut rng = Rng(5);
    let dirs: Vec<Vec3> = (0..12).map(|_| rng.unit()).collect();
    let (auto, build) = (UpdateSettings::auto(), BvhSettings::default());
    let mut bvh = Bvh::build_indexed(&rest, &f, &build);
    let mut restructures = 0;
    for frame in 1..=20 {
        let v = bounce(&rest, per, &dirs, 0.05 * frame as f32);
        let posed = corners(&v, &f);
        let done = bvh.update_indexed(&v, &f, &auto, &build);
        assert_ne!(
            done.action,
            UpdateAction::Rebuild,
            "frame {frame}: {done:?}"
        );
        check_refitted(&bvh, &posed).unwrap();
        check_rays(&bvh, &posed, &rays_through(&posed, 400, &mut rng)).unwrap();
        if done.action == UpdateAction::Restructure {
            restructures += 1;
            let fresh = Bvh::build_indexed(&v, &f, &build);
            assert!(
                bvh.sah_cost() <= 1.1 * fresh.sah_cost(),
                "frame {frame}: restructured SAH cost {} against a fresh build's {}",
                bvh.sah_cost(),
                fresh.sah_cost()
            );
        }
    }
    assert!(restructures >= 4, "spheres moving apart: {restructures}");
}

#[test]
fn a_restructure_keeps_whole_pieces() {
    let (rest, f) = marbles(12);
    let per = icosphere(2, Vec3::ZERO, 1.0).0.len();
    let mut rng = Rng(8);
    let dirs: Vec<Vec3> = (0..12).map(|_| rng.unit()).collect();
    let build = BvhSettings::default();
    let mut bvh = Bvh::build_indexed(&rest, &f, &build);
    let v = bounce(&rest, per, &dirs, 0.5);
    bvh.refit_indexed(&v, &f);
    let done = bvh
        .restructure(0.05, &build)
        .expect("rigid pieces are kept");
    let tris = f.len() as u32;
    assert!(done.cut > 1 && done.cut < tris / 10, "{done:?}");
    assert_eq!(
        done.kept_triangles, tris,
        "no leaf of a rigid sphere breaks: {done:?}"
    );
    bvh.validate_against(&corners(&v, &f)).unwrap();
}

#[test]
fn an_unchanged_tree_is_kept_whole() {
    let (v, f) = marbles(4);
    let build = BvhSettings::default();
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    bvh.refit_indexed(&v, &f);
    let before = (bvh.nodes().to_vec(), bvh.prim_ids().to_vec());
    let done = bvh.restructure(0.01, &build).unwrap();
    assert_eq!((done.cut, done.kept), (1, 1));
    assert_eq!((bvh.nodes().to_vec(), bvh.prim_ids().to_vec()), before);
    // With no tolerance for drift the update would rebuild, but nothing drifted.
    let always = UpdateSettings::auto().with_threshold(-1.0);
    let done = bvh.update_indexed(&v, &f, &always, &build);
    assert_eq!(done.action, UpdateAction::Refit);
}

#[test]
fn triangles_flying_apart_give_way_to_a_full_build() {
    let (v, f) = icosphere(3, Vec3::ZERO, 1.0);
    let rest = corners(&v, &f);
    let mut rng = Rng(3);
    let dirs: Vec<Vec3> = (0..rest.len()).map(|_| rng.unit()).collect();
    let build = BvhSettings::default();
    let mut bvh = Bvh::build(&rest, &build);
    let posed: Vec<Triangle> = rest
        .iter()
        .zip(&dirs)
        .map(|(t, d)| t.map(|p| p + 3.0 * *d))
        .collect();
    bvh.refit(&posed);
    let before = bvh.nodes().to_vec();
    assert_eq!(bvh.restructure(0.05, &build), None);
    assert_eq!(bvh.nodes(), &before[..], "left as it was");

    let (soup_v, soup_f) = indexed_soup(&posed);
    let mut bvh = Bvh::build(&rest, &build);
    let done = bvh.update_indexed(&soup_v, &soup_f, &UpdateSettings::auto(), &build);
    assert_eq!(done.action, UpdateAction::Rebuild);
    assert_eq!(bvh.degradation(), 0.0);
}

#[test]
fn restructures_after_any_motion_match_brute_force() {
    // Every frame refits and restructures (whatever the size of the cut, so that small
    // soups restructure too), with tolerances from keeping almost nothing to keeping almost
    // everything.
    runner(40)
        .run(
            &(
                arb_motion(),
                prop::sample::select(vec![0.001f32, 0.05, 0.5, 10.0]),
            ),
            |((tris, frames, rays), tolerance)| {
                for build in all_settings() {
                    let mut bvh = Bvh::build(&tris, &build);
                    for posed in &frames {
                        bvh.refit(posed);
                        bvh.restructure_within(tolerance, &build, MAX_PIECES);
                        check_refitted(&bvh, posed).map_err(TestCaseError::fail)?;
                        check_rays(&bvh, posed, &rays).map_err(TestCaseError::fail)?;
                    }
                }
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn small_trees_and_large_cuts_rebuild_from_scratch() {
    // Fox-sized: a cut of more than one piece per 16 triangles rebuilds.
    let (v, f) = icosphere(2, Vec3::ZERO, 1.0);
    let build = BvhSettings::default();
    let mut rng = Rng(4);
    let moved: Vec<Vec3> = v.iter().map(|p| *p + 0.3 * rng.unit()).collect();
    let mut bvh = Bvh::build_indexed(&v, &f, &build);
    bvh.refit_indexed(&moved, &f);
    let mut within = bvh.clone();
    assert_eq!(
        bvh.restructure(0.05, &build),
        None,
        "320 triangles, jittered"
    );
    let done = within.restructure_within(0.05, &build, MAX_PIECES).unwrap();
    assert!(
        done.cut as usize > f.len() / MIN_PIECE_TRIANGLES,
        "{done:?}"
    );
    within.validate_against(&corners(&moved, &f)).unwrap();
}

#[test]
fn restructured_trees_stay_valid_through_long_sequences() {
    // Many frames of motion for a tree restructured over and over: drift keeps counting
    // against the kept subtrees' build, so the cut moves, and the tree stays valid.
    let (rest, f) = marbles(8);
    let per = icosphere(2, Vec3::ZERO, 1.0).0.len();
    let mut rng = Rng(21);
    let dirs: Vec<Vec3> = (0..8).map(|_| rng.unit()).collect();
    let build = BvhSettings::default();
    let update = UpdateSettings::auto().with_threshold(0.0);
    let mut bvh = Bvh::build_indexed(&rest, &f, &build);
    let rays = {
        let posed = corners(&rest, &f);
        let mut r = Rng(2);
        rays_through(&posed, 200, &mut r)
    };
    for frame in 1..=60 {
        // Back and forth, with a squash that deforms the spheres too.
        let t = (frame as f32 * 0.2).sin();
        let v: Vec<Vec3> = bounce(&rest, per, &dirs, t)
            .into_iter()
            .map(|p| p * Vec3::new(1.0, 1.0 + 0.3 * t, 1.0))
            .collect();
        let posed = corners(&v, &f);
        bvh.update_indexed(&v, &f, &update, &build);
        check_refitted(&bvh, &posed).unwrap();
        check_rays(&bvh, &posed, &rays).unwrap();
    }
}
