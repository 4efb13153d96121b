//! `--trace single` and `--trace packet` (and the packet edges 4, 8, 16) give the same frame:
//! every pixel's primary hit (distance bit for bit, triangle, entity) and shadow answer,
//! through the whole ECS schedule, on bundled scenes with instancing, skinning and morph
//! targets over several animation frames.

mod common;

use kinetrace::prelude::*;

/// The trace result of frames `frames` of `scene` at 48 x 40 pixels with `trace` / `packet`.
fn frames(scene: &str, trace: TraceMode, packet: u32, frames: &[u64]) -> Vec<TraceResult> {
    let settings = RenderSettings {
        width: 48,
        height: 40,
        tile: 8,
        trace,
        packet,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(
        &common::asset(scene),
        settings,
        kinetrace::Stages::TraceOnly,
    )
    .unwrap();
    frames
        .iter()
        .map(|&f| {
            sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
            sa.app.update();
            sa.app.world().resource::<TraceResult>().clone()
        })
        .collect()
}

/// What two frames must agree on for a pixel's primary hit: distance bits, triangle, entity.
fn key(h: &Option<Hit>) -> Option<(u32, u32, bevy_ecs::entity::Entity)> {
    h.map(|h| (h.t.to_bits(), h.prim, h.entity))
}

fn same(scene: &str, a: &TraceResult, b: &TraceResult, what: &str) {
    assert_eq!(a.primary.len(), b.primary.len());
    for (i, (x, y)) in a.primary.iter().zip(&b.primary).enumerate() {
        assert_eq!(key(x), key(y), "{scene} {what}: pixel {i} primary");
    }
    assert_eq!(a.occluded, b.occluded, "{scene} {what}: shadow rays");
}

#[test]
fn packets_and_single_rays_give_the_same_frames() {
    for scene in ["toys.glb", "fox.glb", "explode.glb", "robot.glb"] {
        let at = [0, 7, 23];
        let single = frames(scene, TraceMode::Single, 8, &at);
        assert!(
            single.iter().any(|r| r.primary.iter().any(Option::is_some)),
            "{scene}: nothing hit"
        );
        for packet in [4, 8, 16] {
            let packets = frames(scene, TraceMode::Packet, packet, &at);
            let auto = frames(scene, TraceMode::Auto, packet, &at);
            for (k, f) in at.iter().enumerate() {
                same(
                    scene,
                    &single[k],
                    &packets[k],
                    &format!("frame {f}, packet {packet}"),
                );
                same(
                    scene,
                    &single[k],
                    &auto[k],
                    &format!("frame {f}, auto {packet}"),
                );
            }
        }
    }
}

/// Every pixel of the trace stage's frame holds what its own protocol ray finds when traced
/// alone through the scene's structure (`Intersector::intersect` / `occluded`): the distance
/// bit for bit, the triangle and the entity, and the shadow answer. Packets and single rays
/// share the band's ray making and its copy into the frame, so comparing the two modes with
/// each other cannot see a pixel written to the wrong place; this can.
#[test]
fn every_pixel_holds_its_own_rays_answer() {
    use bevy_transform::components::GlobalTransform;
    use kinetrace::trace::{VertexBounds, View, shadow_ray, shadow_tnear};
    for scene in ["robot.glb", "toys.glb"] {
        for (trace, packet) in [
            (TraceMode::Single, 8),
            (TraceMode::Packet, 4),
            (TraceMode::Packet, 8),
            (TraceMode::Packet, 16),
        ] {
            let settings = RenderSettings {
                width: 64,
                height: 48,
                tile: 16,
                trace,
                packet,
                ..RenderSettings::default()
            };
            let mut sa = kinetrace::scene_app(
                &common::asset(scene),
                settings,
                kinetrace::Stages::TraceOnly,
            )
            .unwrap();
            sa.app.world_mut().resource_mut::<FrameClock>().frame = 9;
            sa.app.update();
            let world = sa.app.world_mut();
            let accel = world.resource::<SceneAccel>().0.clone().expect("published");
            let r = world.resource::<TraceResult>().clone();
            let light = r.lights.first().expect("a light").position;
            let mut cams = world.query::<(&TraceCamera, &GlobalTransform)>();
            let (cam, g) = cams.iter(world).next().expect("camera");
            let view = View::new(&g.affine(), cam.yfov, r.width, r.height);
            let mut vb = world.query::<&VertexBounds>();
            let bounds = vb.iter(world).fold(Aabb::EMPTY, |b, v| b.union(v.0));
            let tnear = shadow_tnear(&bounds);
            let mut s = TraversalStats::default();
            let mut hits = 0;
            for y in 0..r.height {
                for x in 0..r.width {
                    let i = (y * r.width + x) as usize;
                    let want = accel.intersect(&view.ray(x, y), &mut s);
                    let what = format!("{scene} {trace:?} {packet}: pixel ({x}, {y})");
                    assert_eq!(key(&r.primary[i]), key(&want), "{what}");
                    let occluded = want.is_some_and(|h| {
                        hits += 1;
                        accel.occluded(&shadow_ray(&view, x, y, h.t, light, tnear), &mut s)
                    });
                    assert_eq!(r.occluded[i], occluded, "{what}: shadow");
                }
            }
            assert!(hits > 100, "{scene}: {hits} pixels hit");
        }
    }
}
