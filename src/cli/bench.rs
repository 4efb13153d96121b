//! `kinetrace bench`: the benchmark protocol (`bench/PROTOCOL.md`). Frame `f` samples every
//! clip at `f / 30` s; each frame is updated, then 1024² primary rays and one shadow ray per
//! hit are traced. One untimed warm-up pass over the sequence precedes the timed pass; rows
//! are per frame, then one summary with the medians.

use std::path::PathBuf;

use clap::Args;
use kinetrace::Error;
use kinetrace::prelude::*;
use serde::Serialize;

/// Arguments of `bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// The glTF 2.0 file (.glb or .gltf).
    pub scene: PathBuf,
    /// Frames N (0..N), A..B (B excluded) or A..=B (default: 60 for an animated scene, else 1).
    #[arg(long, value_parser = super::parse_frames)]
    pub frames: Option<std::ops::Range<u64>>,
    /// Image size, N or WxH (the protocol's is 1024; others are for quick checks).
    #[arg(long, default_value = "1024", value_parser = super::parse_size)]
    pub size: (u32, u32),
    /// Screen tile edge per parallel task.
    #[arg(long, default_value_t = 16)]
    pub tile: u32,
    /// Skip the untimed warm-up pass.
    #[arg(long)]
    pub no_warmup: bool,
    /// Trace only, as the protocol times (no shading: the two columns' fps are not
    /// reported).
    #[arg(long)]
    pub trace_only: bool,
    /// One JSON object per line instead of a table.
    #[arg(long)]
    pub json: bool,
    /// How the scene plays.
    #[command(flatten)]
    pub options: super::SceneArgs,
}

/// One frame's row.
#[derive(Serialize, Debug, Clone)]
struct Row {
    scene: String,
    frame: u64,
    t: f64,
    hits: u64,
    sum_t: f64,
    occluded: u64,
    update_ms: f64,
    accel_ms: f64,
    primary_ms: f64,
    shadow_ms: f64,
    /// Full shading (textures, lights, the framebuffer's bytes).
    shade_ms: f64,
    /// The raycast column's flat shading of the same hits.
    raycast_shade_ms: f64,
    /// The raycast column: update, primary rays and flat shading, as frames a second.
    raycast_fps: f64,
    /// The full column: update, primary and shadow rays and full shading, as frames a
    /// second.
    full_fps: f64,
    mrays_primary: f64,
    mrays_shadow: f64,
    box_tests_per_ray: f64,
    tri_tests_per_ray: f64,
    /// Nodes popped per ray (a packet's visit counts once for all its rays; grid cells for a
    /// grid).
    nodes_per_ray: f64,
    /// Ray–triangle tests per primary ray.
    primary_tri_tests_per_ray: f64,
    /// Nodes (or grid cells) visited per primary ray.
    primary_nodes_per_ray: f64,
    /// Instances of the top level each primary ray entered (a ray counts once per instance
    /// visit, whether alone or in a packet).
    primary_instances_per_ray: f64,
    object_builds: u64,
    tlas_builds: u64,
    objects: Vec<ObjectRow>,
}

/// What the update did to one deforming object in a frame.
#[derive(Serialize, Debug, Clone)]
struct ObjectRow {
    name: String,
    /// The structure updated: bvh, grid or kdtree.
    structure: &'static str,
    action: &'static str,
    degradation: f32,
    ms: f64,
}

