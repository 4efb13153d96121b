//! Morph targets that move texture coordinates: the frame whose weight changes is drawn (and,
//! for an alpha-masked material, traced) exactly as the same quad with those coordinates
//! baked into its mesh, texel for texel and hit for hit; and a weight back at zero gives the
//! unmorphed image again in that very frame.

mod common;

use std::sync::Arc;

use bevy_app::App;
use bevy_ecs::entity::Entity;
use bevy_transform::components::Transform;
use glam::{Vec2, Vec4};
use kinetrace::animation::{MorphTarget, MorphTargets, MorphWeights};
use kinetrace::engine::material::{Filter, Sampler, Texture, Wrap};
use kinetrace::prelude::*;
use kinetrace::shade::ShadingSettings;

/// 8 x 8 texels, every texel its own colour; alpha 0 (a hole) on one texel in three.
fn texture() -> TextureRef {
    let texels = (0..64u32)
        .map(|i| {
            let a = if i % 3 == 0 { 0.0 } else { 1.0 };
            Vec4::new((i % 8) as f32 / 7.0, (i / 8) as f32 / 7.0, 0.5, a)
        })
        .collect();
    let sampler = Sampler {
        wrap_u: Wrap::Repeat,
        wrap_v: Wrap::Repeat,
        mag: Filter::Nearest,
        min: Filter::Nearest,
    };
    TextureRef::new(
        Arc::new(Texture::new("texels", 8, 8, texels).unwrap()),
        sampler,
    )
}

/// The morph's displacement of every texture coordinate (three texels right, one down).
const SHIFT: Vec2 = Vec2::new(3.0 / 8.0, 1.0 / 8.0);

/// The quad of `common::quad` with texture coordinates spanning the image once, moved by
/// `shift`.
fn quad(shift: Vec2) -> TriangleMesh {
    common::quad(
        [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)].map(|(u, v)| Vec2::new(u, v) + shift),
    )
}

fn material(masked: bool) -> TraceMaterial {
    TraceMaterial {
        base_color_texture: Some(texture()),
        alpha: if masked {
            AlphaMode::Mask { cutoff: 0.5 }
        } else {
            AlphaMode::Opaque
        },
        ..TraceMaterial::default()
    }
}

fn app() -> App {
    let mut app = common::small_app(64);
    let world = app.world_mut();
    world.resource_mut::<ShadingSettings>().0.ambient = 1.0;
    world.resource_mut::<RenderSettings>().shadows = false;
    app
}

/// The quad with one morph target displacing every texture coordinate by [`SHIFT`], at
/// `weight`; its app and entity.
fn morphed(masked: bool, weight: f32) -> (App, Entity) {
    let mut app = app();
    let target = MorphTarget {
        tex_coords: vec![Some(vec![SHIFT; 4])],
        ..Default::default()
    };
    let e = app
        .world_mut()
        .spawn((
            TraceMesh::new(quad(Vec2::ZERO)),
            material(masked),
            Transform::IDENTITY,
            MorphTargets(Arc::new([target])),
            MorphWeights(vec![weight]),
            PosedVertices::default(),
        ))
        .id();
    app.update();
    (app, e)
}

/// The quad with its texture coordinates moved by `shift` in the mesh itself.
fn baked(masked: bool, shift: Vec2) -> App {
    let mut app = app();
    app.world_mut().spawn((
        TraceMesh::new(quad(shift)),
        material(masked),
        Transform::IDENTITY,
    ));
    app.update();
    app
}

fn pixels(app: &App) -> Vec<[u8; 4]> {
    app.world().resource::<Framebuffer>().pixels.clone()
}

/// Each pixel's hit triangle and barycentrics (the entity aside), or none.
fn hits(app: &App) -> Vec<Option<(u32, u32, u32, u32)>> {
    app.world()
        .resource::<TraceResult>()
        .primary
        .iter()
        .map(|h| h.map(|h| (h.prim, h.t.to_bits(), h.u.to_bits(), h.v.to_bits())))
        .collect()
}

#[test]
fn a_morph_moves_the_texture_as_baked_coordinates_do() {
    let (mut app, e) = morphed(false, 1.0);
    let shifted = pixels(&baked(false, SHIFT));
    let plain = pixels(&baked(false, Vec2::ZERO));
    assert_ne!(shifted, plain, "the shift shows");
    assert_eq!(pixels(&app), shifted, "weight 1: the baked shift");
    // Half the weight: half the shift, in the frame the weight changes.
    app.world_mut().get_mut::<MorphWeights>(e).unwrap().0[0] = 0.5;
    app.update();
    assert_eq!(
        pixels(&app),
        pixels(&baked(false, SHIFT * 0.5)),
        "weight 0.5"
    );
    // Back to zero: the mesh's own coordinates, that very frame.
    app.world_mut().get_mut::<MorphWeights>(e).unwrap().0[0] = 0.0;
    app.update();
    assert_eq!(pixels(&app), plain, "weight 0");
}

#[test]
fn a_morph_moves_the_holes_of_an_alpha_mask() {
    let (mut app, e) = morphed(true, 1.0);
    let shifted = baked(true, SHIFT);
    let plain = baked(true, Vec2::ZERO);
    assert_ne!(hits(&shifted), hits(&plain), "the holes move");
    assert_eq!(hits(&app), hits(&shifted), "weight 1: the baked holes");
    assert_eq!(pixels(&app), pixels(&shifted));
    app.world_mut().get_mut::<MorphWeights>(e).unwrap().0[0] = 0.0;
    app.update();
    assert_eq!(
        hits(&app),
        hits(&plain),
        "weight 0: the mesh's holes, that frame"
    );
    assert_eq!(pixels(&app), pixels(&plain));
}
