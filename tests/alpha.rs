//! Alpha masks: a masked mesh's holes let primary and shadow rays through exactly as if the
//! transparent triangles were not there, under every structure kind and trace mode (masked
//! objects are traced through the BVH, one ray at a time), and a material turning masked or
//! opaque shows on that very frame.

mod common;

use std::sync::Arc;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::{Vec2, Vec3, Vec4};
use kinetrace::engine::material::{Filter, Sampler, Texture, Wrap};
use kinetrace::prelude::*;

/// Quads per side of the masked sheet.
const N: usize = 6;

/// The alpha of quad `(i, j)`: a checker of holes and solid quads, with two quads near the
/// cutoff (0.45 is a hole, 0.55 is not).
fn alpha(i: usize, j: usize) -> f32 {
    match (i, j) {
        (1, 4) => 0.45,
        (4, 1) => 0.55,
        _ if (i + j).is_multiple_of(2) => 0.0,
        _ => 1.0,
    }
}

/// An N x N texture holding each quad's alpha in its texel.
fn alpha_texture() -> TextureRef {
    let texels = (0..N)
        .flat_map(|j| (0..N).map(move |i| Vec4::new(1.0, 1.0, 1.0, alpha(i, j))))
        .collect();
    let sampler = Sampler {
        wrap_u: Wrap::ClampToEdge,
        wrap_v: Wrap::ClampToEdge,
        mag: Filter::Nearest,
        min: Filter::Nearest,
    };
    TextureRef::new(
        Arc::new(Texture::new("alpha", N as u32, N as u32, texels).unwrap()),
        sampler,
    )
}

/// An N x N sheet of quads over `[-1, 1]^2` at z = 0, each quad with its own four vertices
/// and texture coordinates inside its texel. With `holes`, the quads whose alpha is below
/// the cutoff are left out; returns the mesh and, per triangle, its index in the full sheet.
fn sheet(holes: bool) -> (TriangleMesh, Vec<u32>) {
    let mut mesh = TriangleMesh {
        name: "sheet".into(),
        tex_coords: vec![Vec::new()],
        ..Default::default()
    };
    let mut full_index = Vec::new();
    let step = 2.0 / N as f32;
    for j in 0..N {
        for i in 0..N {
            if holes && alpha(i, j) < 0.5 {
                continue;
            }
            let base = mesh.positions.len() as u32;
            let (x0, y0) = (-1.0 + i as f32 * step, -1.0 + j as f32 * step);
            for (dx, dy) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
                mesh.positions
                    .push(Vec3::new(x0 + dx * step, y0 + dy * step, 0.0));
                let inset = |d: f32| 0.1 + 0.8 * d;
                mesh.tex_coords[0].push(Vec2::new(
                    (i as f32 + inset(dx)) / N as f32,
                    (j as f32 + inset(dy)) / N as f32,
                ));
            }
            mesh.indices.push([base, base + 1, base + 2]);
            mesh.indices.push([base, base + 2, base + 3]);
            let q = (j * N + i) as u32;
            full_index.extend([2 * q, 2 * q + 1]);
        }
    }
    (mesh, full_index)
}

fn masked_material() -> TraceMaterial {
    TraceMaterial {
        base_color_texture: Some(alpha_texture()),
        alpha: AlphaMode::Mask { cutoff: 0.5 },
        ..TraceMaterial::default()
    }
}

/// A small app with the sheet (masked, or with its holes cut out) in front of a wall that
/// catches its shadow; returns the app and the sheet's entity.
fn app(kind: AccelKind, trace: TraceMode, masked: bool) -> (App, Entity) {
    let mut app = common::small_app(64);
    app.world_mut().resource_mut::<RenderSettings>().trace = trace;
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    app.world_mut().resource_mut::<AccelSettings>().mode = AccelMode::Fixed(kind);
    let world = app.world_mut();
    let (mesh, _) = sheet(!masked);
    let material = if masked {
        masked_material()
    } else {
        TraceMaterial::default()
    };
    let sheet = world
        .spawn((
            TraceMesh::new(mesh),
            material,
            Transform::from_rotation(glam::Quat::from_rotation_y(0.3)),
        ))
        .id();
    world.spawn((
        common::square(),
        TraceMaterial::default(),
        Transform::from_xyz(0.0, 0.0, -1.5).with_scale(Vec3::splat(6.0)),
    ));
    (app, sheet)
}

