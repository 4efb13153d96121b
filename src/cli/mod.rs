//! Argument parsing and the subcommands.

mod bench;
mod choices;
mod info;
mod plot;
mod render;
mod tradeoff;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use kinetrace::Error;

/// Real-time CPU ray tracing of animated glTF scenes.
#[derive(Parser, Debug)]
#[command(name = "kinetrace", version, about, long_about = None)]
pub struct Cli {
    /// What to do; with none, renders the bundled demo scene to `out/`.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Worker threads for building and tracing (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render frames of a scene to PNG files.
    Render(render::RenderArgs),
    /// Run the benchmark protocol (bench/PROTOCOL.md) on a scene.
    Bench(bench::BenchArgs),
    /// Measure the update strategies against each other: refit only, rebuild every frame,
    /// auto at several rebuild thresholds (sequence time, primary Mrays/s, a plot).
    Tradeoff(tradeoff::TradeoffArgs),
    /// Print what a scene holds.
    Info {
        /// The glTF 2.0 file (.glb or .gltf).
        scene: PathBuf,
    },
}

/// How deforming objects' acceleration structures are brought up to date.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateChoice {
    /// Refit, and rebuild when the quality ratio degrades past `threshold`, keeping the
    /// subtrees whose ratios moved less than `restructure` (0: rebuild from scratch).
    Auto {
        /// The rebuild threshold, a fraction.
        threshold: f32,
        /// The restructure tolerance, a fraction.
        restructure: f32,
    },
    /// Always refit, never rebuild.
    Refit,
    /// Rebuild every frame the geometry changed.
    Rebuild,
}

impl Default for UpdateChoice {
    fn default() -> Self {
        let auto = kinetrace::bvh::UpdateSettings::auto();
        Self::Auto {
            threshold: auto.rebuild_threshold,
            restructure: auto.restructure_tolerance,
        }
    }
}

impl UpdateChoice {
    /// A short name for tables.
    pub fn label(&self) -> String {
        match self {
            Self::Auto {
                threshold,
                restructure,
            } if *restructure > 0.0 => format!("auto {:.0}%", 100.0 * threshold),
            Self::Auto { threshold, .. } => {
                format!("auto {:.0}%, full rebuilds", 100.0 * threshold)
            }
            Self::Refit => "refit only".into(),
            Self::Rebuild => "rebuild every frame".into(),
        }
    }

    fn parse(
        mode: choices::Update,
        threshold: Option<f32>,
        restructure: Option<f32>,
    ) -> Result<Self, String> {
        let auto = kinetrace::bvh::UpdateSettings::auto();
        let t = threshold.unwrap_or(auto.rebuild_threshold);
        if !(t > 0.0 && t.is_finite()) {
            return Err(format!(
                "--threshold {t}: must be a positive fraction (0.1 = 10 %)"
            ));
        }
        let r = restructure.unwrap_or(auto.restructure_tolerance);
        if !(r >= 0.0 && r.is_finite()) {
            return Err(format!(
                "--restructure {r}: must be a fraction, 0 or more (0 = rebuild from scratch)"
            ));
        }
        Ok(match mode {
            choices::Update::Auto => Self::Auto {
                threshold: t,
                restructure: r,
            },
            choices::Update::Refit => Self::Refit,
            choices::Update::Rebuild => Self::Rebuild,
        })
    }

    /// Sets the BVH plugin's settings to this choice.
    fn apply(&self, world: &mut bevy_ecs::world::World) {
        use kinetrace::bvh::{UpdateMode, UpdateSettings};
        let mut settings = world.resource_mut::<UpdateSettings>();
        match *self {
            Self::Auto {
                threshold,
                restructure,
            } => {
                settings.mode = UpdateMode::Auto;
                settings.rebuild_threshold = threshold;
                settings.restructure_tolerance = restructure;
            }
            Self::Refit => settings.mode = UpdateMode::Refit,
            Self::Rebuild => settings.mode = UpdateMode::Rebuild,
        }
    }
}

