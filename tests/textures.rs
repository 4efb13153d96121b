//! A checker-textured quad facing the camera, shaded with the ambient term alone (so each
//! pixel's linear colour is the albedo at its hit), against texel values worked out by hand
//! from where each pixel's ray meets the quad: the texture coordinates span two tiles, so the
//! wrap modes show; nearest and bilinear filters; a `KHR_texture_transform`; vertex colours.

mod common;

use std::sync::Arc;

use bevy_app::App;
use bevy_transform::components::Transform;
use glam::{Affine2, Vec2, Vec3, Vec4};
use kinetrace::engine::material::{Filter, Sampler, Texture, UvTransform, Wrap};
use kinetrace::prelude::*;
use kinetrace::shade::ShadingSettings;

/// 4 x 4 texels: red = column / 3, green = row / 3, blue 1 on the checker's white squares.
fn checker() -> Arc<Texture> {
    let texels = (0..4u32)
        .flat_map(|y| {
            (0..4).map(move |x| {
                let b = if (x + y).is_multiple_of(2) { 1.0 } else { 0.0 };
                Vec4::new(x as f32 / 3.0, y as f32 / 3.0, b, 1.0)
            })
        })
        .collect();
    Arc::new(Texture::new("checker", 4, 4, texels).unwrap())
}

/// The texel `(x, y)` of [`checker`].
fn texel(x: u32, y: u32) -> Vec3 {
    let b = if (x + y).is_multiple_of(2) { 1.0 } else { 0.0 };
    Vec3::new(x as f32 / 3.0, y as f32 / 3.0, b)
}

/// A quad over `[-1, 1]^2` at z = 0, with texture coordinates `(0, 0)` at its top left and
/// `(2, 2)` at its bottom right (two tiles each way), and vertex colours.
fn quad(colors: Option<Vec<Vec4>>) -> TraceMesh {
    let uvs = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (0.0, 2.0)].map(|(u, v)| Vec2::new(u, v));
    TraceMesh::new(TriangleMesh {
        colors,
        ..common::quad(uvs)
    })
}

/// One frame of the quad drawn with `material` (ambient 1: no light, the albedo itself);
/// returns each pixel's linear colour and the texture coordinate of its hit worked out from
/// the camera (None where the ray misses the quad).
fn frame(material: TraceMaterial, colors: Option<Vec<Vec4>>) -> Vec<(Vec3, Option<Vec2>)> {
    let size = 96;
    let mut app: App = common::small_app(size);
    {
        let world = app.world_mut();
        world.resource_mut::<ShadingSettings>().0.ambient = 1.0;
        world.resource_mut::<ShadingSettings>().0.hdr = true;
        world.resource_mut::<RenderSettings>().shadows = false;
        world.spawn((quad(colors), material, Transform::IDENTITY));
    }
    app.update();
    let fb = app.world().resource::<Framebuffer>();
    let view = kinetrace::trace::View::new(
        &Transform::from_xyz(0.0, 0.0, 5.0).compute_affine(),
        0.9,
        size,
        size,
    );
    (0..size * size)
        .map(|i| {
            let (x, y) = (i % size, i / size);
            let ray = view.ray(x, y);
            let t = -ray.origin.z / ray.dir.z;
            let p = ray.origin + t * ray.dir;
            let uv = (p.x.abs() < 1.0 && p.y.abs() < 1.0).then(|| Vec2::new(p.x + 1.0, 1.0 - p.y));
            (Vec3::from(fb.hdr[i as usize]), uv)
        })
        .collect()
}

fn sampler(wrap: Wrap, filter: Filter) -> Sampler {
    Sampler {
        wrap_u: wrap,
        wrap_v: wrap,
        mag: filter,
        min: filter,
    }
}

fn textured(sampler: Sampler, transform: Affine2) -> TraceMaterial {
    TraceMaterial {
        base_color_texture: Some(TextureRef {
            transform,
            ..TextureRef::new(checker(), sampler)
        }),
        ..TraceMaterial::default()
    }
}

/// The texel a nearest lookup of `uv` (wrapped by `wrap`) picks, by hand; `None` within a
/// hundredth of a texel of a texel edge, where rounding may pick either.
fn nearest(wrap: Wrap, uv: Vec2) -> Option<Vec3> {
    let index = |t: f32| -> Option<u32> {
        let x = t * 4.0;
        if (x - x.round()).abs() < 0.01 {
            return None;
        }
        let i = x.floor() as i32;
        Some(match wrap {
            Wrap::Repeat => i.rem_euclid(4),
            Wrap::ClampToEdge => i.clamp(0, 3),
            Wrap::MirroredRepeat => {
                let k = i.rem_euclid(8);
                if k < 4 { k } else { 7 - k }
            }
        } as u32)
    };
    Some(texel(index(uv.x)?, index(uv.y)?))
}

