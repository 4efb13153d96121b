//! A live window on a traced glTF scene: every frame traced and shaded on the CPU and
//! presented with softbuffer (no GPU), the clips playing at their real speed (Bevy's `Time`).
//!
//! ```text
//! cargo run --release --example viewer -- assets/fox.glb [--size 800x600] [--scale 2]
//! ```
//!
//! Drag to turn the camera around the scene, scroll to move closer; the mesh under the cursor
//! is named (a ray query, `kinetrace::trace::RayCast`). Keys: `T` trace mode
//! (auto, single, packet), `S` structure (auto, bvh, grid, kd-tree), `U` the BVH's update
//! strategy (auto, refit, rebuild), `Space` pause, `R` camera back home, `P` screenshot to
//! `out/viewer.png`, `Esc` quit. `--frames N --screenshot PNG` presents N frames, saves the
//! last one as shown and quits (for checking it under Xvfb).

mod orbit;
mod overlay;

use std::num::NonZeroU32;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_transform::components::{GlobalTransform, Transform};
use clap::Parser;
use glam::Vec3;
use kinetrace::bvh::{UpdateMode, UpdateSettings};
use kinetrace::prelude::*;
use kinetrace::trace::{RayCast, VertexBounds};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, KeyEvent, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Window, WindowId};

use orbit::Orbit;
use overlay::Overlay;

/// Live window on a traced glTF scene.
#[derive(Parser, Debug)]
struct Args {
    /// The glTF file (.glb or .gltf).
    #[arg(default_value = "assets/fox.glb")]
    scene: PathBuf,
    /// Window size in pixels, WxH.
    #[arg(long, default_value = "800x600", value_parser = parse_size)]
    size: (u32, u32),
    /// Trace one pixel per SCALE x SCALE window pixels.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=8))]
    scale: u32,
    /// Present this many frames, then quit.
    #[arg(long)]
    frames: Option<u64>,
    /// Save the last frame presented (as shown, with its text) to this PNG.
    #[arg(long)]
    screenshot: Option<PathBuf>,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("size {s:?}: expected WxH, e.g. 800x600"))?;
    let parse = |v: &str| match v.parse::<u32>() {
        Ok(n) if (16..=8192).contains(&n) => Ok(n),
        _ => Err(format!(
            "size {s:?}: {v:?} is not a number of pixels in 16..=8192"
        )),
    };
    Ok((parse(w)?, parse(h)?))
}

