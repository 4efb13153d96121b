//! Agreement with Intel Embree's benchmark harness (`shared/tools/embree-bench`), which
//! evaluates glTF scenes independently (tinygltf, f64 matrices).

mod common;

use common::{asset, read_dump, world_triangles};
use glam::Vec3;
use kinetrace_engine::Aabb;

/// Largest vertex distance between two triangle lists, and the diagonal of `b`'s bounds.
fn max_error(a: &[[Vec3; 3]], b: &[[Vec3; 3]]) -> (f32, f32) {
    let bounds = Aabb::from_points(b.iter().flatten().copied());
    let error = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| p.distance(*q)))
        .fold(0.0, f32::max);
    (error, bounds.diagonal())
}

/// The one-off check against full dumps. Make them with
/// `target/embree-bench/embree-bench ../shared/bench/scenes/toys.glb --dump-tris DIR/toys-K.tris --frame K --no-warmup --size 64`
/// for K = 0 and 30, then run
/// `KINETRACE_EMBREE_DUMPS=DIR cargo test -p kinetrace_gltf --test embree -- --ignored --nocapture`.
#[test]
#[ignore = "needs the Embree harness's dumps (KINETRACE_EMBREE_DUMPS)"]
fn toys_matches_embree_dumps() {
    let dir = std::env::var("KINETRACE_EMBREE_DUMPS").expect("KINETRACE_EMBREE_DUMPS");
    let scene = kinetrace_gltf::load(&asset("toys.glb")).unwrap();
    for frame in frames() {
        let reference = read_dump(&std::path::Path::new(&dir).join(format!("toys-{frame}.tris")));
        let ours = world_triangles(&scene, frame);
        assert_eq!(ours.len(), reference.len(), "triangle count, frame {frame}");
        let (error, diagonal) = max_error(&ours, &reference);
        println!(
            "frame {frame}: max vertex error {error:e} = {:e} x diagonal {diagonal}",
            error / diagonal
        );
        assert!(error / diagonal < 1e-5, "frame {frame}");
    }
}

/// Frames to compare: `KINETRACE_EMBREE_FRAMES` (comma-separated), else 0 and 30.
fn frames() -> Vec<u64> {
    std::env::var("KINETRACE_EMBREE_FRAMES")
        .map(|s| s.split(',').filter_map(|f| f.trim().parse().ok()).collect())
        .unwrap_or_else(|_| vec![0, 30])
}

/// What the harness's dump of one frame of `toys.glb` sums to.
struct DumpFixture {
    frame: u64,
    triangles: usize,
    /// Sum over all vertices of each coordinate, in f64.
    sums: [f64; 3],
    /// Box of every triangle after the floor (the first two triangles).
    toys_min: [f32; 3],
    toys_max: [f32; 3],
}

/// Made from the dumps of `toys_matches_embree_dumps` with
/// ```text
/// python3 -c 'import sys,struct,array; b=open(sys.argv[1],"rb").read(); a=array.array("f"); a.frombytes(b[4:]);
///   t=a[18:]; print(struct.unpack("<I",b[:4])[0], [sum(a[i::3]) for i in range(3)],
///   [min(t[i::3]) for i in range(3)], [max(t[i::3]) for i in range(3)])' toys-K.tris
/// ```
const TOYS: [DumpFixture; 2] = [
    DumpFixture {
        frame: 0,
        triangles: 399_554,
        sums: [-16709.19833303988, 402580.97929338645, 15802.889201051206],
        toys_min: [-2.522_317, 0.0, -2.497_417_2],
        toys_max: [2.65, 0.741_121_9, 2.589_827],
    },
    DumpFixture {
        frame: 30,
        triangles: 399_554,
        sums: [-29088.94229837507, 402580.97929338645, -22407.338728748262],
        toys_min: [-2.593_057_9, 0.0, -2.584_843_4],
        toys_max: [2.584_843_4, 0.741_121_9, 2.564_119],
    },
];

#[test]
fn toys_agrees_with_recorded_embree_numbers() {
    let scene = kinetrace_gltf::load(&asset("toys.glb")).unwrap();
    let diagonal = scene.bounds.diagonal();
    for fixture in &TOYS {
        let ours = world_triangles(&scene, fixture.frame);
        assert_eq!(ours.len(), fixture.triangles, "frame {}", fixture.frame);
        let mut sums = [0.0f64; 3];
        for p in ours.iter().flatten() {
            for (sum, c) in sums.iter_mut().zip(p.to_array()) {
                *sum += f64::from(c);
            }
        }
        let vertices = 3.0 * ours.len() as f64;
        for (axis, (ours, theirs)) in sums.iter().zip(fixture.sums).enumerate() {
            let mean_error = (ours - theirs).abs() / vertices;
            assert!(
                mean_error < 1e-7 * f64::from(diagonal),
                "frame {} axis {axis}: {ours} vs {theirs}",
                fixture.frame
            );
        }
        let toys = Aabb::from_points(ours[2..].iter().flatten().copied());
        let expected = Aabb::new(fixture.toys_min.into(), fixture.toys_max.into());
        let error = (toys.min - expected.min)
            .abs()
            .max((toys.max - expected.max).abs())
            .max_element();
        assert!(
            error < 1e-5 * diagonal,
            "frame {}: {toys:?} vs {expected:?}",
            fixture.frame
        );
    }
}
