//! `kinetrace tradeoff`: the user's choice between update strategies, measured. For each
//! configuration (refit only, rebuild every frame, auto with several rebuild thresholds) the
//! protocol sequence is run (warm-up pass, then timed pass) and the whole sequence's total
//! time (update + primary + shadow) and primary Mrays/s are reported, as a table and as a
//! plot of per-frame time. With `--repeat N` the configurations run in N rounds, each round
//! running every configuration once (so a slow spell of the machine falls on all of them),
//! and each configuration keeps its fastest sequence.

use std::path::PathBuf;

use clap::Args;
use kinetrace::Error;
use kinetrace::prelude::*;

use super::plot::{Series, line_plot};
use super::{SceneOptions, UpdateChoice};

/// Arguments of `tradeoff`.
#[derive(Args, Debug)]
pub struct TradeoffArgs {
    /// The glTF 2.0 file (.glb or .gltf).
    pub scene: PathBuf,
    /// Frames N (0..N), A..B (B excluded) or A..=B.
    #[arg(long, default_value = "60", value_parser = super::parse_frames)]
    pub frames: std::ops::Range<u64>,
    /// Rebuild thresholds of the auto configurations, as fractions (default: 0.01, the
    /// shipped default, 0.1, 0.2, 0.35 and 0.5).
    #[arg(long, value_delimiter = ',')]
    pub thresholds: Vec<f32>,
    /// Image size, N or WxH.
    #[arg(long, default_value = "1024", value_parser = super::parse_size)]
    pub size: (u32, u32),
    /// Write a plot of per-frame total time to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Play only this clip.
    #[arg(long)]
    pub clip: Option<String>,
    /// Also run each auto threshold with full rebuilds instead of restructures.
    #[arg(long)]
    pub full_rebuilds: bool,
    /// Rounds over all configurations; each keeps its fastest sequence.
    #[arg(long, default_value_t = 1)]
    pub repeat: u32,
}

/// One configuration's result.
struct Outcome {
    label: String,
    total_ms: f64,
    update_ms: f64,
    mrays_primary: f64,
    rebuilds: u64,
    refits: u64,
    per_frame: Vec<f64>,
}

fn measure(args: &TradeoffArgs, choice: UpdateChoice) -> Result<Outcome, Error> {
    let settings = RenderSettings {
        width: args.size.0,
        height: args.size.1,
        tile: 16,
        shadows: true,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(&args.scene, settings, kinetrace::Stages::TraceOnly)?;
    // The BVH's update strategies are what is measured: no other structure takes part.
    let options = SceneOptions {
        clip: args.clip.clone(),
        update: choice,
        accel: kinetrace::engine::AccelMode::Fixed(kinetrace::engine::AccelKind::Bvh),
        ..SceneOptions::default()
    };
    options.apply(&mut sa, &args.scene)?;
    super::bench::pass(&mut sa, args.frames.clone());
    let timed = super::bench::pass(&mut sa, args.frames.clone());
    let per_frame: Vec<f64> = timed
        .iter()
        .map(|s| s.update_ms + s.primary_ms + s.shadow_ms)
        .collect();
    let primary_ms: f64 = timed.iter().map(|s| s.primary_ms).sum();
    let pixels = f64::from(args.size.0) * f64::from(args.size.1);
    let rebuilds = timed
        .iter()
        .flat_map(|s| &s.objects)
        .filter(|o| o.action != UpdateAction::Refit)
        .count() as u64;
    let refits = timed
        .iter()
        .flat_map(|s| &s.objects)
        .filter(|o| o.action == UpdateAction::Refit)
        .count() as u64;
    Ok(Outcome {
        label: choice.label(),
        total_ms: per_frame.iter().sum(),
        update_ms: timed.iter().map(|s| s.update_ms).sum(),
        mrays_primary: pixels * timed.len() as f64 / (primary_ms * 1e3),
        rebuilds,
        refits,
        per_frame,
    })
}

/// Runs `tradeoff`.
pub fn run(args: &TradeoffArgs) -> Result<(), Error> {
    if args.repeat == 0 {
        return Err(Error::Usage("--repeat 0: must be at least 1".into()));
    }
    if let Some(t) = args
        .thresholds
        .iter()
        .find(|t| !(**t > 0.0 && t.is_finite()))
    {
        return Err(Error::Usage(format!(
            "--thresholds: {t} is not a positive fraction"
        )));
    }
    let shipped = kinetrace::bvh::UpdateSettings::auto();
    let restructure = shipped.restructure_tolerance;
    let thresholds = if args.thresholds.is_empty() {
        let mut t = vec![0.01, shipped.rebuild_threshold, 0.10, 0.20, 0.35, 0.50];
        t.sort_by(f32::total_cmp);
        t.dedup();
        t
    } else {
        args.thresholds.clone()
    };
    let mut choices = vec![UpdateChoice::Refit, UpdateChoice::Rebuild];
    choices.extend(thresholds.iter().map(|&threshold| UpdateChoice::Auto {
        threshold,
        restructure,
    }));
    if args.full_rebuilds {
        choices.extend(thresholds.iter().map(|&threshold| UpdateChoice::Auto {
            threshold,
            restructure: 0.0,
        }));
    }
    let mut outcomes: Vec<Option<Outcome>> = choices.iter().map(|_| None).collect();
    for round in 1..=args.repeat {
        for (choice, best) in choices.iter().zip(outcomes.iter_mut()) {
            let o = measure(args, *choice)?;
            eprintln!("round {round}: {}: {:.1} ms", o.label, o.total_ms);
            if best.as_ref().is_none_or(|b| o.total_ms < b.total_ms) {
                *best = Some(o);
            }
        }
    }
    let outcomes: Vec<Outcome> = outcomes.into_iter().flatten().collect();
    let name = args
        .scene
        .file_name()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    if args.repeat > 1 {
        println!("fastest of {} rounds per configuration", args.repeat);
    }
    println!("| {name} | sequence total ms | update ms | primary Mray/s | refits | rebuilds |");
    println!("| --- | ---: | ---: | ---: | ---: | ---: |");
    for o in &outcomes {
        println!(
            "| {} | {:.1} | {:.1} | {:.2} | {} | {} |",
            o.label, o.total_ms, o.update_ms, o.mrays_primary, o.refits, o.rebuilds
        );
    }
    let best = outcomes
        .iter()
        .min_by(|a, b| a.total_ms.total_cmp(&b.total_ms))
        .expect("at least two configurations");
    println!(
        "fastest: {} ({:.1} ms over {} frames)",
        best.label,
        best.total_ms,
        args.frames.end - args.frames.start
    );
    if let Some(path) = &args.plot {
        let series: Vec<Series> = outcomes
            .iter()
            .map(|o| Series {
                label: format!("{} ({:.0} ms)", o.label, o.total_ms),
                points: o
                    .per_frame
                    .iter()
                    .enumerate()
                    .map(|(f, &ms)| (f as f64, ms))
                    .collect(),
            })
            .collect();
        let title = format!("{name}: frame time (update + primary + shadow) by update strategy");
        line_plot(path, &title, "frame", "ms", &series)?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