/// The masked frame's hits (sheet triangles named in the full sheet) equal the cut-out
/// frame's: with `exact` (both traced by the BVH) the same entity and triangle with `t`,
/// `u` and `v` bit for bit and the same shadow answers; otherwise (the cut-out sheet traced
/// by another kind, whose triangle test may differ in the last bits) as
/// [`common::agree`] has it.
fn assert_same_frame(
    what: &str,
    masked: &TraceResult,
    cut: &TraceResult,
    sheet: Entity,
    exact: bool,
) {
    let (_, full_index) = sheet_index();
    let mut cut = cut.clone();
    for h in cut.primary.iter_mut().flatten() {
        if h.entity == sheet {
            h.prim = full_index[h.prim as usize];
        }
    }
    let through = masked
        .primary
        .iter()
        .flatten()
        .filter(|h| h.entity != sheet)
        .count();
    assert!(
        through > 50,
        "{what}: rays went through the holes ({through})"
    );
    assert!(
        masked.occluded.iter().filter(|&&o| o).count() > 50,
        "{what}: the sheet casts a shadow"
    );
    if !exact {
        common::agree(what, &cut, masked, 2);
        return;
    }
    for (i, (m, c)) in masked.primary.iter().zip(&cut.primary).enumerate() {
        let bits = |h: &Option<Hit>| {
            h.map(|h| {
                (
                    h.entity,
                    h.prim,
                    h.t.to_bits(),
                    h.u.to_bits(),
                    h.v.to_bits(),
                )
            })
        };
        assert_eq!(bits(m), bits(c), "{what}: pixel {i}");
    }
    assert_eq!(masked.occluded, cut.occluded, "{what}: shadow answers");
}

fn sheet_index() -> (TriangleMesh, Vec<u32>) {
    sheet(true)
}

#[test]
fn holes_pass_primary_and_shadow_rays_as_if_cut_out() {
    for kind in AccelKind::ALL {
        for trace in [TraceMode::Single, TraceMode::Packet] {
            let what = format!("{kind:?} {trace:?}");
            let (mut masked, sheet) = app(kind, trace, true);
            let (mut cut, _) = app(kind, trace, false);
            masked.update();
            cut.update();
            let m = masked.world().resource::<TraceResult>();
            let c = cut.world().resource::<TraceResult>();
            assert_same_frame(&what, m, c, sheet, kind == AccelKind::Bvh);
        }
    }
}

#[test]
fn a_material_turning_masked_or_opaque_shows_that_frame() {
    let (mut app, sheet) = app(AccelKind::Bvh, TraceMode::Auto, false);
    // The full sheet, opaque: no ray reaches the wall through it.
    *app.world_mut().get_mut::<TraceMesh>(sheet).unwrap() = TraceMesh::new(sheet_full());
    app.update();
    let opaque = app.world().resource::<TraceResult>().clone();
    let (mut cut, _) = self::app(AccelKind::Bvh, TraceMode::Auto, false);
    cut.update();
    let cut = cut.world().resource::<TraceResult>().clone();
    // Masked from this frame on.
    app.world_mut().entity_mut(sheet).insert(masked_material());
    app.update();
    assert_same_frame(
        "turned masked",
        app.world().resource::<TraceResult>(),
        &cut,
        sheet,
        true,
    );
    // Opaque again: the first frame's hits.
    app.world_mut()
        .entity_mut(sheet)
        .insert(TraceMaterial::default());
    app.update();
    let again = app.world().resource::<TraceResult>();
    assert_eq!(again.primary, opaque.primary, "opaque again");
    assert_eq!(again.occluded, opaque.occluded);
    // And the material going away altogether leaves it opaque too.
    app.world_mut().entity_mut(sheet).insert(masked_material());
    app.update();
    app.world_mut().entity_mut(sheet).remove::<TraceMaterial>();
    app.update();
    assert_eq!(
        app.world().resource::<TraceResult>().primary,
        opaque.primary
    );
}

fn sheet_full() -> TriangleMesh {
    sheet(false).0
}

#[test]
fn the_bundled_fences_holes_show_the_cube_behind_it() {
    let mut app = common::scene_app("fence.glb", AccelMode::Auto);
    app.update();
    let world = app.world_mut();
    let mut named = world.query::<(Entity, &TraceMesh, Has<AlphaMasked>)>();
    let rows: Vec<(Entity, String, bool)> = named
        .iter(world)
        .map(|(e, m, masked)| (e, m.0.name.clone(), masked))
        .collect();
    let masked: Vec<&str> = rows.iter().filter(|r| r.2).map(|r| r.1.as_str()).collect();
    assert_eq!(masked, ["fence"], "only the fence is masked: {rows:?}");
    let cube = rows.iter().find(|r| r.1 == "cube").unwrap().0;
    let fence = rows.iter().find(|r| r.1 == "fence").unwrap().0;
    let r = app.world().resource::<TraceResult>();
    let hits = |e: Entity| r.primary.iter().flatten().filter(|h| h.entity == e).count();
    assert!(
        hits(cube) > 0 && hits(fence) > 0,
        "cube {} fence {}",
        hits(cube),
        hits(fence)
    );
}
