//! `TracePlugin`: the primary and shadow passes in `Stage::Trace`.

use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use kinetrace_engine::{
    Aabb, FrameStats, RenderSettings, SceneAccel, Stage, TraceCamera, TraceLight, TraceMesh,
    TraceResult, UpdateSystems,
};

use crate::bounds::{VertexBounds, insert_vertex_bounds, update_vertex_bounds};
use crate::choice::{AutoTrial, choose_structures, record_rebuilds, record_trial};
use crate::{ShadowSource, View, shadow_tnear_toward, summarize, trace_primary, trace_shadow};

/// Traces the protocol's primary rays from the first camera and shadow rays toward every
/// light (in entity order; the first light's are the protocol's), into [`TraceResult`], recording counts and times in [`FrameStats`];
/// and chooses, per mesh entity, the kind of structure it is traced through
/// ([`kinetrace_engine::Structure`], from [`kinetrace_engine::AccelSettings`]).
pub struct TracePlugin;

impl Plugin for TracePlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<kinetrace_engine::AccelSettings>()
            .init_resource::<AutoTrial>()
            .add_systems(
                PostUpdate,
                choose_structures
                    .in_set(UpdateSystems::Choose)
                    .after(kinetrace_engine::material::update_alpha_masks),
            )
            .add_systems(
                PostUpdate,
                (
                    record_rebuilds,
                    insert_vertex_bounds,
                    update_vertex_bounds,
                    trace_frame,
                    record_trial,
                )
                    .chain()
                    .in_set(Stage::Trace),
            );
    }
}

fn trace_frame(
    accel: Res<SceneAccel>,
    settings: Res<RenderSettings>,
    cameras: Query<(&TraceCamera, &GlobalTransform)>,
    lights: Query<(Entity, &TraceLight, &GlobalTransform)>,
    bounds: Query<&VertexBounds, With<TraceMesh>>,
    mut result: ResMut<TraceResult>,
    mut stats: ResMut<FrameStats>,
) {
    let (w, h) = settings.sample_size();
    let pixels = w as usize * h as usize;
    let result = &mut *result;
    result.width = w;
    result.height = h;
    result.spp_edge = settings.spp_edge();
    // Both passes write every pixel, so the buffers are only resized, not cleared.
    result.primary.resize(pixels, None);
    result.occluded.resize(pixels, false);
    let (Some(accel), Some((camera, cam_world))) = (accel.0.as_deref(), cameras.iter().next())
    else {
        result.primary.fill(None);
        result.occluded.fill(false);
        return;
    };
    let view = View::new(&cam_world.affine(), camera.yfov, w, h);
    result.eye = view.origin;
    result.exposure = camera.exposure;

    let start = Instant::now();
    stats.primary = trace_primary(accel, &view, &settings, &mut result.primary);
    stats.primary_ms = start.elapsed().as_secs_f64() * 1e3;

    let mut placed: Vec<(Entity, _)> = lights
        .iter()
        .map(|(e, l, g)| (e, l.placed(&g.affine())))
        .collect();
    placed.sort_unstable_by_key(|&(e, _)| e);
    result.lights.clear();
    result.lights.extend(placed.into_iter().map(|(_, l)| l));
    let extra = result.lights.len().saturating_sub(1);
    result.occluded_more.resize_with(extra, Vec::new);
    for more in &mut result.occluded_more {
        more.resize(pixels, false);
    }
    if settings.shadows && !result.lights.is_empty() {
        let scene = bounds.iter().fold(Aabb::EMPTY, |b, v| b.union(v.0));
        let start = Instant::now();
        let result = &mut *result;
        let outs = std::iter::once(&mut result.occluded).chain(&mut result.occluded_more);
        let mut shadow = kinetrace_engine::TraversalStats::default();
        for (light, out) in result.lights.iter().zip(outs) {
            let source = ShadowSource::of(light, &scene);
            let tnear = shadow_tnear_toward(&scene, &source);
            let s = trace_shadow(accel, &view, &result.primary, source, tnear, &settings, out);
            shadow.add(&s);
        }
        stats.shadow = shadow;
        stats.shadow_ms = start.elapsed().as_secs_f64() * 1e3;
    } else {
        result.occluded.fill(false);
        result.occluded_more.iter_mut().for_each(|o| o.fill(false));
    }
    (stats.hits, stats.sum_t, stats.occluded) = summarize(&result.primary, &result.occluded);
}