/// Options about how a scene plays, shared by `render` and `bench`.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneArgs {
    /// Play only this clip (by name or index; default: all clips play together).
    #[arg(long)]
    pub clip: Option<String>,
    /// How deforming objects are updated: refit and rebuild past --threshold (auto), always
    /// refit, or rebuild every frame.
    #[arg(
        long,
        value_enum,
        default_value_t,
        help_heading = "Updating deforming objects"
    )]
    pub update: choices::Update,
    /// Degradation past which auto rebuilds, as a fraction (default: the BVH plugin's).
    #[arg(long, help_heading = "Updating deforming objects")]
    pub threshold: Option<f32>,
    /// When auto rebuilds, keep the subtrees whose nodes' SAH ratios moved less than this
    /// fraction since their build and rebuild only above them; 0 rebuilds from scratch
    /// (default: the BVH plugin's).
    #[arg(long, help_heading = "Updating deforming objects")]
    pub restructure: Option<f32>,
    /// Meshes of at most this many triangles that no other entity shares, placed off the
    /// identity (and deforming ones that small), are traced through a BVH over their
    /// world-space triangles, refitted when they move, instead of moving rays into their
    /// object space; 0 keeps every BVH in object space (default: the BVH plugin's, 4096).
    #[arg(
        long,
        value_name = "TRIANGLES",
        help_heading = "Updating deforming objects"
    )]
    pub bake: Option<usize>,
    /// Ray packets or single rays (auto: packets for coherent rays).
    #[arg(long, value_enum, default_value_t, help_heading = "Tracing")]
    pub trace: choices::Trace,
    /// Samples per pixel: a square (1, 4, 9, 16, ... 256), on a regular grid of strata within
    /// each pixel, traced as coherent packets and averaged; 1 traces each pixel's centre.
    #[arg(long, default_value_t = 1, value_parser = samples_per_pixel, help_heading = "Tracing")]
    pub spp: u32,
    /// Full shading (textures, every light with its shadow rays) or the first hit's flat
    /// colour without shadow rays (raycast).
    #[arg(long, value_enum, default_value_t, help_heading = "Tracing")]
    pub shade: choices::Shade,
    /// Packet edge in pixels: 4, 8 or 16 (16, 64 or 256 rays).
    #[arg(long, default_value_t = 8, value_parser = packet_edge, help_heading = "Tracing")]
    pub packet: u32,
    /// Instruction set of the packet kernels (auto: the best the CPU has; capped at what the
    /// CPU has).
    #[arg(long, value_enum, default_value_t, help_heading = "Tracing")]
    pub simd: choices::Simd,
    /// Acceleration structure for every object, or auto (the BVH; deforming objects whose BVH
    /// keeps being rebuilt try each kind for a few frames and keep the fastest, the BVH unless
    /// another is 10 % faster).
    #[arg(long, value_enum, default_value_t, help_heading = "Structures")]
    pub accel: choices::Accel,
    /// Grid cells per triangle, λ (default: the grid plugin's).
    #[arg(long, help_heading = "Structures")]
    pub grid_density: Option<f32>,
    /// Grids test each triangle once per ray or packet (mailboxing).
    #[arg(long, value_enum, default_value = "on", help_heading = "Structures")]
    pub grid_mailbox: choices::OnOff,
    /// Grid packets skip triangles outside their frustum.
    #[arg(long, value_enum, default_value = "on", help_heading = "Structures")]
    pub grid_cull: choices::OnOff,
    /// How kd-trees are built.
    #[arg(long, value_enum, default_value_t, help_heading = "Structures")]
    pub kd_build: choices::KdBuild,
    /// The BVH's ray–triangle test.
    #[arg(long, value_enum, default_value_t, help_heading = "Structures")]
    pub triangle: choices::Triangle,
}

/// `--spp`: a square from 1 to 256.
fn samples_per_pixel(s: &str) -> Result<u32, String> {
    let n: u32 = s
        .parse()
        .map_err(|_| format!("{s:?}: expected a number of samples per pixel"))?;
    let k = (n as f64).sqrt().round() as u32;
    if n == 0 || n > 256 || k * k != n {
        return Err(format!(
            "{n}: samples per pixel must be a square from 1 to 256 (1, 4, 9, 16, ...)"
        ));
    }
    Ok(n)
}

