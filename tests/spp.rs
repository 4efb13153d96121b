//! Samples per pixel: the samples are the strata centres (the same rays as the image traced
//! at that many times the pixels), the pixel is their mean in linear colour, and on a
//! high-contrast edge 4 and 16 samples come closer to a 64-sample reference than 1 does.

mod common;

use bevy_app::App;
use bevy_transform::components::Transform;
use glam::{Quat, Vec3, Vec4};
use kinetrace::prelude::*;
use kinetrace::shade::ShadingSettings;

/// A white square turned about the view axis (slanted edges) against the sky, lit by the
/// light beside the camera.
fn app(size: u32, spp: u32) -> App {
    let mut app = common::small_app(size);
    {
        let world = app.world_mut();
        world.resource_mut::<RenderSettings>().spp = spp;
        world.resource_mut::<ShadingSettings>().0.hdr = true;
        world.resource_mut::<FrameClock>().auto_advance = false;
        world.spawn((
            common::square(),
            TraceMaterial::color(Vec4::new(1.0, 1.0, 1.0, 1.0)),
            Transform::from_xyz(0.0, 0.0, 1.0)
                .with_rotation(Quat::from_rotation_z(0.37))
                .with_scale(Vec3::splat(2.5)),
        ));
    }
    app.update();
    app
}

fn hdr(app: &App) -> Vec<Vec3> {
    let fb = app.world().resource::<Framebuffer>();
    assert_eq!(fb.hdr.len(), (fb.width * fb.height) as usize);
    fb.hdr.iter().map(|&c| Vec3::from(c)).collect()
}

#[test]
fn samples_are_the_strata_centres_and_pixels_their_mean() {
    let (size, k) = (12u32, 3u32);
    let many = app(size, k * k);
    let fine = app(size * k, 1);
    // The same rays: the fine image's pixels are the samples.
    let (a, b) = (
        many.world().resource::<TraceResult>(),
        fine.world().resource::<TraceResult>(),
    );
    assert_eq!((a.width, a.height, a.spp_edge), (size * k, size * k, k));
    assert_eq!(a.primary, b.primary, "the samples' hits");
    assert_eq!(a.occluded, b.occluded, "the samples' shadows");
    // Each pixel: the mean of its k x k samples' linear colours.
    let (got, fine_px) = (hdr(&many), hdr(&fine));
    let w = (size * k) as usize;
    for y in 0..size as usize {
        for x in 0..size as usize {
            let mut sum = Vec3::ZERO;
            for j in 0..k as usize {
                for i in 0..k as usize {
                    sum += fine_px[(y * k as usize + j) * w + x * k as usize + i];
                }
            }
            let want = sum / (k * k) as f32;
            let g = got[y * size as usize + x];
            assert!(
                (g - want).abs().max_element() <= 1e-6 * want.max_element().max(1.0),
                "pixel ({x}, {y}): {g} vs {want}"
            );
        }
    }
    let fb = many.world().resource::<Framebuffer>();
    assert_eq!((fb.width, fb.height), (size, size));
}

#[test]
fn more_samples_come_closer_to_the_reference_on_an_edge() {
    let size = 24;
    let reference = hdr(&app(size, 64));
    let error = |spp: u32| {
        let img = hdr(&app(size, spp));
        let sq: f32 = img
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).length_squared())
            .sum();
        let worst = img
            .iter()
            .zip(&reference)
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0f32, f32::max);
        ((sq / img.len() as f32).sqrt(), worst)
    };
    let (e1, w1) = error(1);
    let (e4, w4) = error(4);
    let (e16, w16) = error(16);
    assert!(e1 > 0.01, "the edge aliases at one sample: rmse {e1}");
    assert!(e4 < 0.6 * e1, "4 spp: rmse {e4} against {e1} at 1");
    assert!(e16 < 0.6 * e4, "16 spp: rmse {e16} against {e4} at 4");
    assert!(w16 < 0.5 * w1 && w4 < w1, "worst pixel: {w1} {w4} {w16}");
}
