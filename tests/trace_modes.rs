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
    let mut sa = kinetrace::scene_app(&common::asset(scene), settings, false).unwrap();
    frames
        .iter()
        .map(|&f| {
            sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
            sa.app.update();
            sa.app.world().resource::<TraceResult>().clone()
        })
        .collect()
}

fn same(scene: &str, a: &TraceResult, b: &TraceResult, what: &str) {
    assert_eq!(a.primary.len(), b.primary.len());
    let key = |h: &Option<Hit>| h.map(|h| (h.t.to_bits(), h.prim, h.entity));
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
