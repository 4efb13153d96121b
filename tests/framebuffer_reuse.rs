//! The shading writes every pixel of a framebuffer it reuses without clearing it first: a
//! frame shaded into the last frame's framebuffer is the frame shaded into a new one, on the
//! very frame an object leaves the view, HDR is turned on or off, the samples per pixel or
//! the image size change.

mod common;

use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace::prelude::*;
use kinetrace::shade::ShadingSettings;

/// What a frame can change: where the square is, HDR, samples per pixel, image size.
#[derive(Clone, Copy, Debug)]
struct State {
    at: Vec3,
    hdr: bool,
    spp: u32,
    size: u32,
}

fn set(app: &mut App, square: Entity, s: State) {
    let world = app.world_mut();
    world.get_mut::<Transform>(square).unwrap().translation = s.at;
    world.resource_mut::<ShadingSettings>().0.hdr = s.hdr;
    let mut r = world.resource_mut::<RenderSettings>();
    (r.spp, r.width, r.height) = (s.spp, s.size, s.size);
}

fn app(s: State) -> (App, Entity) {
    let mut app = common::small_app(s.size);
    app.world_mut().resource_mut::<FrameClock>().auto_advance = false;
    let square = common::spawn_square(&mut app, s.at);
    set(&mut app, square, s);
    app.update();
    (app, square)
}

fn pixels(app: &App) -> (u32, u32, Vec<[u8; 4]>, Vec<[f32; 3]>) {
    let fb = app.world().resource::<Framebuffer>();
    (fb.width, fb.height, fb.pixels.clone(), fb.hdr.clone())
}

#[test]
fn a_reused_framebuffer_holds_what_a_new_one_would() {
    let start = State {
        at: Vec3::ZERO,
        hdr: false,
        spp: 1,
        size: 24,
    };
    let next = [
        // The square leaves the view: its pixels are sky again.
        State {
            at: Vec3::new(50.0, 0.0, 0.0),
            ..start
        },
        // Back, with HDR on, then off.
        State { hdr: true, ..start },
        start,
        // Four samples per pixel, then a larger image, then a smaller one.
        State { spp: 4, ..start },
        State { size: 40, ..start },
        State {
            size: 16,
            hdr: true,
            ..start
        },
    ];
    let (mut reused, square) = app(start);
    // The first frame draws the square: the frames after it start from its pixels.
    let (_, _, first, _) = pixels(&reused);
    assert!(
        first.windows(2).any(|w| w[0] != w[1]),
        "the square is drawn"
    );
    for s in next {
        set(&mut reused, square, s);
        reused.update();
        let (fresh, _) = app(s);
        let (w, h, px, hdr) = pixels(&reused);
        let want = pixels(&fresh);
        assert_eq!((w, h), (want.0, want.1), "{s:?}: size");
        assert_eq!(px.len(), (w * h) as usize, "{s:?}: pixel count");
        assert!(
            px == want.2,
            "{s:?}: the pixels differ from a new framebuffer's"
        );
        assert!(
            hdr == want.3,
            "{s:?}: the HDR pixels differ from a new framebuffer's"
        );
        assert_eq!(
            hdr.is_empty(),
            !s.hdr,
            "{s:?}: HDR kept exactly when asked for"
        );
    }
}
