//! Agreement with Intel Embree's benchmark harness (`shared/tools/embree-bench`), which
//! evaluates glTF scenes independently (tinygltf, f64 matrices): rigid instances (toys),
//! skins (fox, robot: four skins sharing 43 joints under a scaled parent) and morph targets
//! (marbles, explode; robot's heads), and the harness's own feature scene (`features.glb`,
//! from its `tests/make_test_scene.py`: STEP and CUBICSPLINE on every path including weights,
//! a matrix node, interleaved buffers, a sparse target, normalised byte weights, a skinned
//! node whose own transform is ignored).

mod common;

use common::{asset, read_dump, world_triangles};
use std::path::Path;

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

/// Scenes of the full-dump check and the frames of each.
const DUMPED: [(&str, &[u64]); 6] = [
    ("toys", &[0, 30]),
    ("fox", &[0, 15, 30, 45]),
    ("robot", &[0, 15, 30, 45]),
    ("marbles", &[0, 15, 30, 45]),
    ("explode", &[0, 15, 30, 45]),
    ("features", &[0, 7, 15, 22, 30, 45]),
];

/// The one-off check against full dumps. Make them, for each scene S and frame K of
/// [`DUMPED`], with
/// `target/embree-bench/embree-bench ../shared/bench/scenes/S.glb --frame K --no-warmup --size 64 --dump-tris DIR/S-K.tris`,
/// then run
/// `KINETRACE_EMBREE_DUMPS=DIR cargo test --release -p kinetrace_gltf --test embree -- --ignored --nocapture`
/// (`KINETRACE_EMBREE_SCENES=fox,robot` picks scenes).
#[test]
#[ignore = "needs the Embree harness's dumps (KINETRACE_EMBREE_DUMPS)"]
fn scenes_match_embree_dumps() {
    let dir = std::env::var("KINETRACE_EMBREE_DUMPS").expect("KINETRACE_EMBREE_DUMPS");
    let only = std::env::var("KINETRACE_EMBREE_SCENES").ok();
    let picked = |name: &str| {
        only.as_ref()
            .is_none_or(|o| o.split(',').any(|s| s == name))
    };
    for (name, frames) in DUMPED.into_iter().filter(|(name, _)| picked(name)) {
        let scene = kinetrace_gltf::load(&asset(&format!("{name}.glb"))).unwrap();
        for &frame in frames {
            let dump = Path::new(&dir).join(format!("{name}-{frame}.tris"));
            let reference = read_dump(&dump);
            let ours = world_triangles(&scene, frame);
            assert_eq!(
                ours.len(),
                reference.len(),
                "{name} frame {frame}: triangles"
            );
            let (error, diagonal) = max_error(&ours, &reference);
            println!(
                "{name} frame {frame}: max vertex error {error:e} = {:e} x diagonal {diagonal}",
                error / diagonal
            );
            assert!(error / diagonal < 1e-5, "{name} frame {frame}");
        }
    }
}

/// What the harness's dump of one frame sums to.
struct DumpFixture {
    frame: u64,
    triangles: usize,
    /// Sum over all vertices of each coordinate, in f64.
    sums: [f64; 3],
    /// Box of every triangle but the floor's two.
    body_min: [f32; 3],
    body_max: [f32; 3],
}

/// Made from the dumps of [`scenes_match_embree_dumps`] with
/// ```text
/// python3 -c 'import sys,struct,array; b=open(sys.argv[1],"rb").read(); a=array.array("f"); a.frombytes(b[4:]);
///   lo,hi=int(sys.argv[2]),int(sys.argv[3]); t=a[18*lo:len(a)-18*hi];
///   print(struct.unpack("<I",b[:4])[0], [sum(a[i::3]) for i in range(3)],
///   [min(t[i::3]) for i in range(3)], [max(t[i::3]) for i in range(3)])' S-K.tris LO HI
/// ```
/// with `LO HI` the floor's triangles at the start and the end: `2 0` for toys, `0 2` for the
/// others.
const TOYS: [DumpFixture; 2] = [
    DumpFixture {
        frame: 0,
        triangles: 399_554,
        sums: [-16709.19833303988, 402580.97929338645, 15802.889201051206],
        body_min: [-2.522317, 0.0, -2.4974172],
        body_max: [2.65, 0.7411219, 2.589827],
    },
    DumpFixture {
        frame: 30,
        triangles: 399_554,
        sums: [-29088.94229837507, 402580.97929338645, -22407.338728748262],
        body_min: [-2.5930579, 0.0, -2.5848434],
        body_max: [2.5848434, 0.7411219, 2.564119],
    },
];

