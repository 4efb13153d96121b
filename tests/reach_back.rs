//! Rays whose range reaches back behind their origin (`tnear < 0`) find what lies there, in
//! every structure, single rays and packets, against brute force: a flat mesh wholly behind
//! the origins (its boxes and cells flat, so entry and exit distances are equal and negative,
//! where padding by a factor shortens instead of lengthening), and a sphere the origins sit
//! inside of, reaching back through its near side.

use glam::Vec3;
use kinetrace::bvh::{Bvh, BvhSettings};
use kinetrace::engine::{BruteForce, Intersector, Ray, RayPacket, TraversalStats, Triangle};
use kinetrace::grid::{Grid, GridSettings};
use kinetrace::kdtree::{KdSettings, KdTree};

fn flat_grid(n: usize, z: f32) -> Vec<Triangle> {
    let mut out = Vec::new();
    let s = 1.0 / n as f32;
    for i in 0..n {
        for j in 0..n {
            let p = |a: usize, b: usize| Vec3::new(a as f32 * s, b as f32 * s, z);
            out.push([p(i, j), p(i + 1, j), p(i + 1, j + 1)]);
            out.push([p(i, j), p(i + 1, j + 1), p(i, j + 1)]);
        }
    }
    out
}

fn sphere(c: Vec3, r: f32, n: u32) -> Vec<Triangle> {
    let at = |i: u32, j: u32| {
        let (th, ph) = (
            core::f32::consts::PI * i as f32 / n as f32,
            core::f32::consts::TAU * j as f32 / n as f32,
        );
        c + r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
    };
    (0..n)
        .flat_map(|i| {
            (0..n).flat_map(move |j| {
                [
                    [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                ]
            })
        })
        .collect()
}

fn structures(tris: &[Triangle]) -> Vec<(String, Box<dyn Intersector>)> {
    let mut out: Vec<(String, Box<dyn Intersector>)> = vec![
        (
            "bvh".into(),
            Box::new(Bvh::build(tris, &BvhSettings::default())),
        ),
        (
            "grid".into(),
            Box::new(Grid::build(tris, &GridSettings::default())),
        ),
    ];
    for (name, settings) in [
        ("exact", KdSettings::exact()),
        ("approximate", KdSettings::approximate()),
        ("lazy", KdSettings::lazy()),
    ] {
        out.push((
            format!("kd {name}"),
            Box::new(KdTree::build(tris, &settings)),
        ));
    }
    out
}

fn check(tris: &[Triangle], rays: &[Ray], min_hits: usize) {
    let reference = BruteForce::new(tris);
    let mut s = TraversalStats::default();
    let want: Vec<_> = rays
        .iter()
        .map(|r| reference.intersect(r, &mut s))
        .collect();
    assert!(
        want.iter().flatten().count() >= min_hits,
        "the reference hits"
    );
    for (name, accel) in structures(tris) {
        let packet = RayPacket::from_rays(rays);
        let (mut hits, mut occ) = (vec![None; rays.len()], vec![false; rays.len()]);
        accel.intersect_packet(&packet, &mut hits, &mut s);
        accel.occluded_packet(&packet, &mut occ, &mut s);
        for (i, ray) in rays.iter().enumerate() {
            let single = accel.intersect(ray, &mut s);
            assert_eq!(
                single.map(|h| (h.t, h.prim)),
                want[i].map(|h| (h.t, h.prim)),
                "{name} single {ray:?}"
            );
            assert_eq!(
                hits[i].map(|h| (h.t, h.prim)),
                want[i].map(|h| (h.t, h.prim)),
                "{name} packet {ray:?}"
            );
            assert_eq!(
                accel.occluded(ray, &mut s),
                want[i].is_some(),
                "{name} occluded {ray:?}"
            );
            assert_eq!(occ[i], want[i].is_some(), "{name} packet occluded {ray:?}");
        }
    }
}

#[test]
fn a_flat_mesh_behind_the_origins_is_found_in_every_structure() {
    let tris = flat_grid(8, -5.0);
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let o = Vec3::new(
                0.05 + 0.11 * (i % 8) as f32,
                0.07 + 0.1 * (i / 8) as f32,
                0.0,
            );
            Ray::new(o, Vec3::Z, -10.0, f32::INFINITY)
        })
        .collect();
    check(&tris, &rays, 64);
}

#[test]
fn rays_inside_a_sphere_reach_back_through_its_near_side() {
    let tris = sphere(Vec3::new(0.0, 0.0, -3.0), 2.0, 24);
    // From inside, direction +z, reaching back 10: the closest hit is the sphere's -z side.
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let o = Vec3::new(
                -0.81 + 0.23 * (i % 8) as f32,
                -0.79 + 0.21 * (i / 8) as f32,
                -3.0,
            );
            Ray::new(o, Vec3::new(0.01 * (i % 3) as f32, 0.0, 1.0), -10.0, 0.5)
        })
        .collect();
    check(&tris, &rays, 64);
}
