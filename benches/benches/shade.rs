//! The shading of one traced frame at 1024² (both columns: full, and the raycast column's
//! flat colours), on the bundled fox (textured), bunny and marbles: the shading alone, run
//! again and again over the same hits, so that a change to it is timed without the trace's
//! variance around it.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kinetrace::engine::{
    ClockSource, FrameClock, Framebuffer, PosedVertices, RenderSettings, TraceMaterial, TraceMesh,
    TraceResult,
};
use kinetrace::shade::{ShadeMode, ShadeObject, ShadeObjects, ShadingParams, shade_pixels};
use kinetrace::{Stages, scene_app};
use kinetrace_benches::asset;

fn shade(c: &mut Criterion) {
    let mut g = c.benchmark_group("shade");
    g.sample_size(30);
    for name in ["fox", "bunny", "marbles"] {
        let path = asset(&format!("{name}.glb"));
        let settings = RenderSettings {
            shadows: true,
            ..RenderSettings::default()
        };
        let mut sa = scene_app(&path, settings, Stages::TraceOnly)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        sa.app.world_mut().resource_mut::<FrameClock>().source = ClockSource::Fixed;
        sa.app.update();
        let world = sa.app.world_mut();
        let mut query = world.query::<(
            Entity,
            &TraceMesh,
            Option<&PosedVertices>,
            &GlobalTransform,
            Option<&TraceMaterial>,
        )>();
        let world = sa.app.world();
        let result = world.resource::<TraceResult>();
        let objects = ShadeObjects::new(
            query
                .iter(world)
                .map(|(e, m, posed, g, mat)| (e, ShadeObject::new(&m.0, posed, g.affine(), mat))),
        );
        let mut fb = Framebuffer::default();
        for (column, mode) in [("full", ShadeMode::Full), ("raycast", ShadeMode::Raycast)] {
            let params = ShadingParams {
                mode,
                ..ShadingParams::default()
            };
            g.bench_function(BenchmarkId::new(column, name), |b| {
                b.iter(|| shade_pixels(result, &objects, &params, &mut fb));
            });
        }
    }
    g.finish();
}

criterion_group!(benches, shade);
criterion_main!(benches);
