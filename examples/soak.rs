//! A soak run: many frames of an animated scene under the default update strategy (auto),
//! watching what must not drift over time: the resident memory (sampled every `--sample`
//! frames), each refitted tree's degradation against the rebuild threshold, and the frames
//! themselves, checked every `--check` frames against a second app that rebuilds every
//! structure every frame (the same primary hits: misses alike, each hit's `t` within 1e-5
//! relative, the same triangle but on exact ties).
//!
//! ```text
//! cargo run --release --example soak -- SCENE.glb [--frames 10000] [--size 256]
//!     [--sample 100] [--check 500] [--out soak.csv]
//! ```
//!
//! Writes one CSV row per sample (frame, resident KiB, the largest degradation seen since
//! the last sample, rebuilds so far, the frame's milliseconds) and prints a summary; exits 1
//! when a checked frame differs. Not a test: its figures depend on the machine, and a
//! 10,000-frame run takes minutes.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use kinetrace::bvh::UpdateSettings;
use kinetrace::prelude::*;

struct Args {
    scene: PathBuf,
    frames: u64,
    size: u32,
    sample: u64,
    check: u64,
    out: PathBuf,
}

fn args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut a = Args {
        scene: PathBuf::new(),
        frames: 10_000,
        size: 256,
        sample: 100,
        check: 500,
        out: PathBuf::from("soak.csv"),
    };
    let num = |v: Option<String>, what: &str| -> Result<u64, String> {
        v.and_then(|s| s.parse().ok())
            .filter(|&n| n > 0)
            .ok_or(format!("{what} needs a positive number"))
    };
    while let Some(x) = it.next() {
        match x.as_str() {
            "--frames" => a.frames = num(it.next(), "--frames")?,
            "--size" => a.size = num(it.next(), "--size")? as u32,
            "--sample" => a.sample = num(it.next(), "--sample")?,
            "--check" => a.check = num(it.next(), "--check")?,
            "--out" => a.out = it.next().ok_or("--out needs a file")?.into(),
            s if !s.starts_with("--") && a.scene.as_os_str().is_empty() => a.scene = s.into(),
            s => return Err(format!("unknown argument {s}")),
        }
    }
    if a.scene.as_os_str().is_empty() {
        return Err(
            "usage: soak SCENE.glb [--frames N] [--size PX] [--sample N] [--check N] [--out F]"
                .into(),
        );
    }
    Ok(a)
}

/// Resident memory in KiB (`VmRSS` of /proc/self/status; 0 where there is none).
fn resident_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

fn app(a: &Args, update: UpdateSettings) -> Result<SceneApp, String> {
    let settings = RenderSettings {
        width: a.size,
        height: a.size,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(&a.scene, settings, kinetrace::Stages::TraceOnly)
        .map_err(|e| e.to_string())?;
    sa.app.insert_resource(update);
    Ok(sa)
}

fn run_frame(sa: &mut SceneApp, f: u64) {
    sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
    sa.app.update();
}

/// Pixels whose primary hits differ: one a miss, `t` beyond 1e-5 relative, or another
/// triangle at a different `t`.
fn differing(want: &TraceResult, got: &TraceResult) -> usize {
    want.primary
        .iter()
        .zip(&got.primary)
        .filter(|(w, g)| match (w, g) {
            (None, None) => false,
            (Some(w), Some(g)) => {
                let close = (w.t - g.t).abs() <= 1e-5 * w.t.abs().max(1e-30);
                !close || (w.prim != g.prim && w.t != g.t)
            }
            _ => true,
        })
        .count()
}

fn main() {
    let a = match args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("soak: {e}");
            std::process::exit(2);
        }
    };
    let (mut auto, mut rebuild) = match (
        app(&a, UpdateSettings::auto()),
        app(&a, UpdateSettings::rebuild()),
    ) {
        (Ok(x), Ok(y)) => (x, y),
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("soak: {e}");
            std::process::exit(2);
        }
    };
    let threshold = UpdateSettings::auto().rebuild_threshold;
    let mut csv = match std::fs::File::create(&a.out) {
        Ok(f) => std::io::BufWriter::new(f),
        Err(e) => {
            eprintln!("soak: {}: {e}", a.out.display());
            std::process::exit(2);
        }
    };
    writeln!(csv, "frame,resident_kib,max_degradation,rebuilds,frame_ms").unwrap();
    let (mut worst, mut worst_ever, mut rebuilds, mut refits) = (0.0f32, 0.0f32, 0u64, 0u64);
    let (mut checked, mut wrong) = (0u64, 0u64);
    let mut rss = Vec::new();
    let start = Instant::now();
    for f in 0..a.frames {
        let t = Instant::now();
        run_frame(&mut auto, f);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let stats = auto.app.world().resource::<FrameStats>();
        // A refitted tree is the one auto keeps: its degradation must stay at or under the
        // threshold (past it, auto rebuilds or restructures instead).
        for o in &stats.objects {
            if o.action == kinetrace::engine::UpdateAction::Refit {
                worst = worst.max(o.degradation);
            }
        }
        rebuilds += stats.object_builds;
        refits += stats.object_refits;
        if (f + 1) % a.sample == 0 {
            let kib = resident_kib();
            rss.push((f + 1, kib));
            writeln!(csv, "{},{kib},{worst},{rebuilds},{ms:.3}", f + 1).unwrap();
            worst_ever = worst_ever.max(worst);
            worst = 0.0;
        }
        if f % a.check == 0 {
            run_frame(&mut rebuild, f);
            let d = differing(
                rebuild.app.world().resource::<TraceResult>(),
                auto.app.world().resource::<TraceResult>(),
            );
            checked += 1;
            if d > 0 {
                wrong += 1;
                eprintln!("frame {f}: {d} pixels differ from rebuilding every frame");
            }
        }
    }
    csv.flush().unwrap();
    let after_warmup: Vec<u64> = rss.iter().skip(rss.len() / 10).map(|&(_, k)| k).collect();
    let (lo, hi) = (
        after_warmup.iter().min().copied().unwrap_or(0),
        after_warmup.iter().max().copied().unwrap_or(0),
    );
    println!(
        "{}: {} frames in {:.1} s; resident memory after the first tenth {lo}-{hi} KiB (first sample {} KiB, last {}); \
         largest degradation of a refitted tree {worst_ever:.4} (threshold {threshold}); {rebuilds} rebuilds, {refits} refits; \
         {checked} frames checked against rebuilding every frame, {wrong} differing",
        a.scene.display(),
        a.frames,
        start.elapsed().as_secs_f64(),
        rss.first().map_or(0, |r| r.1),
        rss.last().map_or(0, |r| r.1),
    );
    if wrong > 0 {
        std::process::exit(1);
    }
}
