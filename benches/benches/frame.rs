//! Whole frames as `kinetrace bench` runs them (animate, update every structure, primary
//! and shadow rays at 1024², no shading), on a static and two animated bundled scenes.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kinetrace::engine::{ClockSource, FrameClock, RenderSettings};
use kinetrace::{Stages, scene_app};
use kinetrace_benches::asset;

fn frame(c: &mut Criterion) {
    let mut g = c.benchmark_group("frame");
    g.sample_size(10);
    for name in ["bunny", "toys", "robot"] {
        let path = asset(&format!("{name}.glb"));
        let settings = RenderSettings {
            shadows: true,
            ..RenderSettings::default()
        };
        let mut sa = scene_app(&path, settings, Stages::TraceOnly)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        sa.app.world_mut().resource_mut::<FrameClock>().source = ClockSource::Fixed;
        let frames = if sa.scene.is_animated() { 60 } else { 1 };
        // The first update builds every structure: not what a frame costs.
        sa.app.update();
        let mut f = 0u64;
        g.bench_function(BenchmarkId::new("trace only", name), |b| {
            b.iter(|| {
                f = (f + 1) % frames;
                sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
                sa.app.update();
            });
        });
    }
    g.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