const FOX: [DumpFixture; 4] = [
    DumpFixture {
        frame: 0,
        triangles: 578,
        sums: [118.98681780695915, 60358.385086238384, -2828.740788459778],
        body_min: [-12.640213, -0.020710945, -95.76456],
        body_max: [12.545002, 76.85774, 68.894],
    },
    DumpFixture {
        frame: 15,
        triangles: 578,
        sums: [-701.6068871021271, 60442.6335888505, -6638.955118656158],
        body_min: [-12.488872, 0.4354356, -96.04512],
        body_max: [12.689927, 72.201416, 70.18121],
    },
    DumpFixture {
        frame: 30,
        triangles: 578,
        sums: [-49.1269512437284, 59658.462133049965, -1696.177059173584],
        body_min: [-12.612566, -1.1143713, -91.46781],
        body_max: [12.572868, 75.641174, 69.97229],
    },
    DumpFixture {
        frame: 45,
        triangles: 578,
        sums: [727.57665848732, 58856.27312403917, -4784.183475255966],
        body_min: [-12.509626, -0.3400879, -96.45578],
        body_max: [12.674389, 76.952805, 69.5715],
    },
];
const ROBOT: [DumpFixture; 4] = [
    DumpFixture {
        frame: 0,
        triangles: 3239,
        sums: [-143.0108933742158, 18868.97677642107, 1773.96530491882],
        body_min: [-1.5206947, -0.020304441, -1.2817639],
        body_max: [1.5787643, 4.476509, 1.3461063],
    },
    DumpFixture {
        frame: 15,
        triangles: 3239,
        sums: [-461.3682296331972, 18494.557741090655, 3310.259259428829],
        body_min: [-1.5206947, -0.020304441, -0.81455505],
        body_max: [1.5787641, 4.461937, 1.8546677],
    },
    DumpFixture {
        frame: 30,
        triangles: 3239,
        sums: [-741.4576776009053, 21077.812296018004, 2003.3155713668093],
        body_min: [-3.0264237, -0.020304441, -0.84717906],
        body_max: [2.932099, 4.5892096, 1.7687324],
    },
    DumpFixture {
        frame: 45,
        triangles: 3239,
        sums: [-719.797173736617, 19506.96825774014, 2003.3071604650468],
        body_min: [-2.1776266, -0.020304441, -0.84717906],
        body_max: [2.09032, 4.5892096, 1.7687324],
    },
];
const MARBLES: [DumpFixture; 4] = [
    DumpFixture {
        frame: 0,
        triangles: 10242,
        sums: [-2514.3949287869036, 1971.5469481069595, 249.83180030435324],
        body_min: [-0.99031186, -0.993129, -0.97829896],
        body_max: [0.86734647, 0.9917205, 0.9408036],
    },
    DumpFixture {
        frame: 15,
        triangles: 10242,
        sums: [1696.8496627360582, -7052.495621502399, -6005.898602284491],
        body_min: [-0.91219735, -0.989575, -0.9591495],
        body_max: [0.7768815, 0.89135695, 0.8646057],
    },
    DumpFixture {
        frame: 30,
        triangles: 10242,
        sums: [487.2293534576893, -6128.517604678869, 353.3060729801655],
        body_min: [-0.9380275, -0.9891257, -0.9548166],
        body_max: [0.91898495, 0.67905474, 0.8911182],
    },
    DumpFixture {
        frame: 45,
        triangles: 10242,
        sums: [-2358.4463925287127, -4041.4324824884534, 2224.524044856429],
        body_min: [-0.94274354, -0.99099296, -0.9773721],
        body_max: [0.94506264, 0.85006094, 0.92499566],
    },
];
const EXPLODE: [DumpFixture; 4] = [
    DumpFixture {
        frame: 0,
        triangles: 5858,
        sums: [0.005009755492210388, 8589.924343943596, 33.55362233326014],
        body_min: [-0.27449182, 0.0, -0.49999997],
        body_max: [0.27449182, 0.98400426, 0.49999997],
    },
    DumpFixture {
        frame: 15,
        triangles: 5858,
        sums: [23.018073177423503, 11600.67925240472, 18.166526138375048],
        body_min: [-0.58719444, 0.0, -0.89688146],
        body_max: [0.5953896, 1.5268278, 0.9308288],
    },
    DumpFixture {
        frame: 30,
        triangles: 5858,
        sums: [69.04419622785645, 11090.844921877142, -12.60767123522237],
        body_min: [-1.3880706, 0.0, -1.6941946],
        body_max: [1.3387115, 2.1624691, 1.8161016],
    },
    DumpFixture {
        frame: 45,
        triangles: 5858,
        sums: [115.07032682106365, 6054.226151003502, -43.381869153585285],
        body_min: [-2.1799927, 0.0, -2.507824],
        body_max: [2.0984366, 2.1727965, 2.7026327],
    },
];
const FEATURES: [DumpFixture; 6] = [
    DumpFixture {
        frame: 0,
        triangles: 46,
        sums: [2.194453304633498, 151.34186163917184, 21.609019592404366],
        body_min: [-3.4510186, -0.02396002, -2.45],
        body_max: [3.2751327, 2.4119701, 1.5],
    },
    DumpFixture {
        frame: 7,
        triangles: 46,
        sums: [0.9706286378204823, 152.77298382297158, 20.39500219002366],
        body_min: [-3.4510186, -0.059400126, -2.6966758],
        body_max: [3.2751327, 2.3974235, 1.5],
    },
    DumpFixture {
        frame: 15,
        triangles: 46,
        sums: [-2.985240121372044, 182.5525578595698, 21.227417655289173],
        body_min: [-3.4510186, -0.02396002, -2.7889802],
        body_max: [3.2751327, 2.5982003, 1.5],
    },
    DumpFixture {
        frame: 22,
        triangles: 46,
        sums: [0.291596420109272, 187.91917834058404, 21.641817055642605],
        body_min: [-3.4510186, -0.02396002, -2.751977],
        body_max: [3.2751327, 2.7866802, 1.5],
    },
    DumpFixture {
        frame: 30,
        triangles: 46,
        sums: [67.0691124945879, 190.72193846479058, 68.03908900171518],
        body_min: [-3.619163, -0.02396002, -1.6600676],
        body_max: [3.2751327, 3.2223003, 1.5],
    },
    DumpFixture {
        frame: 45,
        triangles: 46,
        sums: [16.67061073333025, 139.80572933331132, 88.24012714251876],
        body_min: [-3.535091, -0.54901916, -1.5625622],
        body_max: [3.2751327, 2.270385, 1.8442676],
    },
];

