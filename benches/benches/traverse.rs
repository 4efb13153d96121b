//! The protocol's primary rays (1024², 8x8 packets, on every core) through each structure
//! built over a bundled scene at rest, as packets and as single rays.
#![expect(
    missing_docs,
    reason = "criterion_group! makes the undocumented entry point"
)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kinetrace_benches::{primary_packets, soup};
use kinetrace_bvh::{Bvh, BvhSettings};
use kinetrace_engine::{Hit, Intersector, PACKET_RAYS, RayPacket, TraversalStats};
use kinetrace_grid::{Grid, GridSettings};
use kinetrace_kdtree::{KdSettings, KdTree};
use rayon::prelude::*;

const SIZE: u32 = 1024;

/// Hits over all packets, so the work cannot be dropped.
fn trace(accel: &dyn Intersector, packets: &[Box<RayPacket>], single: bool) -> usize {
    packets
        .par_iter()
        .map(|p| {
            let mut hits = [None::<Hit>; PACKET_RAYS];
            let mut stats = TraversalStats::default();
            if single {
                for (i, h) in hits[..p.len()].iter_mut().enumerate() {
                    *h = accel.intersect(&p.ray(i), &mut stats);
                }
            } else {
                accel.intersect_packet(p, &mut hits[..p.len()], &mut stats);
            }
            hits.iter().filter(|h| h.is_some()).count()
        })
        .sum()
}

fn traverse(c: &mut Criterion) {
    let mut g = c.benchmark_group("primary");
    g.sample_size(10);
    g.throughput(Throughput::Elements(u64::from(SIZE * SIZE)));
    for name in ["bunny", "dragon", "toys"] {
        let (tris, view) = soup(&format!("{name}.glb"), 0);
        let packets = primary_packets(&view, SIZE, 8);
        let accels: [(&str, Box<dyn Intersector>); 3] = [
            ("bvh", Box::new(Bvh::build(&tris, &BvhSettings::default()))),
            (
                "grid",
                Box::new(Grid::build(&tris, &GridSettings::default())),
            ),
            (
                "kdtree",
                Box::new(KdTree::build(&tris, &KdSettings::default())),
            ),
        ];
        for (kind, accel) in &accels {
            for single in [false, true] {
                let id = format!("{kind} {}", if single { "single" } else { "packets" });
                g.bench_function(BenchmarkId::new(id, name), |b| {
                    b.iter(|| trace(accel.as_ref(), &packets, single));
                });
            }
        }
    }
    g.finish();
}

criterion_group!(benches, traverse);
criterion_main!(benches);
