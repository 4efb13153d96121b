//! Shadow rays far from the origin and at extreme scales: a whole scene (camera and lights
//! with it) moved a thousand scene diagonals away, or scaled by 1e-4 and 1e4 about the origin,
//! must cast the shadows it casts where it was made. In exact arithmetic the answers are the
//! same; in `f32` a hit point far from the origin is off its surface by about an ulp of its
//! coordinates, so the protocol's fixed offset (`1e-4` of the diagonal) no longer clears the
//! surface's own triangles there (self-shadowing, "acne"). The reference is the same scene at
//! the origin, where that offset is far above every rounding error: pixels whose primary ray
//! hits the same triangle in both must get the same shadow answer but for a few (rounding
//! at shadow edges).

mod common;

use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace::prelude::*;

const SIZE: u32 = 512;

/// The first frame of `scene` under a root transform `x * scale + shift` (the whole scene,
/// camera and lights included, scaled about the origin, then shifted).
fn frame(scene: &str, scale: f32, shift: Vec3) -> TraceResult {
    let mut sa = kinetrace::scene_app(
        &common::asset(scene),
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
        &common::asset(scene),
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
        ("moved 1e3 diagonals", 1.0, Vec3::new(0.6, -0.48, 0.64) * (1e3 * d)),
        ("moved 1e2 diagonals", 1.0, Vec3::new(-0.8, 0.0, 0.6) * (1e2 * d)),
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
        assert!(n > (SIZE * SIZE / 4) as usize, "{scene} {what}: {n} pixels compared");
        // Scaled about the origin, only rounding at the shadows' edges, either way. Far from
        // it, f32 leaves no offset that is right everywhere: below about an ulp of the
        // coordinates over the cosine to the light a surface shadows itself (the protocol's
        // fixed offset is about one ulp a thousand diagonals away: 0.8 % of these pixels
        // came out wrongly shadowed), and above the distance to a touching object light
        // leaks past its contact. The scale-aware offset keeps both to a few pixels in a
        // thousand.
        let far = shift != Vec3::ZERO;
        let (acne, leaks) = if far { (n / 500, n / 125) } else { (n / 10_000, n / 10_000) };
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