fn main() {
    let args = Args::parse();
    if let Err(e) = run(args) {
        eprintln!("viewer: {e}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<(), String> {
    let mut viewer = Viewer::new(&args)?;
    let event_loop = EventLoop::new().map_err(|e| format!("no window can be opened here: {e}"))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    event_loop
        .run_app(&mut viewer)
        .map_err(|e| format!("window: {e}"))?;
    viewer.error.map_or(Ok(()), Err)
}

/// The window and what presents into it, made once the event loop runs.
struct Live {
    window: Rc<Window>,
    surface: softbuffer::Surface<Rc<Window>, Rc<Window>>,
}

struct Viewer {
    app: bevy_app::App,
    name: String,
    camera: Entity,
    orbit: Orbit,
    home: Orbit,
    overlay: Overlay,
    live: Option<Live>,
    size: (u32, u32),
    scale: u32,
    dragging: bool,
    cursor: Option<(f64, f64)>,
    fps: Fps,
    frames_left: Option<u64>,
    screenshot: Option<PathBuf>,
    /// The last frame presented, 0RGB, at window size.
    shown: Vec<u32>,
    /// The ray query the picking asks, made once.
    picker: SystemState<RayCast<'static, 'static>>,
    error: Option<String>,
}

impl Viewer {
    fn new(args: &Args) -> Result<Self, String> {
        let settings = RenderSettings {
            width: (args.size.0 / args.scale).max(1),
            height: (args.size.1 / args.scale).max(1),
            ..RenderSettings::default()
        };
        let mut sa = kinetrace::scene_app(&args.scene, settings, kinetrace::Stages::Shaded)
            .map_err(|e| e.to_string())?;
        for w in &sa.app.world().resource::<Diagnostics>().warnings {
            eprintln!("viewer: warning: {w}");
        }
        // Real time: the clock follows Bevy's `Time`.
        sa.app.add_plugins(bevy_time::TimePlugin);
        sa.app.update();
        let world = sa.app.world_mut();
        let (camera, world_from_camera) = world
            .query_filtered::<(Entity, &GlobalTransform), With<TraceCamera>>()
            .iter(world)
            .next()
            .map(|(e, g)| (e, g.affine()))
            .ok_or_else(|| format!("{}: no camera", args.scene.display()))?;
        let bounds = world
            .query_filtered::<&VertexBounds, With<TraceMesh>>()
            .iter(world)
            .fold(Aabb::EMPTY, |b, v| b.union(v.0));
        let target = if bounds.is_empty() {
            Vec3::ZERO
        } else {
            bounds.center()
        };
        // The orbit places the camera in world space: off its parent, if it had one.
        world.entity_mut(camera).remove::<ChildOf>();
        let home = Orbit::from_camera(&world_from_camera, target);
        let picker = SystemState::new(world);
        Ok(Self {
            app: sa.app,
            name: file_name(&args.scene),
            camera,
            orbit: home,
            home,
            overlay: Overlay::new(16.0),
            live: None,
            size: args.size,
            scale: args.scale,
            dragging: false,
            cursor: None,
            fps: Fps::default(),
            frames_left: args.frames,
            screenshot: args.screenshot.clone(),
            shown: Vec::new(),
            picker,
            error: None,
        })
    }

    /// Traces, shades and presents one frame.
    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        let Some(PhysicalSize { width, height }) =
            self.live.as_ref().map(|l| l.window.inner_size())
        else {
            return;
        };
        let (Some(w), Some(h)) = (NonZeroU32::new(width), NonZeroU32::new(height)) else {
            return;
        };
        self.size = (width, height);
        {
            let world = self.app.world_mut();
            let mut settings = world.resource_mut::<RenderSettings>();
            let (rw, rh) = ((width / self.scale).max(1), (height / self.scale).max(1));
            if (settings.width, settings.height) != (rw, rh) {
                (settings.width, settings.height) = (rw, rh);
            }
            let transform = self.orbit.transform();
            world
                .get_mut::<Transform>(self.camera)
                .expect("the camera keeps its transform")
                .set_if_neq(transform);
        }
        self.app.update();
        self.fps.tick();
        let mut lines = self.status_lines();
        if let Some(picked) = self.pick() {
            lines.push(picked);
        }
        let fb = self.app.world().resource::<Framebuffer>();
        self.shown.resize(width as usize * height as usize, 0);
        scale_into(fb, &mut self.shown, width as usize, height as usize);
        self.overlay.draw(&mut self.shown, width as usize, &lines);
        let live = self.live.as_mut().expect("checked above");
        let presented = live
            .surface
            .resize(w, h)
            .and_then(|()| live.surface.buffer_mut())
            .and_then(|mut buffer| {
                buffer.copy_from_slice(&self.shown);
                buffer.present()
            });
        if let Err(e) = presented {
            self.error = Some(format!("presenting the frame: {e}"));
            event_loop.exit();
            return;
        }
        if let Some(n) = self.frames_left.as_mut() {
            *n = n.saturating_sub(1);
            if *n == 0 {
                if let Some(path) = self.screenshot.clone() {
                    self.save(&path);
                }
                event_loop.exit();
            }
        }
    }

    fn status_lines(&self) -> Vec<String> {
        let world = self.app.world();
        let s = world.resource::<FrameStats>();
        let r = world.resource::<RenderSettings>();
        let accel = world.resource::<AccelSettings>().mode;
        let update = world.resource::<UpdateSettings>().mode;
        let clock = world.resource::<FrameClock>();
        vec![
            format!(
                "{}   {}x{}   {:.1} fps   t {:.2} s{}",
                self.name,
                r.width,
                r.height,
                self.fps.rate,
                clock.seconds(),
                if clock.paused { " (paused)" } else { "" }
            ),
            format!(
                "ms: animate {:.2}  update {:.2}  primary {:.2}  shadow {:.2}  shade {:.2}",
                s.animate_ms, s.update_ms, s.primary_ms, s.shadow_ms, s.shade_ms
            ),
            format!(
                "[T] trace {}   [S] structure {}   [U] update {}   [Space] pause   [R] home   [P] png",
                r.trace.name(),
                accel.name(),
                update_name(update)
            ),
        ]
    }

    /// What lies under the cursor, asked of this frame's structures through
    /// [`kinetrace::trace::RayCast`] (the game's ray query), as a line of text.
    fn pick(&mut self) -> Option<String> {
        use kinetrace::trace::{RayFilter, View};
        let (cx, cy) = self.cursor?;
        let world = self.app.world();
        let r = world.resource::<RenderSettings>();
        let (w, h) = (r.width, r.height);
        let (x, y) = ((cx as u32) / self.scale, (cy as u32) / self.scale);
        if x >= w || y >= h {
            return None;
        }
        let (yfov, placed) = {
            let e = world.entity(self.camera);
            (
                e.get::<TraceCamera>()?.yfov,
                e.get::<GlobalTransform>()?.affine(),
            )
        };
        let ray = View::new(&placed, yfov, w, h).ray(x, y);
        let hit = self
            .picker
            .get(world)
            .ok()?
            .closest(&ray, &RayFilter::All)?;
        let name = world
            .get::<TraceMesh>(hit.entity)
            .map_or_else(String::new, |m| m.0.name.clone());
        Some(format!(
            "under the cursor: {} \"{name}\" triangle {} at {:.3} ({:.2}, {:.2}, {:.2})",
            hit.entity, hit.triangle, hit.t, hit.point.x, hit.point.y, hit.point.z
        ))
    }

    fn key(&mut self, event: &KeyEvent, event_loop: &ActiveEventLoop) {
        if event.state != ElementState::Pressed || event.repeat {
            return;
        }
        let world = self.app.world_mut();
        match event.logical_key.as_ref() {
            Key::Named(NamedKey::Escape) => event_loop.exit(),
            Key::Named(NamedKey::Space) => {
                let mut clock = world.resource_mut::<FrameClock>();
                clock.paused = !clock.paused;
            }
            Key::Character(c) => match c.to_ascii_lowercase().as_str() {
                "t" => {
                    let mut r = world.resource_mut::<RenderSettings>();
                    r.trace = match r.trace {
                        TraceMode::Auto => TraceMode::Single,
                        TraceMode::Single => TraceMode::Packet,
                        TraceMode::Packet => TraceMode::Auto,
                    };
                }
                "s" => {
                    let mut a = world.resource_mut::<AccelSettings>();
                    a.mode = match a.mode {
                        AccelMode::Auto => AccelMode::Fixed(AccelKind::Bvh),
                        AccelMode::Fixed(AccelKind::Bvh) => AccelMode::Fixed(AccelKind::Grid),
                        AccelMode::Fixed(AccelKind::Grid) => AccelMode::Fixed(AccelKind::KdTree),
                        AccelMode::Fixed(AccelKind::KdTree) => AccelMode::Auto,
                    };
                }
                "u" => {
                    let mut u = world.resource_mut::<UpdateSettings>();
                    u.mode = match u.mode {
                        UpdateMode::Auto => UpdateMode::Refit,
                        UpdateMode::Refit => UpdateMode::Rebuild,
                        UpdateMode::Rebuild => UpdateMode::Auto,
                    };
                }
                "r" => self.orbit = self.home,
                "p" => self.save(Path::new("out/viewer.png")),
                _ => {}
            },
            _ => {}
        }
    }

    /// Writes the frame as shown to `path` (PNG), saying where.
    fn save(&mut self, path: &Path) {
        let (w, h) = self.size;
        let rgb: Vec<u8> = self
            .shown
            .iter()
            .flat_map(|p| [(p >> 16) as u8, (p >> 8) as u8, *p as u8])
            .collect();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::create_dir_all(dir);
        }
        match image::save_buffer(path, &rgb, w, h, image::ColorType::Rgb8) {
            Ok(()) => eprintln!("viewer: wrote {}", path.display()),
            Err(e) => self.error = Some(format!("{}: {e}", path.display())),
        }
    }
}

