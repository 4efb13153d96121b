//! The command line on bad input: a message naming the file and the problem, a non-zero exit,
//! no panic, no half-written output. And on scenes lacking a camera or a light: a warning and
//! a default.

mod common;

use common::text;

use std::path::Path;
use std::process::{Command, Output};

const GOOD: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

fn kinetrace(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kinetrace"))
        .args(args)
        .output()
        .expect("run kinetrace")
}

/// Renders `scene` to a PNG in `dir` and asserts failure with a message naming the file and
/// containing `expect`, and that no image (or temporary file) was left.
fn assert_fails(dir: &Path, scene: &Path, expect: &str) {
    let out = dir.join("out.png");
    let o = kinetrace(&[
        "render",
        scene.to_str().unwrap(),
        "--size",
        "16x16",
        "--out",
        out.to_str().unwrap(),
    ]);
    let msg = text(&o);
    assert!(!o.status.success(), "must fail: {msg}");
    assert!(!msg.contains("panicked"), "no panic: {msg}");
    let name = scene.file_name().unwrap().to_str().unwrap();
    assert!(msg.contains(name), "names the file {name}: {msg}");
    assert!(
        msg.to_lowercase().contains(&expect.to_lowercase()),
        "says {expect:?}: {msg}"
    );
    let left: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name())
        .filter(|n| n.to_string_lossy().contains("out"))
        .collect();
    assert!(left.is_empty(), "no output left behind: {left:?}");
    let info = kinetrace(&["info", scene.to_str().unwrap()]);
    assert!(
        !info.status.success() && !text(&info).contains("panicked"),
        "info fails cleanly too"
    );
}

#[test]
fn a_missing_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    assert_fails(dir.path(), &dir.path().join("nowhere.glb"), "nowhere.glb");
}

#[test]
fn a_file_that_is_not_gltf_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.glb");
    std::fs::write(&p, "this is not a glTF file\n").unwrap();
    assert_fails(dir.path(), &p, "notes.glb");
}

#[test]
fn a_truncated_glb_is_refused_at_every_length() {
    let dir = tempfile::tempdir().unwrap();
    let whole = common::triangle_glb(GOOD, [0, 1, 2], true, true);
    for cut in [4, 12, 20, 40, whole.len() / 2, whole.len() - 3] {
        let p = dir.path().join(format!("cut{cut}.glb"));
        std::fs::write(&p, &whole[..cut]).unwrap();
        assert_fails(dir.path(), &p, &format!("cut{cut}.glb"));
        std::fs::remove_file(&p).unwrap();
    }
}

#[test]
fn non_finite_positions_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bad) in [("nan.glb", f32::NAN), ("inf.glb", f32::INFINITY)] {
        let mut pos = GOOD;
        pos[1][2] = bad;
        let p = dir.path().join(name);
        std::fs::write(&p, common::triangle_glb(pos, [0, 1, 2], true, true)).unwrap();
        assert_fails(dir.path(), &p, "finite");
        std::fs::remove_file(&p).unwrap();
    }
}

#[test]
fn indices_out_of_range_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("index.glb");
    std::fs::write(&p, common::triangle_glb(GOOD, [0, 1, 7], true, true)).unwrap();
    assert_fails(dir.path(), &p, "range");
}

#[test]
fn a_scene_without_camera_or_light_renders_with_defaults_and_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bare.glb");
    std::fs::write(&p, common::triangle_glb(GOOD, [0, 1, 2], false, false)).unwrap();
    let out = dir.path().join("bare.png");
    let o = kinetrace(&[
        "render",
        p.to_str().unwrap(),
        "--size",
        "32x32",
        "--out",
        out.to_str().unwrap(),
    ]);
    let msg = text(&o);
    assert!(o.status.success(), "{msg}");
    assert!(
        msg.contains("warning") && msg.to_lowercase().contains("camera"),
        "{msg}"
    );
    assert!(msg.to_lowercase().contains("light"), "{msg}");
    let img = image::open(&out).unwrap().to_rgba8();
    let centre = img.get_pixel(16, 16).0;
    let corner = img.get_pixel(0, 0).0;
    assert_ne!(
        centre, corner,
        "the default camera frames the triangle: centre is not sky"
    );
}

