//! `ShadePlugin`: shading in `Stage::Shade`, frames written in `Stage::Output` (PNG through
//! [`PngOutput`]; PNG, APNG, GIF, HDR or EXR through [`crate::FrameOutput`]).

use std::path::PathBuf;
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{
    FrameClock, FrameStats, Framebuffer, PosedVertices, Stage, TraceMaterial, TraceMesh,
    TraceResult,
};

use crate::{ShadeError, ShadeObject, ShadeObjects, ShadingParams, shade_pixels, write_png};

/// Shades the trace stage's hits into the [`Framebuffer`] and, when a [`PngOutput`]
/// resource exists, writes each frame to a PNG file; when a [`crate::FrameOutput`] exists,
/// hands each frame to it (and asks the shading for linear pixels if its format needs them).
pub struct ShadePlugin;

impl Plugin for ShadePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<ShadingSettings>()
            .add_systems(PostUpdate, shade_frame.in_set(Stage::Shade))
            .add_systems(
                PostUpdate,
                write_frame
                    .in_set(Stage::Output)
                    .run_if(resource_exists::<PngOutput>),
            );
        crate::output::add_systems(app);
    }
}

/// With this resource, each frame is also shaded as the raycast column (flat colours, into
/// a framebuffer of its own) and that time recorded in `FrameStats::raycast_shade_ms`, so
/// that a benchmark reports both columns from one run.
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct TimeRaycastColumn;

/// Shading constants, as a resource.
#[derive(Resource, Debug, Clone, Default)]
pub struct ShadingSettings(pub ShadingParams);

/// Where frames go: `pattern` with `{frame}` replaced by the zero-padded frame number (or,
/// without `{frame}`, the same file every frame). Files written and the first error are
/// recorded here for the host to report.
#[derive(Resource, Debug, Default)]
pub struct PngOutput {
    /// File name pattern.
    pub pattern: String,
    /// Files written so far.
    pub written: Vec<PathBuf>,
    /// The first failure, if any; no more files are written after it.
    pub error: Option<ShadeError>,
}

impl PngOutput {
    /// An output writing to `pattern`.
    pub fn new(pattern: impl Into<String>) -> Self {
        Self {
            pattern: pattern.into(),
            ..Self::default()
        }
    }

    /// The file for `frame`.
    pub fn path_for(&self, frame: u64) -> PathBuf {
        PathBuf::from(self.pattern.replace("{frame}", &format!("{frame:04}")))
    }
}

/// What shading reads of a drawn entity.
type ShadeRow = (
    Entity,
    &'static TraceMesh,
    Option<&'static PosedVertices>,
    &'static GlobalTransform,
    Option<&'static TraceMaterial>,
);

fn shade_frame(
    result: Res<TraceResult>,
    objects: Query<ShadeRow>,
    settings: Res<ShadingSettings>,
    mut fb: ResMut<Framebuffer>,
    mut stats: ResMut<FrameStats>,
    column: Option<Res<TimeRaycastColumn>>,
    mut raycast_fb: Local<Framebuffer>,
) {
    let start = Instant::now();
    let objects = ShadeObjects::new(
        objects
            .iter()
            .map(|(e, m, posed, g, mat)| (e, ShadeObject::new(&m.0, posed, g.affine(), mat))),
    );
    shade_pixels(&result, &objects, &settings.0, &mut fb);
    stats.shade_ms = start.elapsed().as_secs_f64() * 1e3;
    if column.is_some() {
        let start = Instant::now();
        let flat = ShadingParams {
            mode: crate::ShadeMode::Raycast,
            hdr: false,
            ..settings.0
        };
        shade_pixels(&result, &objects, &flat, &mut raycast_fb);
        stats.raycast_shade_ms = start.elapsed().as_secs_f64() * 1e3;
    }
}

pub(crate) fn write_frame(
    fb: Res<Framebuffer>,
    clock: Res<FrameClock>,
    mut out: ResMut<PngOutput>,
    mut stats: ResMut<FrameStats>,
) {
    if out.error.is_some() {
        return;
    }
    let start = Instant::now();
    let path = out.path_for(clock.frame);
    match write_png(&fb, &path) {
        Ok(()) => out.written.push(path),
        Err(e) => out.error = Some(e),
    }
    stats.output_ms = start.elapsed().as_secs_f64() * 1e3;
}
