//! Argument parsing and the subcommands.

mod bench;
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

    fn parse(mode: &str, threshold: Option<f32>, restructure: Option<f32>) -> Result<Self, String> {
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
        match mode {
            "auto" => Ok(Self::Auto {
                threshold: t,
                restructure: r,
            }),
            "refit" => Ok(Self::Refit),
            "rebuild" => Ok(Self::Rebuild),
            _ => Err(format!(
                "--update {mode:?}: expected auto, refit or rebuild"
            )),
        }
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
#[derive(clap::Args, Debug, Default, Clone)]
pub struct SceneArgs {
    /// Play only this clip (by name or index; default: all clips play together).
    #[arg(long)]
    pub clip: Option<String>,
    /// How deforming objects are updated: auto (refit, rebuild past --threshold), refit, rebuild.
    #[arg(long, default_value = "auto")]
    pub update: String,
    /// Degradation past which auto rebuilds, as a fraction (default: the BVH plugin's).
    #[arg(long)]
    pub threshold: Option<f32>,
    /// When auto rebuilds, keep the subtrees whose nodes' SAH ratios moved less than this
    /// fraction since their build and rebuild only above them; 0 rebuilds from scratch
    /// (default: the BVH plugin's).
    #[arg(long)]
    pub restructure: Option<f32>,
    /// Meshes of at most this many triangles that no other entity shares, placed off the
    /// identity (and deforming ones that small), are traced through a BVH over their
    /// world-space triangles, refitted when they move, instead of moving rays into their
    /// object space; 0 keeps every BVH in object space (default: the BVH plugin's, 4096).
    #[arg(long, value_name = "TRIANGLES")]
    pub bake: Option<usize>,
    /// Ray packets or single rays: auto (packets for coherent rays), single, packet.
    #[arg(long, default_value = "auto")]
    pub trace: String,
    /// Packet edge in pixels: 4, 8 or 16 (16, 64 or 256 rays).
    #[arg(long, default_value_t = 8)]
    pub packet: u32,
    /// Instruction set of the packet kernels: auto (the best the CPU has), baseline, avx2,
    /// avx512 (capped at what the CPU has).
    #[arg(long, default_value = "auto")]
    pub simd: String,
    /// Acceleration structure: bvh, grid or kdtree for every object, or auto (the BVH; deforming
    /// objects whose BVH keeps being rebuilt try each kind for a few frames and keep the
    /// fastest, the BVH unless another is 10 % faster).
    #[arg(long, default_value = "auto")]
    pub accel: String,
    /// Grid cells per triangle, λ (default: the grid plugin's).
    #[arg(long)]
    pub grid_density: Option<f32>,
    /// Grids test each triangle once per ray or packet (mailboxing): on, off.
    #[arg(long, default_value = "on")]
    pub grid_mailbox: String,
    /// Grid packets skip triangles outside their frustum: on, off.
    #[arg(long, default_value = "on")]
    pub grid_cull: String,
    /// kd-tree builds: exact (Wald and Havran 2006), approximate (sampled SAH) or lazy
    /// (approximate, subtrees built when a ray first reaches them; Hunt et al. 2006).
    #[arg(long, default_value = "exact")]
    pub kd_build: String,
    /// The BVH's ray–triangle test: watertight (Woop, Benthin and Wald 2013: no ray slips
    /// between triangles sharing an edge) or moller-trumbore (faster, not watertight, as
    /// Embree's default).
    #[arg(long, default_value = "watertight")]
    pub triangle: String,
}

/// `on` or `off`.
fn on_off(flag: &str, value: &str) -> Result<bool, Error> {
    match value {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(Error::Usage(format!(
            "--{flag} {value}: expected on or off"
        ))),
    }
}

impl SceneArgs {
    /// The checked options.
    pub fn options(&self) -> Result<SceneOptions, Error> {
        let trace = kinetrace::engine::TraceMode::from_name(&self.trace).ok_or_else(|| {
            Error::Usage(format!(
                "--trace {}: expected auto, single or packet",
                self.trace
            ))
        })?;
        if ![4, 8, 16].contains(&self.packet) {
            return Err(Error::Usage(format!(
                "--packet {}: expected 4, 8 or 16",
                self.packet
            )));
        }
        let simd = match self.simd.as_str() {
            "auto" => None,
            name => Some(kinetrace::bvh::SimdLevel::from_name(name).ok_or_else(|| {
                Error::Usage(format!(
                    "--simd {name}: expected auto, baseline, avx2 or avx512"
                ))
            })?),
        };
        let accel = kinetrace::engine::AccelMode::from_name(&self.accel).ok_or_else(|| {
            Error::Usage(format!(
                "--accel {}: expected auto, bvh, grid or kdtree",
                self.accel
            ))
        })?;
        let mut grid = kinetrace::grid::GridSettings::default();
        if let Some(d) = self.grid_density {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::Usage(format!(
                    "--grid-density {d}: must be a positive number of cells per triangle"
                )));
            }
            grid.density = d;
        }
        grid.mailbox = on_off("grid-mailbox", &self.grid_mailbox)?;
        grid.frustum_cull = on_off("grid-cull", &self.grid_cull)?;
        let kd = match self.kd_build.as_str() {
            "exact" => kinetrace::kdtree::KdSettings::exact(),
            "approximate" => kinetrace::kdtree::KdSettings::approximate(),
            "lazy" => kinetrace::kdtree::KdSettings::lazy(),
            other => {
                return Err(Error::Usage(format!(
                    "--kd-build {other}: expected exact, approximate or lazy"
                )));
            }
        };
        let triangle =
            kinetrace::bvh::TriangleTest::from_name(&self.triangle).ok_or_else(|| {
                Error::Usage(format!(
                    "--triangle {}: expected watertight or moller-trumbore",
                    self.triangle
                ))
            })?;
        Ok(SceneOptions {
            accel,
            triangle,
            grid,
            kd,
            clip: self.clip.clone(),
            update: UpdateChoice::parse(&self.update, self.threshold, self.restructure)
                .map_err(Error::Usage)?,
            bake: self.bake,
            trace,
            packet: self.packet,
            simd,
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

/// Parses `WxH`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size {s:?} is not WxH"))?;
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

/// Parses `A..B` (B excluded) or `A..=B` (B included) into `[A, B)`.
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
        return Err(format!("frames {s:?} is not A..B"));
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
        assert!(
            parse_size("0x10").is_err() && parse_size("ax3").is_err() && parse_size("12").is_err()
        );
        assert_eq!(parse_frames("3..7"), Ok(3..7));
        assert_eq!(parse_frames("0..=59"), Ok(0..60));
        assert!(
            parse_frames("5..5").is_err()
                && parse_frames("x..2").is_err()
                && parse_frames("4").is_err()
        );
    }
}