#[test]
fn bad_arguments_are_refused_without_panic() {
    // Each bad argument, and words its message must hold (naming the option and the problem;
    // a negative number is given as `--flag=-x`, else clap refuses it as an unknown flag).
    let cases: [(&[&str], &[&str]); 11] = [
        (
            &["render", "x.glb", "--size", "0x5", "--out", "a.png"],
            &["--size", "0x5", "1 to 16384"],
        ),
        (
            &["render", "x.glb", "--frames", "3..1", "--out", "a.png"],
            &["--frames", "3..1", "empty"],
        ),
        (
            &["bench", "assets/toys.glb", "--frames", "0"],
            &["--frames", "empty"],
        ),
        (
            &["bench", "assets/toys.glb", "--packet", "5"],
            &["--packet", "4, 8 or 16"],
        ),
        (
            &["tradeoff", "assets/toys.glb", "--repeat", "0"],
            &["--repeat", "0", "at least 1"],
        ),
        (
            &["tradeoff", "assets/toys.glb", "--thresholds=-0.1"],
            &["--thresholds", "-0.1", "positive fraction"],
        ),
        (
            &["bench", "assets/toys.glb", "--accel", "octree"],
            &["--accel", "octree", "auto, bvh, grid, kdtree"],
        ),
        (
            &["bench", "assets/toys.glb", "--triangle", "pluecker"],
            &["--triangle", "pluecker", "watertight, moller-trumbore"],
        ),
        (
            &["bench", "assets/toys.glb", "--restructure=-0.5"],
            &["--restructure", "-0.5", "0 or more"],
        ),
        (
            &[
                "bench",
                "assets/toys.glb",
                "--accel",
                "grid",
                "--grid-density",
                "0",
            ],
            &["--grid-density", "positive"],
        ),
        (
            &[
                "bench",
                "assets/toys.glb",
                "--accel",
                "grid",
                "--grid-mailbox",
                "maybe",
            ],
            &["--grid-mailbox", "maybe", "on, off"],
        ),
    ];
    for (args, words) in cases {
        let o = kinetrace(args);
        let t = text(&o);
        assert!(
            !o.status.success() && !t.contains("panicked"),
            "{args:?}: {t}"
        );
        for w in words {
            assert!(t.contains(w), "{args:?}: {w:?} not in: {t}");
        }
    }
    let o = kinetrace(&["render", "assets/toys.glb", "--out", "/no/such/dir/a.png"]);
    assert!(
        !o.status.success() && text(&o).contains("/no/such/dir"),
        "{}",
        text(&o)
    );
}

#[test]
fn the_triangle_test_option_reaches_the_bvh_and_agrees_with_the_default() {
    let run = |test: &str| {
        let o = kinetrace(&[
            "bench",
            "assets/toys.glb",
            "--frames",
            "1",
            "--size",
            "128",
            "--json",
            "--accel",
            "bvh",
            "--triangle",
            test,
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let out = String::from_utf8_lossy(&o.stdout).to_string();
        let summary = out
            .lines()
            .find(|l| l.contains("\"summary\":true"))
            .expect("a summary line")
            .to_string();
        let frame = out
            .lines()
            .find(|l| l.contains("\"frame\":0"))
            .expect("a frame row")
            .to_string();
        let field = |l: &str, k: &str| -> String {
            let at = l.find(&format!("\"{k}\":")).expect("field") + k.len() + 3;
            l[at..]
                .split([',', '}'])
                .next()
                .expect("value")
                .trim_matches('"')
                .to_string()
        };
        (
            field(&summary, "triangle"),
            field(&frame, "hits"),
            field(&frame, "occluded"),
        )
    };
    let (wt, wt_hits, wt_occ) = run("watertight");
    let (mt, mt_hits, mt_occ) = run("moller-trumbore");
    assert_eq!(wt, "watertight");
    assert_eq!(mt, "moller-trumbore");
    // The protocol's tolerance: 0.01 % of the pixels (128², so 1 pixel).
    let close = |a: &str, b: &str| {
        let (a, b): (i64, i64) = (a.parse().unwrap(), b.parse().unwrap());
        (a - b).abs() <= 1
    };
    assert!(close(&wt_hits, &mt_hits), "hits {wt_hits} vs {mt_hits}");
    assert!(close(&wt_occ, &mt_occ), "occluded {wt_occ} vs {mt_occ}");
}

#[test]
fn samples_per_pixel_must_be_a_square_and_the_frame_not_too_large() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let scene = common::asset("fox.glb");
    let run = |spp: &str, size: &str| {
        kinetrace(&[
            "render",
            scene.to_str().unwrap(),
            "--spp",
            spp,
            "--size",
            size,
            "--out",
            out.to_str().unwrap(),
        ])
    };
    for (spp, size, says) in [
        ("3", "16", "square"),
        ("0", "16", "square"),
        ("abc", "16", "number"),
        ("256", "1024", "samples a frame"),
    ] {
        let o = run(spp, size);
        let msg = text(&o);
        assert!(
            !o.status.success(),
            "--spp {spp} --size {size} must fail: {msg}"
        );
        assert!(
            !msg.contains("panicked") && msg.contains(says),
            "{spp}: {msg}"
        );
        assert!(!out.exists(), "nothing written");
    }
    let o = run("4", "16");
    assert!(o.status.success(), "{}", text(&o));
    assert!(out.exists());
}
