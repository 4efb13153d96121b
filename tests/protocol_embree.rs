//! `kinetrace bench`'s per-frame results agree with the Embree reference harness
//! (`../shared/tools/embree-bench`) within the protocol's tolerance: `hits` and `occluded` to
//! 0.01 % of the pixel count, `sum_t` to 1e-4 relative. The reference numbers are fixtures
//! (`tests/fixtures/embree/`, with the command that made them).

mod common;

use kinetrace::prelude::*;

struct Reference {
    frame: u64,
    hits: u64,
    sum_t: f64,
    occluded: u64,
}

fn references(scene: &str) -> Vec<Reference> {
    let path = format!(
        "{}/tests/fixtures/embree/{scene}.jsonl",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            Reference {
                frame: v["frame"].as_u64().unwrap(),
                hits: v["hits"].as_u64().unwrap(),
                sum_t: v["sum_t"].as_f64().unwrap(),
                occluded: v["occluded"].as_u64().unwrap(),
            }
        })
        .collect()
}

fn check(scene: &str) {
    let mut sa = kinetrace::scene_app(
        &common::asset(&format!("{scene}.glb")),
        RenderSettings::default(),
        kinetrace::Stages::TraceOnly,
    )
    .unwrap();
    let pixels = 1024.0 * 1024.0;
    for r in references(scene) {
        sa.app.world_mut().resource_mut::<FrameClock>().frame = r.frame;
        sa.app.update();
        let s = sa.app.world().resource::<FrameStats>();
        let tol = (1e-4 * pixels) as i64;
        let (dh, d_occ) = (
            s.hits as i64 - r.hits as i64,
            s.occluded as i64 - r.occluded as i64,
        );
        let dt = (s.sum_t - r.sum_t).abs() / r.sum_t;
        println!(
            "{scene} frame {}: hits {} ({dh:+}), occluded {} ({d_occ:+}), sum_t rel {dt:.2e}",
            r.frame, s.hits, s.occluded
        );
        assert!(
            dh.abs() <= tol,
            "{scene} frame {}: hits {} vs Embree {}",
            r.frame,
            s.hits,
            r.hits
        );
        assert!(
            d_occ.abs() <= tol,
            "{scene} frame {}: occluded {} vs Embree {}",
            r.frame,
            s.occluded,
            r.occluded
        );
        assert!(
            dt <= 1e-4,
            "{scene} frame {}: sum_t {} vs Embree {}",
            r.frame,
            s.sum_t,
            r.sum_t
        );
    }
}

#[test]
fn bunny_matches_embree() {
    check("bunny");
}

#[test]
fn dragon_matches_embree() {
    check("dragon");
}

#[test]
fn toys_frames_0_30_59_match_embree() {
    check("toys");
}

#[test]
fn fox_frames_0_15_30_45_match_embree() {
    check("fox");
}

#[test]
fn robot_frames_0_15_30_45_match_embree() {
    check("robot");
}

#[test]
fn marbles_frames_0_15_30_45_match_embree() {
    check("marbles");
}

#[test]
fn explode_frames_0_15_30_45_match_embree() {
    check("explode");
}
