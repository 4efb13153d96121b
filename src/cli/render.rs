//! `kinetrace render`: frames of a scene to image files, in the format the output's extension
//! names (`kinetrace_shade::FrameOutput`): `.png` (one file; one per frame with `{frame}` in
//! the name; an animated PNG for several frames without it), `.apng` and `.gif` (every frame
//! in one animation, 30 frames a second, repeating), `.hdr` and `.exr` (linear float pixels;
//! several frames need `{frame}`). Any other extension is refused before anything renders.
//! Multi-frame renders draw a progress bar on stderr when it is a terminal. And the
//! no-argument demo.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use kinetrace::Error;
use kinetrace::prelude::*;
use kinetrace::shade::FrameOutput;

/// Arguments of `render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The glTF 2.0 file (.glb or .gltf).
    pub scene: PathBuf,
    /// Render this frame only (frame f samples animations at f / 30 s).
    #[arg(long, conflicts_with = "frames")]
    pub frame: Option<u64>,
    /// Render frames A..B (B excluded) or A..=B.
    #[arg(long, value_parser = super::parse_frames)]
    pub frames: Option<std::ops::Range<u64>>,
    /// Image size.
    #[arg(long, default_value = "1024x1024", value_parser = super::parse_size)]
    pub size: (u32, u32),
    /// Output file; its extension chooses the format. `.png`: one PNG, or with `{frame}` in
    /// the name (replaced by the frame number) one PNG per frame; several frames without
    /// `{frame}` make one animated PNG. `.apng`, `.gif`: every frame in one animation (30 fps,
    /// looping; GIF has 256 colours a frame). `.hdr` (Radiance), `.exr` (OpenEXR): linear
    /// float pixels, `{frame}` required for several frames.
    #[arg(long)]
    pub out: PathBuf,
    /// How the scene plays.
    #[command(flatten)]
    pub options: super::SceneArgs,
}

/// Runs `render`.
pub fn run(args: &RenderArgs) -> Result<(), Error> {
    let frames = match (args.frame, &args.frames) {
        (Some(k), _) => k..k + 1,
        (None, Some(r)) => r.clone(),
        (None, None) => 0..1,
    };
    let options = args.options.options()?;
    options.check_samples(args.size)?;
    render(&args.scene, frames, args.size, &args.out, &options).map(|_| ())
}

/// Renders the bundled demo scene's first 60 frames at 512x512 to `out/`.
pub fn demo() -> Result<(), Error> {
    let scene = Path::new(super::DEMO_SCENE);
    eprintln!(
        "no command given: rendering the demo {} to out/ (see `kinetrace --help`)",
        scene.display()
    );
    std::fs::create_dir_all("out").map_err(|source| Error::Io {
        what: "creating",
        path: "out/".into(),
        source,
    })?;
    let options = super::SceneOptions::default();
    let written = render(
        scene,
        0..60,
        (512, 512),
        Path::new("out/demo_{frame}.png"),
        &options,
    )?;
    eprintln!(
        "wrote {} frames, {} .. {}",
        written.len(),
        written[0].display(),
        written[written.len() - 1].display()
    );
    Ok(())
}

fn render(
    scene: &Path,
    frames: std::ops::Range<u64>,
    (width, height): (u32, u32),
    out: &Path,
    options: &super::SceneOptions,
) -> Result<Vec<PathBuf>, Error> {
    if let Some(dir) = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.exists())
    {
        return Err(Error::Usage(format!(
            "{}: output folder {} does not exist",
            out.display(),
            dir.display()
        )));
    }
    let count = frames.end - frames.start;
    // The format, before anything loads or renders: a wrong extension (or a frame pattern
    // the format cannot take) is a usage error naming the file.
    let output =
        FrameOutput::new(out.to_string_lossy(), count).map_err(|e| Error::Usage(e.to_string()))?;
    let settings = RenderSettings {
        width,
        height,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(scene, settings, kinetrace::Stages::Shaded)?;
    options.apply(&mut sa, scene)?;
    print_warnings(&sa);
    sa.app.insert_resource(output);
    let progress = (count > 1).then(|| progress_bar(count));
    // Table lines go to stdout with the bar (on stderr) out of the way.
    let table = |line: String| match &progress {
        Some(bar) => bar.suspend(|| println!("{line}")),
        None => println!("{line}"),
    };
    table(format!(
        "{:>6} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "frame", "update_ms", "primary_ms", "shadow_ms", "shade_ms", "output_ms"
    ));
    for frame in frames {
        sa.app.world_mut().resource_mut::<FrameClock>().frame = frame;
        sa.app.update();
        let world = sa.app.world_mut();
        if let Some(e) = world.resource_mut::<FrameOutput>().error.take() {
            if let Some(bar) = &progress {
                bar.abandon();
            }
            return Err(e.into());
        }
        let s = world.resource::<FrameStats>();
        table(format!(
            "{:>6} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
            frame, s.update_ms, s.primary_ms, s.shadow_ms, s.shade_ms, s.output_ms
        ));
        if let Some(bar) = &progress {
            bar.inc(1);
        }
    }
    if let Some(bar) = &progress {
        bar.set_message("writing");
    }
    let mut output = sa.app.world_mut().resource_mut::<FrameOutput>();
    let finished = output.finish();
    if let Some(bar) = &progress {
        bar.finish_and_clear();
    }
    finished?;
    Ok(std::mem::take(&mut output.written))
}

/// The bar of a render of `count` frames: frame n/N, elapsed and ETA, on stderr (indicatif's
/// default target, hidden when stderr is not a terminal or `TERM` is `dumb`).
fn progress_bar(count: u64) -> ProgressBar {
    let style = ProgressStyle::with_template(
        "{spinner} [{bar:30}] frame {pos}/{len}  {elapsed_precise} elapsed, ETA {eta}  {msg}",
    )
    .expect("a valid template")
    .progress_chars("=> ");
    let bar = ProgressBar::new(count).with_style(style);
    // Elapsed time and the spinner move during long frames too.
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    bar
}

/// Prints the warnings the loader collected (default camera, headlight, ...).
pub fn print_warnings(sa: &kinetrace::SceneApp) {
    for w in &sa.app.world().resource::<Diagnostics>().warnings {
        eprintln!("warning: {w}");
    }
}