/// `--packet`: 4, 8 or 16.
fn packet_edge(s: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(n @ (4 | 8 | 16)) => Ok(n),
        _ => Err(format!("{s:?}: expected 4, 8 or 16")),
    }
}

/// The most samples a frame may trace (`--size` times `--spp`): about 3.5 GB of hits and
/// shadow answers.
pub const MAX_SAMPLES: u64 = 1 << 27;

impl SceneOptions {
    /// Refuses a frame of more than [`MAX_SAMPLES`] samples at `size`, before anything loads.
    pub fn check_samples(&self, (w, h): (u32, u32)) -> Result<(), Error> {
        let samples = u64::from(w) * u64::from(h) * u64::from(self.spp);
        if samples > MAX_SAMPLES {
            return Err(Error::Usage(format!(
                "--size {w}x{h} at --spp {}: {samples} samples a frame, more than the {MAX_SAMPLES} kinetrace traces (fewer samples or a smaller image)",
                self.spp
            )));
        }
        Ok(())
    }
}

impl SceneArgs {
    /// The checked options.
    pub fn options(&self) -> Result<SceneOptions, Error> {
        let mut grid = kinetrace::grid::GridSettings::default();
        if let Some(d) = self.grid_density {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::Usage(format!(
                    "--grid-density {d}: must be a positive number of cells per triangle"
                )));
            }
            grid.density = d;
        }
        grid.mailbox = self.grid_mailbox.into();
        grid.frustum_cull = self.grid_cull.into();
        Ok(SceneOptions {
            accel: self.accel.into(),
            triangle: self.triangle.into(),
            grid,
            kd: self.kd_build.into(),
            clip: self.clip.clone(),
            update: UpdateChoice::parse(self.update, self.threshold, self.restructure)
                .map_err(Error::Usage)?,
            bake: self.bake,
            trace: self.trace.into(),
            packet: self.packet,
            spp: self.spp,
            shade: self.shade.into(),
            simd: self.simd.level(),
        })
    }
}

/// How a scene plays.
#[derive(Debug, Clone)]
pub struct SceneOptions {
    /// The clip to play, or all.
    pub clip: Option<String>,
    /// The update strategy for deforming objects.
    pub update: UpdateChoice,
    /// The most triangles of a baked mesh (`None`: the BVH plugin's default).
    pub bake: Option<usize>,
    /// Packets or single rays.
    pub trace: kinetrace::engine::TraceMode,
    /// Packet edge in pixels.
    pub packet: u32,
    /// Samples per pixel (a square).
    pub spp: u32,
    /// Full shading or the raycast column.
    pub shade: kinetrace::shade::ShadeMode,
    /// Cap on the packet kernels' instruction set (`None`: the best the CPU has).
    pub simd: Option<kinetrace::bvh::SimdLevel>,
    /// Which structures objects are traced through.
    pub accel: kinetrace::engine::AccelMode,
    /// How grids are built and traversed.
    pub grid: kinetrace::grid::GridSettings,
    /// How kd-trees are built.
    pub kd: kinetrace::kdtree::KdSettings,
    /// The BVH's ray–triangle test.
    pub triangle: kinetrace::bvh::TriangleTest,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            clip: None,
            update: UpdateChoice::default(),
            bake: None,
            trace: kinetrace::engine::TraceMode::Auto,
            packet: 8,
            spp: 1,
            shade: kinetrace::shade::ShadeMode::Full,
            simd: None,
            accel: kinetrace::engine::AccelMode::Auto,
            grid: kinetrace::grid::GridSettings::default(),
            kd: kinetrace::kdtree::KdSettings::default(),
            triangle: kinetrace::bvh::TriangleTest::Watertight,
        }
    }
}

