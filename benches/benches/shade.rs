//! The shading of one traced frame at 1024² (both columns: full, and the raycast column's
//! flat colours), on the bundled fox (textured), bunny and marbles: the shading alone, run
//! again and again over the same hits, so that a change to it is timed without the trace's
//! variance around it. On fox also: the full column with the hits pushed out of cache before
//! each run, and band by band from cached copies of its bands (what a shading fused with the
//! shadow pass would see).
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use bevy_ecs::prelude::*;
use bevy_transform::components::GlobalTransform;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kinetrace::engine::{Framebuffer, PosedVertices, TraceMaterial, TraceMesh, TraceResult};
use kinetrace::shade::{ShadeMode, ShadeObject, ShadeObjects, ShadingParams, shade_pixels};
use kinetrace_benches::traced_app;

fn shade(c: &mut Criterion) {
    let mut g = c.benchmark_group("shade");
    g.sample_size(30);
    for name in ["fox", "bunny", "marbles"] {
        let mut sa = traced_app(name);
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
        if name == "fox" {
            banded(&mut g, result, &objects);
        }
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

/// The full column as a shading fused with the shadow pass would see the hits: band by band
/// (sixteen rows, as the shadow pass's bands), each band's hits and shadow answers first copied
/// into a band-sized result (standing for the shadow pass's read of them, which leaves them in
/// the core's cache) and then shaded from there; beside the copies alone. Their difference is
/// what the shading costs with its hits in cache, against "full" reading them from memory.
fn banded(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    result: &TraceResult,
    objects: &ShadeObjects<'_>,
) {
    use rayon::prelude::*;
    const BAND: usize = 16;
    let w = result.width as usize;
    let params = ShadingParams::default();
    let bands: Vec<usize> = (0..result.height as usize / BAND).collect();
    let copy = |b: usize, band: &mut TraceResult| {
        let rows = b * BAND * w..(b + 1) * BAND * w;
        band.primary.clear();
        band.primary
            .extend_from_slice(&result.primary[rows.clone()]);
        band.occluded.clear();
        band.occluded.extend_from_slice(&result.occluded[rows]);
    };
    let empty = || {
        let band = TraceResult {
            width: result.width,
            height: BAND as u32,
            spp_edge: result.spp_edge,
            primary: Vec::new(),
            occluded: Vec::new(),
            lights: result.lights.clone(),
            occluded_more: Vec::new(),
            eye: result.eye,
            exposure: result.exposure,
        };
        (band, Framebuffer::default())
    };
    let mut other = vec![0u8; 64 << 20];
    let mut fb = Framebuffer::default();
    let mut round = 0u8;
    g.bench_function(BenchmarkId::new("full, hits out of cache", "fox"), |b| {
        b.iter_batched(
            || {
                // 64 MiB written elsewhere: the hits leave every cache.
                round = round.wrapping_add(1);
                other.fill(round);
            },
            |()| shade_pixels(result, objects, &params, &mut fb),
            criterion::BatchSize::PerIteration,
        );
    });
    g.bench_function(BenchmarkId::new("band copies", "fox"), |b| {
        b.iter(|| {
            bands
                .par_iter()
                .for_each_init(empty, |(band, _), &i| copy(i, band));
        });
    });
    g.bench_function(BenchmarkId::new("full by cached bands", "fox"), |b| {
        b.iter(|| {
            bands.par_iter().for_each_init(empty, |(band, fb), &i| {
                copy(i, band);
                shade_pixels(band, objects, &params, fb);
            });
        });
    });
}

criterion_group!(benches, shade);
criterion_main!(benches);
