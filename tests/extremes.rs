//! Numerical robustness at the extremes, in every structure (BVH, grid, kd-tree), single rays
//! and packets: a closed mesh (a cube of `8 x 8` quads a face, vertices shared) at tiny and
//! huge scales and far from the origin; rays from points inside it in every direction must
//! leave through it (a watertight triangle test lets none slip between two triangles, along
//! an edge or through a vertex) and report the hit brute force over the same triangles
//! reports.

use glam::Vec3;
use kinetrace::bvh::{Bvh, BvhSettings};
use kinetrace::engine::{BruteForce, Intersector, Ray, RayPacket, TraversalStats, Triangle};
use kinetrace::grid::{Grid, GridSettings};
use kinetrace::kdtree::{KdSettings, KdTree};

/// A closed cube of side `2 * scale` around `center`, `n x n` quads a face (two triangles
/// each), its vertices computed once and shared, so no crack separates two triangles.
fn cube(n: i32, scale: f32, center: Vec3) -> Vec<Triangle> {
    let at = |p: [i32; 3]| {
        let unit = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * (2.0 / n as f32) - Vec3::ONE;
        center + unit * scale
    };
    let mut out = Vec::new();
    for axis in 0..3 {
        for side in [0, n] {
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..n {
                for j in 0..n {
                    let corner = |di: i32, dj: i32| {
                        let mut p = [0; 3];
                        p[axis] = side;
                        p[ua] = i + di;
                        p[va] = j + dj;
                        at(p)
                    };
                    let q = [corner(0, 0), corner(1, 0), corner(1, 1), corner(0, 1)];
                    out.push([q[0], q[1], q[2]]);
                    out.push([q[0], q[2], q[3]]);
                }
            }
        }
    }
    out
}

fn structures(tris: &[Triangle]) -> Vec<(&'static str, Box<dyn Intersector>)> {
    vec![
        ("bvh", Box::new(Bvh::build(tris, &BvhSettings::default()))),
        (
            "grid",
            Box::new(Grid::build(tris, &GridSettings::default())),
        ),
        (
            "kd exact",
            Box::new(KdTree::build(tris, &KdSettings::exact())),
        ),
        (
            "kd lazy",
            Box::new(KdTree::build(tris, &KdSettings::lazy())),
        ),
    ]
}

/// xorshift directions on the unit sphere, plus the 26 axis, edge and corner directions
/// (rays through the cube's edges and vertices).
fn directions(n: usize, mut seed: u32) -> Vec<Vec3> {
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 17;
        seed ^= seed << 5;
        (seed >> 8) as f32 / (1u32 << 24) as f32 * 2.0 - 1.0
    };
    let mut out = Vec::new();
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) != (0, 0, 0) {
                    out.push(Vec3::new(x as f32, y as f32, z as f32));
                }
            }
        }
    }
    while out.len() < n {
        let d = Vec3::new(next(), next(), next());
        let l = d.length();
        if l > 0.1 && l <= 1.0 {
            out.push(d / l);
        }
    }
    out
}

fn check(scale: f32, center: Vec3) {
    let tris = cube(8, scale, center);
    let reference = BruteForce::new(&tris);
    // From the centre (rays through edges and corners exactly) and from a point off it.
    let origins = [center, center + Vec3::new(0.31, -0.17, 0.23) * scale];
    let mut s = TraversalStats::default();
    for (name, accel) in structures(&tris) {
        for (k, &o) in origins.iter().enumerate() {
            let rays: Vec<Ray> = directions(1024, 7 + k as u32)
                .into_iter()
                .map(|d| Ray::infinite(o, d))
                .collect();
            let mut hits = vec![None; rays.len()];
            let mut occ = vec![false; rays.len()];
            for (c, chunk) in rays.chunks(kinetrace::engine::PACKET_RAYS).enumerate() {
                let at = c * kinetrace::engine::PACKET_RAYS;
                let packet = RayPacket::from_rays(chunk);
                accel.intersect_packet(&packet, &mut hits[at..at + chunk.len()], &mut s);
                accel.occluded_packet(&packet, &mut occ[at..at + chunk.len()], &mut s);
            }
            for (i, ray) in rays.iter().enumerate() {
                let want = reference.intersect(ray, &mut s);
                let what = format!("{name}, scale {scale}, centre {center}, {ray:?}");
                assert!(want.is_some(), "brute force slipped through: {what}");
                let single = accel.intersect(ray, &mut s);
                assert!(single.is_some(), "single ray slipped through: {what}");
                assert!(hits[i].is_some(), "packet ray slipped through: {what}");
                assert_eq!(single.map(|h| h.t), want.map(|h| h.t), "single t: {what}");
                assert_eq!(hits[i].map(|h| h.t), want.map(|h| h.t), "packet t: {what}");
                assert!(accel.occluded(ray, &mut s), "single occluded: {what}");
                assert!(occ[i], "packet occluded: {what}");
            }
        }
    }
}

#[test]
fn tiny_scales_are_watertight_in_every_structure() {
    check(1e-4, Vec3::ZERO);
    check(1e-6, Vec3::new(1e-6, -2e-6, 3e-6));
}

#[test]
fn huge_scales_are_watertight_in_every_structure() {
    check(1e4, Vec3::ZERO);
    check(1e6, Vec3::new(-3e6, 1e6, 2e6));
}

#[test]
fn meshes_far_from_the_origin_are_watertight_in_every_structure() {
    check(1.0, Vec3::new(1e5, -2e5, 5e4));
    check(10.0, Vec3::new(-3e6, 0.0, 1e6));
}