#[test]
fn nearest_texels_under_each_wrap_mode() {
    for wrap in [Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat] {
        let pixels = frame(
            textured(sampler(wrap, Filter::Nearest), Affine2::IDENTITY),
            None,
        );
        let mut checked = 0;
        for (i, (got, uv)) in pixels.iter().enumerate() {
            let Some(want) = uv.and_then(|uv| nearest(wrap, uv)) else {
                continue;
            };
            assert!(
                (*got - want).abs().max_element() < 1e-5,
                "{wrap:?}: pixel {i} at uv {uv:?}: {got} vs {want}"
            );
            checked += 1;
        }
        assert!(checked > 1000, "{wrap:?}: {checked} pixels checked");
    }
}

#[test]
fn bilinear_between_texel_centres() {
    // Clamped, so that the second tile is the edge texels stretched: check the first tile.
    let pixels = frame(
        textured(
            sampler(Wrap::ClampToEdge, Filter::Linear),
            Affine2::IDENTITY,
        ),
        None,
    );
    let mut checked = 0;
    for (got, uv) in pixels {
        let Some(uv) = uv.filter(|uv| uv.x < 1.0 && uv.y < 1.0) else {
            continue;
        };
        // By hand: the four texel centres around the point and their weights.
        let (x, y) = (uv.x * 4.0 - 0.5, uv.y * 4.0 - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let c = |i: f32, j: f32| texel(i.clamp(0.0, 3.0) as u32, j.clamp(0.0, 3.0) as u32);
        let want = (c(x0, y0) * (1.0 - fx) + c(x0 + 1.0, y0) * fx) * (1.0 - fy)
            + (c(x0, y0 + 1.0) * (1.0 - fx) + c(x0 + 1.0, y0 + 1.0) * fx) * fy;
        assert!(
            (got - want).abs().max_element() < 1e-3,
            "uv {uv}: {got} vs {want}"
        );
        checked += 1;
    }
    assert!(checked > 300, "{checked} pixels checked");
}

#[test]
fn the_texture_transform_moves_the_lookup() {
    // Half scale and an offset of one texel: uv' = uv / 2 + (0.25, 0).
    let m = UvTransform {
        offset: Vec2::new(0.25, 0.0),
        rotation: 0.0,
        scale: Vec2::splat(0.5),
    }
    .matrix();
    let pixels = frame(textured(sampler(Wrap::Repeat, Filter::Nearest), m), None);
    let mut checked = 0;
    for (got, uv) in pixels {
        let Some(want) = uv.and_then(|uv| nearest(Wrap::Repeat, uv * 0.5 + Vec2::new(0.25, 0.0)))
        else {
            continue;
        };
        assert!(
            (got - want).abs().max_element() < 1e-5,
            "uv {uv:?}: {got} vs {want}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked} pixels checked");
}

#[test]
fn vertex_colours_multiply_the_texture() {
    let colors = vec![
        Vec4::new(1.0, 0.5, 0.25, 1.0),
        Vec4::new(1.0, 0.5, 0.25, 1.0),
        Vec4::new(0.5, 1.0, 1.0, 1.0),
        Vec4::new(0.5, 1.0, 1.0, 1.0),
    ];
    let pixels = frame(
        textured(sampler(Wrap::Repeat, Filter::Nearest), Affine2::IDENTITY),
        Some(colors),
    );
    let mut checked = 0;
    for (got, uv) in pixels {
        let Some((uv, tex)) = uv.and_then(|uv| Some((uv, nearest(Wrap::Repeat, uv)?))) else {
            continue;
        };
        // The colour runs from the top row's to the bottom row's with v / 2.
        let s = uv.y / 2.0;
        let vc = Vec3::new(1.0, 0.5, 0.25).lerp(Vec3::new(0.5, 1.0, 1.0), s);
        let want = tex * vc;
        assert!(
            (got - want).abs().max_element() < 1e-4,
            "uv {uv}: {got} vs {want}"
        );
        checked += 1;
    }
    assert!(checked > 1000, "{checked} pixels checked");
}