impl ApplicationHandler for Viewer {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.live.is_some() {
            return;
        }
        let attributes = Window::default_attributes()
            .with_title(format!("kinetrace: {}", self.name))
            .with_inner_size(PhysicalSize::new(self.size.0, self.size.1));
        let made = event_loop
            .create_window(attributes)
            .map_err(|e| e.to_string())
            .and_then(|window| {
                let window = Rc::new(window);
                let context =
                    softbuffer::Context::new(window.clone()).map_err(|e| e.to_string())?;
                let surface = softbuffer::Surface::new(&context, window.clone())
                    .map_err(|e| e.to_string())?;
                Ok(Live { window, surface })
            });
        match made {
            Ok(live) => self.live = Some(live),
            Err(e) => {
                self.error = Some(format!("opening the window: {e}"));
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::RedrawRequested => self.redraw(event_loop),
            WindowEvent::KeyboardInput { event, .. } => self.key(&event, event_loop),
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => self.dragging = state == ElementState::Pressed,
            WindowEvent::CursorMoved { position, .. } => {
                let now = (position.x, position.y);
                if let (true, Some(before)) = (self.dragging, self.cursor) {
                    let (dx, dy) = ((now.0 - before.0) as f32, (now.1 - before.1) as f32);
                    self.orbit.drag(dx, dy, self.size.1 as f32);
                }
                self.cursor = Some(now);
            }
            WindowEvent::MouseWheel { delta, .. } => self.orbit.zoom(match delta {
                MouseScrollDelta::LineDelta(_, y) => y,
                MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
            }),
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _: &ActiveEventLoop) {
        if let Some(live) = &self.live {
            live.window.request_redraw();
        }
    }
}

/// Frames per second over the last half second or so.
#[derive(Default)]
struct Fps {
    since: Option<Instant>,
    frames: u32,
    rate: f64,
}

impl Fps {
    fn tick(&mut self) {
        let now = Instant::now();
        let since = *self.since.get_or_insert(now);
        self.frames += 1;
        let dt = now.duration_since(since).as_secs_f64();
        if dt >= 0.5 {
            self.rate = f64::from(self.frames) / dt;
            (self.since, self.frames) = (Some(now), 0);
        }
    }
}

/// The framebuffer (RGBA8) stretched over `out` (0RGB, `width x height`), nearest pixel.
fn scale_into(fb: &Framebuffer, out: &mut [u32], width: usize, height: usize) {
    let (fw, fh) = (fb.width as usize, fb.height as usize);
    if fw == 0 || fh == 0 || fb.pixels.len() < fw * fh {
        out.fill(0);
        return;
    }
    for (y, row) in out.chunks_mut(width).enumerate().take(height) {
        let src = &fb.pixels[(y * fh / height) * fw..][..fw];
        for (x, px) in row.iter_mut().enumerate() {
            let [r, g, b, _] = src[x * fw / width];
            *px = (u32::from(r) << 16) | (u32::from(g) << 8) | u32::from(b);
        }
    }
}

fn update_name(mode: UpdateMode) -> &'static str {
    match mode {
        UpdateMode::Auto => "auto",
        UpdateMode::Refit => "refit",
        UpdateMode::Rebuild => "rebuild",
    }
}

fn file_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}
