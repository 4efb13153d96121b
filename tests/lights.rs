//! Several lights of every kind: each light's shadow rays, under every structure and trace
//! mode, against brute force over the world's triangles; the shaded pixels against the
//! lights' irradiance summed by hand where their shadow rays got through; a light appearing,
//! moving and going on the frame it does.

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3};
use kinetrace::prelude::*;
use kinetrace::shade::{ShadingSettings, linear_to_srgb8};

/// The camera, above and in front of the floor, looking down at it.
fn eye() -> Transform {
    Transform::from_xyz(0.0, 2.5, 3.0).looking_at(Vec3::new(-0.3, -1.0, -0.8), Vec3::Y)
}

/// A floor of squares under a raised square (which shadows it), lit by a point light beside
/// the camera (the protocol's, first), a spot light from above aimed at the floor's centre
/// and a low sun from the side.
fn lit_app(kind: AccelKind, trace: TraceMode) -> (App, [Entity; 3]) {
    let mut app = common::small_app(40);
    app.world_mut().resource_mut::<RenderSettings>().trace = trace;
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    app.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(kind);
    let world = app.world_mut();
    let camera = world
        .query_filtered::<Entity, With<TraceCamera>>()
        .single(world)
        .unwrap();
    *world.get_mut::<Transform>(camera).unwrap() = eye();
    let point = world
        .query_filtered::<Entity, With<TraceLight>>()
        .single(world)
        .unwrap();
    let floor = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    for x in -2..2 {
        for z in -2..1 {
            world.spawn((
                common::square(),
                TraceMaterial::default(),
                Transform::from_xyz(x as f32, -1.0, z as f32).with_rotation(floor),
            ));
        }
    }
    world.spawn((
        common::square(),
        TraceMaterial::default(),
        Transform::from_xyz(-0.5, -0.4, -1.0).with_rotation(floor),
    ));
    let spot = world
        .spawn((
            TraceLight {
                color: Vec3::new(1.0, 0.6, 0.3),
                ..TraceLight::spot(6.0, 0.3, 0.6)
            },
            Transform::from_xyz(0.3, 2.0, -0.5).looking_at(Vec3::new(0.0, -1.0, -0.5), Vec3::Z),
        ))
        .id();
    let sun = world
        .spawn((
            TraceLight::directional(0.4),
            Transform::from_xyz(0.0, 0.0, 0.0).looking_to(Vec3::new(1.0, -0.6, 0.2), Vec3::Y),
        ))
        .id();
    (app, [point, spot, sun])
}

#[test]
fn every_lights_shadow_rays_agree_with_brute_force_under_each_structure_and_mode() {
    for kind in AccelKind::ALL {
        for trace in [TraceMode::Packet, TraceMode::Single] {
            let (mut app, _) = lit_app(kind, trace);
            app.update();
            let want = common::brute_force_frame(&mut app);
            let got = app.world().resource::<TraceResult>().clone();
            let what = format!("{} {trace:?}", kind.name());
            assert!(common::agree(&what, &want, &got, 1) > 200, "{what}");
            assert_eq!(got.lights.len(), 3);
            for k in 0..3 {
                let shadowed = got.occluded_by(k).iter().filter(|&&o| o).count();
                assert!(
                    shadowed > 5,
                    "{what}: light {k} casts a shadow ({shadowed})"
                );
            }
        }
    }
}

