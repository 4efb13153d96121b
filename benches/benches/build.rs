//! Building each structure over a bundled scene's world-space triangles at rest.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_benches::soup;
use kinetrace_bvh::{Bvh, BvhSettings};
use kinetrace_grid::{Grid, GridSettings};
use kinetrace_kdtree::{KdSettings, KdTree};

fn build(c: &mut Criterion) {
    let mut g = c.benchmark_group("build");
    g.sample_size(10);
    for name in ["bunny", "dragon", "toys"] {
        let (tris, _) = soup(&format!("{name}.glb"), 0);
        g.throughput(Throughput::Elements(tris.len() as u64));
        g.bench_with_input(BenchmarkId::new("bvh", name), &tris, |b, t| {
            b.iter(|| Bvh::build(t, &BvhSettings::default()));
        });
        g.bench_with_input(BenchmarkId::new("grid", name), &tris, |b, t| {
            b.iter(|| Grid::build(t, &GridSettings::default()));
        });
        g.bench_with_input(BenchmarkId::new("kdtree", name), &tris, |b, t| {
            b.iter(|| KdTree::build(t, &KdSettings::default()));
        });
    }
    g.finish();
}

criterion_group!(benches, build);
criterion_main!(benches);
