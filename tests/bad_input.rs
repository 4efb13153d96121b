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

#[expect(
    unsafe_code,
    reason = "a global allocator that refuses allocations above the cap"
)]
mod mutations {
    //! A mutation fuzzer for the glTF loader (cargo-fuzz needs a nightly toolchain, which this
    //! project's machines do not have): valid files from `assets/` (the seed corpus: a skinned,
    //! morphed, textured and masked file among them) changed a few places at a time, in their
    //! JSON (numbers made zero, negative, huge or off by one; keys removed; values replaced by the
    //! wrong kind) and in their binary chunk (floats made NaN, infinite or huge, bytes flipped),
    //! then loaded and, when they load, traced and shaded for two frames. No case may panic; a
    //! refused file's error must name it; no single allocation may exceed [`CAP`] (accessor
    //! counts are checked against their buffers before anything is allocated for them).
    //!
    //! `KINETRACE_MUTATIONS=N` runs `N` cases instead of the default few hundred, and
    //! `KINETRACE_MUTATION_SEED=S` starts from another seed (a long run's report gives both).

    use std::alloc::{GlobalAlloc, Layout, System};
    use std::panic::{AssertUnwindSafe, catch_unwind};
    use std::path::Path;
    use std::sync::atomic::{AtomicUsize, Ordering};

    use kinetrace::prelude::*;
    use serde_json::Value;

    /// The largest single allocation a case may make: far above anything the seed files need.
    const CAP: usize = 1 << 30;

    /// The system allocator, refusing (null, which aborts the test) any allocation above
    /// [`CAP`], and remembering the largest one asked for.
    struct Capped;

    static LARGEST: AtomicUsize = AtomicUsize::new(0);