impl SceneOptions {
    /// Applies the options to a loaded scene.
    pub fn apply(&self, sa: &mut kinetrace::SceneApp, path: &std::path::Path) -> Result<(), Error> {
        // The protocol's clock: frame f at t = f / 30, whatever the wall time.
        sa.app
            .world_mut()
            .resource_mut::<kinetrace::engine::FrameClock>()
            .source = kinetrace::engine::ClockSource::Fixed;
        self.update.apply(sa.app.world_mut());
        if let Some(n) = self.bake {
            sa.app
                .world_mut()
                .resource_mut::<kinetrace::bvh::UpdateSettings>()
                .bake_max_triangles = n;
        }
        kinetrace::bvh::set_simd_level(self.simd);
        if let Some(mut a) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::engine::AccelSettings>()
        {
            a.mode = self.accel;
        }
        if let Some(mut g) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::grid::GridBuilder>()
        {
            g.0 = self.grid;
        }
        if let Some(mut k) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::kdtree::KdBuilder>()
        {
            k.0 = self.kd;
        }
        if let Some(mut b) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::bvh::BvhSettings>()
        {
            b.triangle_test = self.triangle;
        }
        if let Some(mut r) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::engine::RenderSettings>()
        {
            r.trace = self.trace;
            r.packet = self.packet;
            r.spp = self.spp;
            if self.shade == kinetrace::shade::ShadeMode::Raycast {
                r.shadows = false;
            }
        }
        if let Some(mut s) = sa
            .app
            .world_mut()
            .get_resource_mut::<kinetrace::shade::ShadingSettings>()
        {
            s.0.mode = self.shade;
        }
        if let Some(clip) = &self.clip {
            let world = sa.app.world_mut();
            let mut lib = world
                .get_resource_mut::<kinetrace::animation::AnimationLibrary>()
                .ok_or_else(|| {
                    Error::Usage(format!(
                        "{}: --clip {clip}: the scene has no animations",
                        path.display()
                    ))
                })?;
            lib.select(clip)
                .map_err(|e| Error::Usage(format!("{}: {e}", path.display())))?;
        }
        Ok(())
    }
}

/// The bundled demo scene, relative to the repository root.
pub const DEMO_SCENE: &str = "assets/toys.glb";

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<(), Error> {
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| Error::Usage(format!("--threads {n}: {e}")))?;
    }
    match cli.command {
        Some(Command::Render(args)) => render::run(&args),
        Some(Command::Bench(args)) => bench::run(&args),
        Some(Command::Tradeoff(args)) => tradeoff::run(&args),
        Some(Command::Info { scene }) => info::run(&scene),
        None => render::demo(),
    }
}

/// Parses `--size` as every subcommand takes it: `N` (N x N) or `WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).unwrap_or((s, s));
    let w: u32 = w
        .trim()
        .parse()
        .map_err(|_| format!("size {s:?}: width is not a number"))?;
    let h: u32 = h
        .trim()
        .parse()
        .map_err(|_| format!("size {s:?}: height is not a number"))?;
    if w == 0 || h == 0 || w > 16384 || h > 16384 {
        return Err(format!("size {s:?}: each side must be 1 to 16384"));
    }
    Ok((w, h))
}

/// Parses `--frames` as every subcommand takes it: `N` (frames 0..N), `A..B` (B excluded) or
/// `A..=B` (B included), into `[A, B)`.
pub fn parse_frames(s: &str) -> Result<std::ops::Range<u64>, String> {
    let num = |t: &str| {
        t.trim()
            .parse::<u64>()
            .map_err(|_| format!("frames {s:?}: {t:?} is not a frame number"))
    };
    let range = if let Some((a, b)) = s.split_once("..=") {
        num(a)?..num(b)? + 1
    } else if let Some((a, b)) = s.split_once("..") {
        num(a)?..num(b)?
    } else {
        0..num(s)?
    };
    if range.is_empty() {
        return Err(format!("frames {s:?} is empty"));
    }
    Ok(range)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_and_ranges_parse_and_reject_nonsense() {
        assert_eq!(parse_size("640x480"), Ok((640, 480)));
        assert_eq!(parse_size("512"), Ok((512, 512)));
        assert!(
            parse_size("0x10").is_err()
                && parse_size("ax3").is_err()
                && parse_size("0").is_err()
                && parse_size("20000").is_err()
        );
        assert_eq!(parse_frames("3..7"), Ok(3..7));
        assert_eq!(parse_frames("0..=59"), Ok(0..60));
        assert_eq!(parse_frames("4"), Ok(0..4));
        assert!(
            parse_frames("5..5").is_err()
                && parse_frames("x..2").is_err()
                && parse_frames("0").is_err()
                && parse_frames("-1").is_err()
        );
    }
}
