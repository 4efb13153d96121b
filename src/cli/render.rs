//! `kinetrace render`: frames of a scene to PNG files; and the no-argument demo.

use std::path::{Path, PathBuf};

use clap::Args;
use kinetrace::Error;
use kinetrace::prelude::*;
use kinetrace::shade::PngOutput;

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
    /// Output PNG; `{frame}` in the name is replaced by the frame number. Several frames
    /// without `{frame}` get `_NNNN` before the extension.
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
    render(
        &args.scene,
        frames,
        args.size,
        &args.out,
        &args.options.options()?,
    )
    .map(|_| ())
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

fn pattern_for(out: &Path, several: bool) -> String {
    let s = out.to_string_lossy().into_owned();
    if !several || s.contains("{frame}") {
        return s;
    }
    match (out.file_stem(), out.extension()) {
        (Some(stem), Some(ext)) => out
            .with_file_name(format!(
                "{}_{{frame}}.{}",
                stem.to_string_lossy(),
                ext.to_string_lossy()
            ))
            .to_string_lossy()
            .into_owned(),
        _ => format!("{s}_{{frame}}.png"),
    }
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
    let settings = RenderSettings {
        width,
        height,
        ..RenderSettings::default()
    };
    let mut sa = kinetrace::scene_app(scene, settings, kinetrace::Stages::Shaded)?;
    options.apply(&mut sa, scene)?;
    print_warnings(&sa);
    let pattern = pattern_for(out, frames.end - frames.start > 1);
    sa.app.insert_resource(PngOutput::new(pattern));
    println!(
        "{:>6} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "frame", "update_ms", "primary_ms", "shadow_ms", "shade_ms", "output_ms"
    );
    for frame in frames {
        sa.app.world_mut().resource_mut::<FrameClock>().frame = frame;
        sa.app.update();
        let world = sa.app.world_mut();
        if let Some(e) = world.resource_mut::<PngOutput>().error.take() {
            return Err(e.into());
        }
        let s = world.resource::<FrameStats>();
        println!(
            "{:>6} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>10.2}",
            frame, s.update_ms, s.primary_ms, s.shadow_ms, s.shade_ms, s.output_ms
        );
    }
    Ok(std::mem::take(
        &mut sa.app.world_mut().resource_mut::<PngOutput>().written,
    ))
}

/// Prints the warnings the loader collected (default camera, headlight, ...).
pub fn print_warnings(sa: &kinetrace::SceneApp) {
    for w in &sa.app.world().resource::<Diagnostics>().warnings {
        eprintln!("warning: {w}");
    }
}