/// Checks `name`'s frames against `fixtures`; the floor's two triangles are `floor_first` or
/// last.
fn agrees_with_fixtures(name: &str, fixtures: &[DumpFixture], floor_first: bool) {
    let scene = kinetrace_gltf::load(&asset(&format!("{name}.glb"))).unwrap();
    let diagonal = scene.bounds.diagonal();
    for fixture in fixtures {
        let frame = fixture.frame;
        let ours = world_triangles(&scene, frame);
        assert_eq!(ours.len(), fixture.triangles, "{name} frame {frame}");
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
                mean_error < 1e-6 * f64::from(diagonal),
                "{name} frame {frame} axis {axis}: {ours} vs {theirs}"
            );
        }
        let body = if floor_first {
            &ours[2..]
        } else {
            &ours[..ours.len() - 2]
        };
        let body = Aabb::from_points(body.iter().flatten().copied());
        let expected = Aabb::new(fixture.body_min.into(), fixture.body_max.into());
        let error = (body.min - expected.min)
            .abs()
            .max((body.max - expected.max).abs())
            .max_element();
        assert!(
            error < 1e-5 * diagonal,
            "{name} frame {frame}: {body:?} vs {expected:?}"
        );
    }
}

#[test]
fn toys_agrees_with_recorded_embree_numbers() {
    agrees_with_fixtures("toys", &TOYS, true);
}

#[test]
fn fox_skin_agrees_with_recorded_embree_numbers() {
    agrees_with_fixtures("fox", &FOX, false);
}

#[test]
fn robot_skins_and_morphs_agree_with_recorded_embree_numbers() {
    agrees_with_fixtures("robot", &ROBOT, false);
}

#[test]
fn marbles_morph_agrees_with_recorded_embree_numbers() {
    agrees_with_fixtures("marbles", &MARBLES, false);
}

#[test]
fn explode_morph_agrees_with_recorded_embree_numbers() {
    agrees_with_fixtures("explode", &EXPLODE, false);
}

#[test]
fn feature_scene_agrees_with_recorded_embree_numbers() {
    agrees_with_fixtures("features", &FEATURES, false);
}
