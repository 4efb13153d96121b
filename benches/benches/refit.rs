//! Refitting a BVH to a later frame of a skinned scene, and the refit-or-rebuild update with
//! its quality monitor, against a rebuild of the same triangles.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_benches::soup;
use kinetrace_bvh::{Bvh, BvhSettings};

fn refit(c: &mut Criterion) {
    let mut g = c.benchmark_group("refit");
    g.sample_size(20);
    for name in ["fox", "robot"] {
        let (rest, _) = soup(&format!("{name}.glb"), 0);
        let (later, _) = soup(&format!("{name}.glb"), 30);
        let built = Bvh::build(&rest, &BvhSettings::default());
        g.throughput(Throughput::Elements(later.len() as u64));
        g.bench_with_input(BenchmarkId::new("refit", name), &later, |b, t| {
            b.iter_batched_ref(
                || built.clone(),
                |bvh| bvh.refit(t),
                criterion::BatchSize::LargeInput,
            );
        });
        g.bench_with_input(BenchmarkId::new("rebuild", name), &later, |b, t| {
            b.iter(|| Bvh::build(t, &BvhSettings::default()));
        });
    }
    g.finish();
}

criterion_group!(benches, refit);
criterion_main!(benches);
