//! kinetrace: real-time CPU ray tracing of animated scenes, as `bevy_app` plugins.
//!
//! A Bevy game adds [`KinetracePlugins`] (or the plugins it wants) like any other plugin; any
//! other host builds an [`App`], spawns a scene into it ([`scene_app`] does both from a glTF file) and calls
//! `app.update()` once a frame. Each frame runs
//! `animate → propagate transforms → update acceleration structures → trace → shade → output`
//! (see [`engine::Stage`]).
//!
//! ```no_run
//! use kinetrace::prelude::*;
//!
//! let mut app = kinetrace::scene_app(std::path::Path::new("assets/toys.glb"), RenderSettings::default(), kinetrace::Stages::Shaded)?;
//! for frame in 0..3 {
//!     app.app.world_mut().resource_mut::<FrameClock>().frame = frame;
//!     app.app.update();
//!     let stats = app.app.world().resource::<FrameStats>();
//!     println!("frame {frame}: {} hits, {:.1} ms primary", stats.hits, stats.primary_ms);
//! }
//! # Ok::<(), kinetrace::Error>(())
//! ```

use std::path::Path;

use bevy_app::{App, PluginGroup, PluginGroupBuilder};

pub use kinetrace_animation as animation;
pub use kinetrace_bvh as bvh;
pub use kinetrace_engine as engine;
pub use kinetrace_gltf as gltf;
pub use kinetrace_grid as grid;
pub use kinetrace_kdtree as kdtree;
pub use kinetrace_shade as shade;
pub use kinetrace_trace as trace;

/// The types a host usually needs.
pub mod prelude {
    pub use crate::{KinetracePlugins, SceneApp, scene_app};
    pub use kinetrace_engine::prelude::*;
}

/// Every kinetrace plugin: engine schedule, animation, the structures (BVH with its top level,
/// grid, kd-tree), trace (with the per-object structure choice) and shade.
pub struct KinetracePlugins;

impl PluginGroup for KinetracePlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(kinetrace_engine::EnginePlugin)
            .add(kinetrace_animation::AnimationPlugin)
            .add(kinetrace_bvh::BvhPlugin)
            .add(kinetrace_grid::GridPlugin::default())
            .add(kinetrace_kdtree::KdTreePlugin::default())
            .add(kinetrace_trace::TracePlugin)
            .add(kinetrace_shade::ShadePlugin)
    }
}

/// What can go wrong running kinetrace from a file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The scene could not be loaded.
    #[error(transparent)]
    Gltf(#[from] kinetrace_gltf::GltfError),
    /// A frame could not be written.
    #[error(transparent)]
    Shade(#[from] kinetrace_shade::ShadeError),
    /// An argument is wrong.
    #[error("{0}")]
    Usage(String),
    /// A file or folder could not be written (what, where, why).
    #[error("{what} {}: {source}", path.display())]
    Io {
        /// What was being done.
        what: &'static str,
        /// The file or folder.
        path: std::path::PathBuf,
        /// The system's error.
        source: std::io::Error,
    },
    /// A plot could not be drawn.
    #[error("{}: drawing the plot: {reason}", path.display())]
    Plot {
        /// The plot's file.
        path: std::path::PathBuf,
        /// The plotting library's message.
        reason: String,
    },
}

/// An [`App`] with a scene spawned into it, and what was loaded.
pub struct SceneApp {
    /// The app: call `update()` once a frame.
    pub app: App,
    /// The loaded scene (summary, clips, counts).
    pub scene: kinetrace_gltf::GltfScene,
    /// Milliseconds spent reading and parsing the file.
    pub load_ms: f64,
}

/// Which stages a [`scene_app`] runs after tracing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stages {
    /// Shading and output too (the framebuffer, PNG files when asked for).
    Shaded,
    /// Up to tracing only: what the benchmark protocol times.
    TraceOnly,
}

/// Loads the glTF file at `path` and spawns it into a new app with every kinetrace plugin
/// (with [`Stages::TraceOnly`], all but shading and output).
pub fn scene_app(
    path: &Path,
    settings: kinetrace_engine::RenderSettings,
    stages: Stages,
) -> Result<SceneApp, Error> {
    let start = std::time::Instant::now();
    let scene = kinetrace_gltf::load(path)?;
    let load_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut app = App::new();
    if stages == Stages::Shaded {
        app.add_plugins(KinetracePlugins);
    } else {
        app.add_plugins(
            KinetracePlugins
                .build()
                .disable::<kinetrace_shade::ShadePlugin>(),
        );
    }
    app.insert_resource(settings);
    scene.spawn(app.world_mut());
    Ok(SceneApp {
        app,
        scene,
        load_ms,
    })
}
