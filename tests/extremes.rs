//! Numerical robustness at the extremes, in every structure (BVH, grid, kd-tree), single rays
//! and packets: a closed mesh (a cube of `8 x 8` quads a face, vertices shared) at tiny and
//! huge scales and far from the origin; rays from points inside it in every direction must
//! leave through it (a watertight triangle test lets none slip between two triangles, along
//! an edge or through a vertex) and report the hit brute force over the same triangles
//! reports. And whole scenes far from the origin or at extreme scales against themselves at
//! the origin, shadows included (`shadow_far`).

mod common;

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

mod shadow_far {
    //! Shadow rays far from the origin and at extreme scales: a whole scene (camera and lights
    //! with it) moved a thousand scene diagonals away, or scaled by 1e-4 and 1e4 about the origin,
    //! must cast the shadows it casts where it was made. In exact arithmetic the answers are the
    //! same; in `f32` a hit point far from the origin is off its surface by about an ulp of its
    //! coordinates, so the protocol's fixed offset (`1e-4` of the diagonal) no longer clears the
    //! surface's own triangles there (self-shadowing, "acne"). The reference is the same scene at
    //! the origin, where that offset is far above every rounding error: pixels whose primary ray
    //! hits the same triangle in both must get the same shadow answer but for a few (rounding
    //! at shadow edges).

    use bevy_ecs::prelude::*;
    use bevy_transform::components::Transform;
    use glam::Vec3;
    use kinetrace::prelude::*;

    const SIZE: u32 = 512;

    /// The first frame of `scene` under a root transform `x * scale + shift` (the whole scene,
    /// camera and lights included, scaled about the origin, then shifted).
    fn frame(scene: &str, scale: f32, shift: Vec3) -> TraceResult {
        let mut sa = kinetrace::scene_app(
            &super::common::asset(scene),
            RenderSettings {
                width: SIZE,
                height: SIZE,
                ..RenderSettings::default()
            },
            kinetrace::Stages::TraceOnly,
        )
        .unwrap();
        let world = sa.app.world_mut();
        // Under one new root, so that clips animating the old roots move with them.
        let roots: Vec<Entity> = world
            .query_filtered::<Entity, (With<Transform>, Without<ChildOf>)>()
            .iter(world)
            .collect();
        let root = world
            .spawn(Transform::from_translation(shift).with_scale(Vec3::splat(scale)))
            .id();
        for e in roots {
            world.entity_mut(e).insert(ChildOf(root));
        }
        sa.app.update();
        sa.app.world().resource::<TraceResult>().clone()
    }

    /// Pixels whose primary rays hit the same triangle in both frames, and how many of them
    /// differ in their first light's shadow answer: (compared, more shadowed in `got`, less).
    fn compare(want: &TraceResult, got: &TraceResult) -> (usize, usize, usize) {
        let (mut n, mut more, mut less) = (0, 0, 0);
        for (i, (w, g)) in want.primary.iter().zip(&got.primary).enumerate() {
            let (Some(w), Some(g)) = (w, g) else { continue };
            if w.prim != g.prim || w.entity.index() != g.entity.index() {
                continue;
            }
            n += 1;
            match (want.occluded[i], got.occluded[i]) {
                (false, true) => more += 1,
                (true, false) => less += 1,
                _ => {}
            }
        }
        (n, more, less)
    }

    /// The scene's diagonal (its meshes' world bounds).
    fn diagonal(scene: &str) -> f32 {
        let sa = kinetrace::scene_app(
            &super::common::asset(scene),
            RenderSettings::default(),
            kinetrace::Stages::TraceOnly,
        )
        .unwrap();
        sa.scene.bounds.diagonal()
    }

    fn check(scene: &str) {
        let at_origin = frame(scene, 1.0, Vec3::ZERO);
        let d = diagonal(scene);
        let cases = [
            (
                "moved 1e3 diagonals",
                1.0,
                Vec3::new(0.6, -0.48, 0.64) * (1e3 * d),
            ),
            (
                "moved 1e2 diagonals",
                1.0,
                Vec3::new(-0.8, 0.0, 0.6) * (1e2 * d),
            ),
            ("scaled 1e-4", 1e-4, Vec3::ZERO),
            ("scaled 1e4", 1e4, Vec3::ZERO),
            (
                "scaled 1e4, moved 1e3 diagonals",
                1e4,
                Vec3::new(0.0, 0.6, 0.8) * (1e7 * d),
            ),
        ];
        for (what, scale, shift) in cases {
            let got = frame(scene, scale, shift);
            let (n, more, less) = compare(&at_origin, &got);
            eprintln!("{scene} {what}: {n} pixels compared, {more} more shadowed, {less} less");
            assert!(
                n > (SIZE * SIZE / 4) as usize,
                "{scene} {what}: {n} pixels compared"
            );
            // Scaled about the origin, only rounding at the shadows' edges, either way. Far from
            // it, f32 leaves no offset that is right everywhere: below about an ulp of the
            // coordinates over the cosine to the light a surface shadows itself (the protocol's
            // fixed offset is about one ulp a thousand diagonals away: 0.8 % of these pixels
            // came out wrongly shadowed), and above the distance to a touching object light
            // leaks past its contact. The scale-aware offset keeps both to a few pixels in a
            // thousand.
            let far = shift != Vec3::ZERO;
            let (acne, leaks) = if far {
                (n / 500, n / 125)
            } else {
                (n / 10_000, n / 10_000)
            };
            assert!(
                more <= acne && less <= leaks,
                "{scene} {what}: {more} pixels more shadowed (bound {acne}) and {less} less \
                 (bound {leaks}) of {n}"
            );
        }
    }

    #[test]
    fn bunny_far_away_and_at_extreme_scales_casts_the_shadows_it_casts_at_the_origin() {
        check("bunny.glb");
    }

    #[test]
    fn toys_far_away_and_at_extreme_scales_cast_the_shadows_they_cast_at_the_origin() {
        check("toys.glb");
    }
}