/// The summary line: medians over the timed frames.
#[derive(Serialize, Debug)]
struct Summary {
    summary: bool,
    scene: String,
    frames: u64,
    triangles: u64,
    load_ms: f64,
    initial_build_ms: f64,
    update_ms: f64,
    primary_ms: f64,
    shadow_ms: f64,
    total_ms: f64,
    /// Median full shading.
    shade_ms: f64,
    /// Median flat shading (the raycast column's).
    raycast_shade_ms: f64,
    /// Full shading over the traced part (update + primary + shadow), of the medians.
    shade_share: f64,
    /// Median of each frame's raycast-column fps.
    raycast_fps: f64,
    /// Median of each frame's full-column fps.
    full_fps: f64,
    mrays_primary: f64,
    mrays_shadow: f64,
    box_tests_per_ray: f64,
    tri_tests_per_ray: f64,
    nodes_per_ray: f64,
    threads: usize,
    /// The image's width and height.
    size: [u32; 2],
    tile: u32,
    trace: &'static str,
    packet: u32,
    simd: &'static str,
    /// `--accel`: the structure choice.
    accel: &'static str,
    /// `--triangle`: the BVH's ray–triangle test.
    triangle: &'static str,
    /// Auto's trial on often-rebuilt deforming objects: median frame ms per kind tried.
    auto_trial: Vec<(&'static str, f64)>,
    /// The kind the trial kept, when it ran.
    auto_choice: Option<&'static str>,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn fps_of(ms: f64) -> f64 {
    if ms > 0.0 { 1e3 / ms } else { 0.0 }
}

fn row(scene: &str, s: &FrameStats, fps: f64, pixels: u64) -> Row {
    let rays = (s.primary.rays + s.shadow.rays).max(1) as f64;
    let mrays = |n: u64, ms: f64| if ms > 0.0 { n as f64 / (ms * 1e3) } else { 0.0 };
    Row {
        scene: scene.to_owned(),
        frame: s.frame,
        t: s.frame as f64 / fps,
        hits: s.hits,
        sum_t: s.sum_t,
        occluded: s.occluded,
        update_ms: s.update_ms,
        accel_ms: s.accel_ms,
        primary_ms: s.primary_ms,
        shadow_ms: s.shadow_ms,
        shade_ms: s.shade_ms,
        raycast_shade_ms: s.raycast_shade_ms,
        raycast_fps: fps_of(s.update_ms + s.primary_ms + s.raycast_shade_ms),
        full_fps: fps_of(s.update_ms + s.primary_ms + s.shadow_ms + s.shade_ms),
        mrays_primary: mrays(pixels, s.primary_ms),
        mrays_shadow: mrays(s.hits, s.shadow_ms),
        box_tests_per_ray: (s.primary.ray_box_tests + s.shadow.ray_box_tests) as f64 / rays,
        tri_tests_per_ray: (s.primary.ray_tri_tests + s.shadow.ray_tri_tests) as f64 / rays,
        nodes_per_ray: (s.primary.nodes_visited + s.shadow.nodes_visited) as f64 / rays,
        primary_tri_tests_per_ray: s.primary.ray_tri_tests as f64 / s.primary.rays.max(1) as f64,
        primary_nodes_per_ray: s.primary.nodes_visited as f64 / s.primary.rays.max(1) as f64,
        primary_instances_per_ray: s.primary.instances_entered as f64
            / s.primary.rays.max(1) as f64,
        object_builds: s.object_builds,
        tlas_builds: s.tlas_builds,
        objects: s
            .objects
            .iter()
            .map(|o| ObjectRow {
                name: o.name.clone(),
                structure: o.structure.name(),
                action: o.action.name(),
                degradation: o.degradation,
                ms: o.ms,
            })
            .collect(),
    }
}

/// Runs `frames` once and returns each frame's stats.
pub fn pass(sa: &mut kinetrace::SceneApp, frames: std::ops::Range<u64>) -> Vec<FrameStats> {
    frames
        .map(|f| {
            sa.app.world_mut().resource_mut::<FrameClock>().frame = f;
            sa.app.update();
            sa.app.world().resource::<FrameStats>().clone()
        })
        .collect()
}

/// Runs the protocol.
pub fn run(args: &BenchArgs) -> Result<(), Error> {
    let name = args
        .scene
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let settings = RenderSettings {
        width: args.size.0,
        height: args.size.1,
        tile: args.tile,
        shadows: true,
        ..RenderSettings::default()
    };
    let stages = if args.trace_only {
        kinetrace::Stages::TraceOnly
    } else {
        kinetrace::Stages::Shaded
    };
    let mut sa = kinetrace::scene_app(&args.scene, settings, stages)?;
    sa.app.insert_resource(kinetrace::shade::TimeRaycastColumn);
    let options = args.options.options()?;
    options.check_samples(args.size)?;
    options.apply(&mut sa, &args.scene)?;
    let (trace, packet) = (options.trace, options.packet);
    super::render::print_warnings(&sa);
    let range = args
        .frames
        .clone()
        .unwrap_or(0..if sa.scene.is_animated() { 60 } else { 1 });
    let frames = range.end - range.start;
    let pixels = u64::from(args.size.0) * u64::from(args.size.1);
    let fps = sa.app.world().resource::<FrameClock>().fps;
    let first = pass(&mut sa, range.clone());
    let initial_build_ms = first.first().map(|s| s.accel_ms);

    let timed = if args.no_warmup {
        first
    } else {
        pass(&mut sa, range)
    };
    // Auto's trial ran in the warm-up pass (when there was one).
    let trial = sa
        .app
        .world()
        .get_resource::<kinetrace::trace::AutoTrial>()
        .cloned()
        .unwrap_or_default();
    let rows: Vec<Row> = timed.iter().map(|s| row(&name, s, fps, pixels)).collect();
    let summary = Summary {
        summary: true,
        scene: name.clone(),
        frames,
        triangles: sa.scene.summary().drawn_triangles as u64,
        load_ms: sa.load_ms,
        initial_build_ms: initial_build_ms.unwrap_or(0.0),
        update_ms: median(rows.iter().map(|r| r.update_ms).collect()),
        primary_ms: median(rows.iter().map(|r| r.primary_ms).collect()),
        shadow_ms: median(rows.iter().map(|r| r.shadow_ms).collect()),
        total_ms: median(
            rows.iter()
                .map(|r| r.update_ms + r.primary_ms + r.shadow_ms)
                .collect(),
        ),
        shade_ms: median(rows.iter().map(|r| r.shade_ms).collect()),
        raycast_shade_ms: median(rows.iter().map(|r| r.raycast_shade_ms).collect()),
        shade_share: median(
            rows.iter()
                .map(|r| r.shade_ms / (r.update_ms + r.primary_ms + r.shadow_ms).max(1e-9))
                .collect(),
        ),
        raycast_fps: median(rows.iter().map(|r| r.raycast_fps).collect()),
        full_fps: median(rows.iter().map(|r| r.full_fps).collect()),
        mrays_primary: median(rows.iter().map(|r| r.mrays_primary).collect()),
        mrays_shadow: median(rows.iter().map(|r| r.mrays_shadow).collect()),
        box_tests_per_ray: median(rows.iter().map(|r| r.box_tests_per_ray).collect()),
        tri_tests_per_ray: median(rows.iter().map(|r| r.tri_tests_per_ray).collect()),
        nodes_per_ray: median(rows.iter().map(|r| r.nodes_per_ray).collect()),
        threads: rayon::current_num_threads(),
        size: [args.size.0, args.size.1],
        tile: args.tile,
        trace: trace.name(),
        packet,
        simd: kinetrace::bvh::simd_level().name(),
        accel: options.accel.name(),
        // What the BVH plugin used, read back from the app.
        triangle: sa
            .app
            .world()
            .get_resource::<kinetrace::bvh::BvhSettings>()
            .map_or(options.triangle, |b| b.triangle_test)
            .name(),
        auto_trial: trial
            .medians
            .iter()
            .map(|(k, ms)| (k.name(), *ms))
            .collect(),
        auto_choice: match trial.state {
            kinetrace::trace::TrialState::Decided(k) => Some(k.name()),
            _ => None,
        },
    };
    if args.json {
        for r in &rows {
            println!("{}", serde_json::to_string(r).expect("rows serialise"));
        }
        println!(
            "{}",
            serde_json::to_string(&summary).expect("summary serialises")
        );
    } else {
        print_table(&rows, &summary);
    }
    Ok(())
}

/// `name action degradation%` per object, at most four, then a count of the rest.
fn objects_text(objects: &[ObjectRow]) -> String {
    let mut parts: Vec<String> = objects
        .iter()
        .take(4)
        .map(|o| match o.structure {
            "bvh" => format!("{} {} {:.1}%", o.name, o.action, 100.0 * o.degradation),
            kind => format!("{} {kind} {}", o.name, o.action),
        })
        .collect();
    if objects.len() > 4 {
        parts.push(format!("+{} more", objects.len() - 4));
    }
    parts.join(", ")
}

fn print_table(rows: &[Row], s: &Summary) {
    println!(
        "{:>5} {:>8} {:>16} {:>8} {:>9} {:>9} {:>9} {:>8} {:>8} {:>7} {:>7}",
        "frame",
        "hits",
        "sum_t",
        "occluded",
        "update",
        "primary",
        "shadow",
        "Mray/s",
        "Mray/s",
        "box/ray",
        "tri/ray  objects (action degradation)"
    );
    println!(
        "{:>5} {:>8} {:>16} {:>8} {:>9} {:>9} {:>9} {:>8} {:>8} {:>7} {:>7}",
        "", "", "", "", "ms", "ms", "ms", "primary", "shadow", "", ""
    );
    for r in rows {
        println!(
            "{:>5} {:>8} {:>16.3} {:>8} {:>9.2} {:>9.2} {:>9.2} {:>8.2} {:>8.2} {:>7.1} {:>7.1}  {}",
            r.frame,
            r.hits,
            r.sum_t,
            r.occluded,
            r.update_ms,
            r.primary_ms,
            r.shadow_ms,
            r.mrays_primary,
            r.mrays_shadow,
            r.box_tests_per_ray,
            r.tri_tests_per_ray,
            objects_text(&r.objects)
        );
    }
    println!(
        "median over {} frames of {} ({} triangles drawn, {} threads): update {:.2} ms, primary {:.2} ms ({:.2} Mray/s), shadow {:.2} ms ({:.2} Mray/s), total {:.2} ms; load {:.1} ms, initial build {:.2} ms; trace {} ({}x{} packets, {}), accel {}, {} triangle test",
        s.frames,
        s.scene,
        s.triangles,
        s.threads,
        s.update_ms,
        s.primary_ms,
        s.mrays_primary,
        s.shadow_ms,
        s.mrays_shadow,
        s.total_ms,
        s.load_ms,
        s.initial_build_ms,
        s.trace,
        s.packet,
        s.packet,
        s.simd,
        s.accel,
        s.triangle
    );
    if s.shade_ms > 0.0 {
        println!(
            "shading {:.2} ms ({:.0} % of the traced part), flat {:.2} ms: raycast column {:.1} fps, full column {:.1} fps",
            s.shade_ms,
            100.0 * s.shade_share,
            s.raycast_shade_ms,
            s.raycast_fps,
            s.full_fps
        );
    }
    if let Some(kind) = s.auto_choice {
        let tried: Vec<String> = s
            .auto_trial
            .iter()
            .map(|(k, ms)| format!("{k} {ms:.2} ms"))
            .collect();
        println!(
            "auto: often-rebuilt deforming objects measured per kind ({}); kept {kind}",
            tried.join(", ")
        );
    }
}
