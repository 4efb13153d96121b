//! Whole frames as `kinetrace bench` runs them (animate, update every structure, primary
//! and shadow rays at 1024², no shading), on a static and two animated bundled scenes.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use kinetrace::engine::FrameClock;
use kinetrace_benches::traced_app;

fn frame(c: &mut Criterion) {
    let mut g = c.benchmark_group("frame");
    g.sample_size(10);
    for name in ["bunny", "toys", "robot"] {
        // Its first update built every structure: not what a frame costs.
        let mut sa = traced_app(name);
        let frames = if sa.scene.is_animated() { 60 } else { 1 };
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