    // SAFETY: every call is forwarded to `System` unchanged, but for refusals, which return
    // null as `GlobalAlloc` allows.
    unsafe impl GlobalAlloc for Capped {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
            if layout.size() > CAP {
                return std::ptr::null_mut();
            }
            // SAFETY: the caller's contract, passed on.
            unsafe { System.alloc(layout) }
        }

        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: the caller's contract, passed on.
            unsafe { System.dealloc(ptr, layout) }
        }

        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            LARGEST.fetch_max(new_size, Ordering::Relaxed);
            if new_size > CAP {
                return std::ptr::null_mut();
            }
            // SAFETY: the caller's contract, passed on.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: Capped = Capped;

    const SEEDS: [&str; 4] = ["features.glb", "fence.glb", "fox.glb", "CesiumMan.glb"];

    /// xorshift64*.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next() % n.max(1) as u64) as usize
        }
    }

    /// A GLB's JSON and binary chunks.
    fn split(glb: &[u8]) -> (Value, Vec<u8>) {
        let word = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
        let json_len = word(12);
        let json = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
        let bin_at = 20 + json_len;
        let bin = if bin_at + 8 <= glb.len() {
            glb[bin_at + 8..bin_at + 8 + word(bin_at)].to_vec()
        } else {
            Vec::new()
        };
        (json, bin)
    }

    /// Every number's place in `v`, as a path of keys and indices.
    fn numbers(v: &Value, path: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
        match v {
            Value::Number(_) => out.push(path.clone()),
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(Step::Index(i));
                    numbers(x, path, out);
                    path.pop();
                }
            }
            Value::Object(o) => {
                for (k, x) in o {
                    path.push(Step::Key(k.clone()));
                    numbers(x, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }

    /// Every object's place in `v` that has keys.
    fn objects(v: &Value, path: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
        match v {
            Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    path.push(Step::Index(i));
                    objects(x, path, out);
                    path.pop();
                }
            }
            Value::Object(o) => {
                if !o.is_empty() {
                    out.push(path.clone());
                }
                for (k, x) in o {
                    path.push(Step::Key(k.clone()));
                    objects(x, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }

    #[derive(Clone, Debug)]
    enum Step {
        Key(String),
        Index(usize),
    }

    fn at<'v>(v: &'v mut Value, path: &[Step]) -> &'v mut Value {
        path.iter().fold(v, |v, s| match s {
            Step::Key(k) => &mut v[k.as_str()],
            Step::Index(i) => &mut v[*i],
        })
    }

    /// One change to the file, described for the report.
    fn mutate(json: &mut Value, bin: &mut [u8], rng: &mut Rng) -> String {
        match rng.below(10) {
            0..=3 => {
                let mut all = Vec::new();
                numbers(json, &mut Vec::new(), &mut all);
                let path = &all[rng.below(all.len())];
                let slot = at(json, path);
                let old = slot.as_f64().unwrap_or(0.0);
                // Integers stay integers (or the parser refuses the wrong kind at once).
                let integral = slot.is_i64() || slot.is_u64();
                let near = |d: f64| -> Value {
                    if integral {
                        (old as i64 + d as i64).into()
                    } else {
                        (old + d).into()
                    }
                };
                let new: Value = match rng.below(12) {
                    0 => 0.into(),
                    1 => (-1).into(),
                    2 => near(1.0),
                    3 => near(-1.0),
                    4 => u32::MAX.into(),
                    5 => (1u64 << 31).into(),
                    6 => ((1u64 << 32) + rng.below(16) as u64).into(),
                    7 => i64::MIN.into(),
                    8 => 1e38.into(),
                    9 => (-1e38).into(),
                    10 => 1e-40.into(),
                    _ => near(rng.below(1 << 20) as f64 - (1 << 19) as f64 - old),
                };
                let what = format!("{path:?}: {old} -> {new}");
                *slot = new;
                what
            }
            4 | 5 => {
                let mut all = Vec::new();
                objects(json, &mut Vec::new(), &mut all);
                let path = all[rng.below(all.len())].clone();
                let obj = at(json, &path).as_object_mut().unwrap();
                let key = obj.keys().nth(rng.below(obj.len())).unwrap().clone();
                if rng.below(2) == 0 {
                    obj.remove(&key);
                    format!("{path:?}: {key} removed")
                } else {
                    let new = [
                        Value::Null,
                        Value::String("x".into()),
                        Value::Array(Vec::new()),
                        Value::Bool(true),
                    ][rng.below(4)]
                    .clone();
                    let what = format!("{path:?}: {key} -> {new}");
                    obj.insert(key, new);
                    what
                }
            }
            6..=8 if bin.len() >= 4 => {
                let i = rng.below(bin.len() / 4) * 4;
                let v = [
                    f32::NAN,
                    f32::INFINITY,
                    f32::NEG_INFINITY,
                    1e30,
                    -1e30,
                    f32::MIN_POSITIVE / 2.0,
                    -0.0,
                    f32::from_bits(rng.next() as u32),
                ][rng.below(8)];
                bin[i..i + 4].copy_from_slice(&v.to_le_bytes());
                format!("bin[{i}] = {v:e}")
            }
            _ if !bin.is_empty() => {
                let i = rng.below(bin.len());
                let b = rng.next() as u8;
                bin[i] ^= b | 1;
                format!("bin[{i}] ^= {b:#x}")
            }
            _ => "nothing".into(),
        }
    }

    /// Loads `path` and, when it loads, traces and shades two small frames. `Err` with the
    /// message when it panicked, or when the loader's error does not name the file.
    fn exercise(path: &Path) -> Result<(), String> {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let run = catch_unwind(AssertUnwindSafe(|| {
            let settings = RenderSettings {
                width: 24,
                height: 16,
                tile: 8,
                ..RenderSettings::default()
            };
            match kinetrace::scene_app(path, settings, kinetrace::Stages::Shaded) {
                Err(e) => {
                    let message = e.to_string();
                    if message.contains(&name) {
                        Ok(())
                    } else {
                        Err(format!("the error does not name the file: {message}"))
                    }
                }
                Ok(mut sa) => {
                    for f in [0, 7] {
                        sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
                        sa.app.update();
                    }
                    Ok(())
                }
            }
        }));
        match run {
            Ok(r) => r,
            Err(p) => Err(format!(
                "panicked: {}",
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default()
            )),
        }
    }

    #[test]
    fn mutated_gltf_files_load_or_are_refused_naming_the_file_without_panic() {
        let cases: usize = std::env::var("KINETRACE_MUTATIONS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(240);
        let seed: u64 = std::env::var("KINETRACE_MUTATION_SEED")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0x9E37_79B9_7F4A_7C15);
        let dir = tempfile::tempdir().unwrap();
        let seeds: Vec<(Value, Vec<u8>)> = SEEDS
            .iter()
            .map(|s| split(&std::fs::read(super::common::asset(s)).unwrap()))
            .collect();
        let mut rng = Rng(seed | 1);
        let (mut refused, mut loaded, mut failures) = (0, 0, Vec::new());
        for case in 0..cases {
            let k = rng.below(seeds.len());
            let (mut json, mut bin) = seeds[k].clone();
            let changes: Vec<String> = (0..1 + rng.below(3))
                .map(|_| mutate(&mut json, &mut bin, &mut rng))
                .collect();
            let path = dir.path().join(format!("case-{case}.glb"));
            std::fs::write(&path, super::common::glb(&json, &bin)).unwrap();
            let before = LARGEST.swap(0, Ordering::Relaxed);
            match exercise(&path) {
                Ok(()) => {
                    if kinetrace::gltf::load(&path).is_ok() {
                        loaded += 1;
                    } else {
                        refused += 1;
                    }
                }
                Err(e) => failures.push(format!("case {case} ({}: {changes:?}): {e}", SEEDS[k])),
            }
            LARGEST.fetch_max(before, Ordering::Relaxed);
            std::fs::remove_file(&path).unwrap();
            if (case + 1) % 10_000 == 0 {
                // A long run's progress, should it be stopped before the end.
                eprintln!(
                    "{} cases: {loaded} loaded and ran, {refused} refused, {} failed",
                    case + 1,
                    failures.len()
                );
            }
        }
        eprintln!(
            "{cases} mutated files from seed {seed}: {loaded} loaded and ran, {refused} refused, \
             {} failed; largest single allocation {} bytes",
            failures.len(),
            LARGEST.load(Ordering::Relaxed)
        );
        assert!(
            failures.is_empty(),
            "{} of {cases} cases failed:\n{}",
            failures.len(),
            failures.join("\n")
        );
    }
}