/// The colour of each hit pixel from the formula: base × (ambient + (1 − ambient) ×
/// the camera's exposure × Σ over the lights whose shadow ray got through of irradiance × cosine), with
/// the normal of the square (facing the eye) and the light placed by hand.
#[test]
fn shaded_pixels_sum_the_lights_that_reach_them() {
    let (mut app, [_, spot, sun]) = lit_app(AccelKind::Bvh, TraceMode::Packet);
    {
        let world = app.world_mut();
        let mut cams = world.query::<&mut TraceCamera>();
        cams.single_mut(world).unwrap().exposure = 0.8;
    }
    app.update();
    let world = app.world();
    let r = world.resource::<TraceResult>().clone();
    let fb = world.resource::<Framebuffer>().pixels.clone();
    let params = world.resource::<ShadingSettings>().0;
    // The lights as placed by hand: the spot's axis toward the floor's centre, the sun's.
    let spot_dir = (Vec3::new(0.0, -1.0, -0.5) - Vec3::new(0.3, 2.0, -0.5)).normalize();
    let sun_dir = Vec3::new(1.0, -0.6, 0.2).normalize();
    // The lights in the frame's order (entity order), by kind.
    let index =
        |kind: fn(&LightKind) -> bool| r.lights.iter().position(|l| kind(&l.light.kind)).unwrap();
    let order = [
        index(|k| *k == LightKind::Point),
        index(|k| matches!(k, LightKind::Spot { .. })),
        index(|k| *k == LightKind::Directional),
    ];
    assert!(r.lights[order[1]].direction.abs_diff_eq(spot_dir, 1e-5));
    assert!(r.lights[order[2]].direction.abs_diff_eq(sun_dir, 1e-5));
    let (spot_light, sun_light) = (
        *world.get::<TraceLight>(spot).unwrap(),
        *world.get::<TraceLight>(sun).unwrap(),
    );
    let mut lit_by = [0usize; 3];
    for (i, hit) in r.primary.iter().enumerate() {
        let Some(hit) = hit else { continue };
        let (x, y) = (i as u32 % r.width, i as u32 / r.width);
        let view = kinetrace::trace::View::new(&eye().compute_affine(), 0.9, r.width, r.height);
        let p = view.origin + hit.t * view.dir(x, y);
        let n = Vec3::Y; // Every square lies flat, facing up toward the eye.
        let mut direct = Vec3::ZERO;
        // Point light: 1 cd at (1, 2, 5).
        let to = Vec3::new(1.0, 2.0, 5.0) - p;
        let e = [
            Vec3::ONE / to.length_squared() * n.dot(to.normalize()).max(0.0),
            {
                let v = Vec3::new(0.3, 2.0, -0.5) - p;
                let cos = spot_dir.dot(-v.normalize());
                let t = ((cos - 0.6f32.cos()) / (0.3f32.cos() - 0.6f32.cos())).clamp(0.0, 1.0);
                spot_light.color * spot_light.intensity * t * t / v.length_squared()
                    * n.dot(v.normalize()).max(0.0)
            },
            sun_light.color * sun_light.intensity * n.dot(-sun_dir).max(0.0),
        ];
        for k in 0..3 {
            if !r.occluded_by(order[k])[i] {
                direct += e[k];
                lit_by[k] += usize::from(e[k].max_element() > 0.0);
            }
        }
        let rgb = Vec3::splat(params.ambient) + (1.0 - params.ambient) * 0.8 * direct;
        let want = [rgb.x, rgb.y, rgb.z].map(linear_to_srgb8);
        let got = &fb[i][..3];
        for (c, (&w, &g)) in want.iter().zip(got).enumerate() {
            assert!(
                w.abs_diff(g) <= 1,
                "pixel ({x}, {y}) channel {c}: {w} vs {g}"
            );
        }
    }
    assert!(
        lit_by.iter().all(|&n| n > 20),
        "each light lights pixels: {lit_by:?}"
    );
}

#[test]
fn a_light_that_appears_moves_or_goes_changes_that_frame() {
    for kind in AccelKind::ALL {
        let (mut app, [_, spot, sun]) = lit_app(kind, TraceMode::Auto);
        let check = |app: &mut App, what: &str, lights: usize| {
            app.update();
            let want = common::brute_force_frame(app);
            let got = app.world().resource::<TraceResult>().clone();
            common::agree(&format!("{} {what}", kind.name()), &want, &got, 1);
            assert_eq!(got.lights.len(), lights, "{what}");
        };
        check(&mut app, "three lights", 3);
        app.world_mut().despawn(sun);
        check(&mut app, "the sun gone", 2);
        app.world_mut()
            .get_mut::<Transform>(spot)
            .unwrap()
            .translation
            .x = -1.5;
        check(&mut app, "the spot moved", 2);
        let lamp = app
            .world_mut()
            .spawn((TraceLight::point(3.0), Transform::from_xyz(-2.0, 0.5, 0.0)))
            .id();
        check(&mut app, "a lamp switched on", 3);
        app.world_mut().entity_mut(lamp).remove::<TraceLight>();
        check(&mut app, "the lamp switched off", 2);
    }
}
