//! The bridge in a headless Bevy app (Bevy's `AssetPlugin`, `TransformPlugin`, its mesh and
//! image assets, kinetrace's plugins): what Bevy systems spawn, move, change and despawn is
//! traced in that very frame, each frame checked against brute force over the triangles Bevy's
//! own `Mesh::triangles` gives, placed by the entities' `GlobalTransform`s.

mod common;

use bevy_app::{App, Startup, Update};
use bevy_asset::{Assets, Handle};
use bevy_camera::Camera3d;
use bevy_ecs::prelude::*;
use bevy_image::Image;
use bevy_light::PointLight;
use bevy_mesh::{Mesh, Mesh3d};
use bevy_shape::Cuboid;
use bevy_transform::components::Transform;
use glam::Vec3;
use kinetrace::prelude::*;
use kinetrace_bevy::TracedImage;

const SIZE: u32 = 32;

/// The cube the game moves, and where.
#[derive(Resource)]
struct Cube {
    entity: Entity,
    handle: Handle<Mesh>,
    x: f32,
}

fn game() -> App {
    let settings = RenderSettings {
        width: SIZE,
        height: SIZE,
        tile: 8,
        ..RenderSettings::default()
    };
    common::headless(settings, |app| {
        app.add_systems(Startup, spawn_scene);
        app.add_systems(Update, move_cube);
    })
}

/// A Bevy scene as a game spawns it: camera, light, a floor and a cube.
fn spawn_scene(mut commands: Commands, mut meshes: ResMut<Assets<Mesh>>) {
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(0.3, 1.7, 6.0).looking_at(Vec3::ZERO, Vec3::Y),
    ));
    commands.spawn((
        PointLight {
            intensity: 4.0e5,
            ..PointLight::default()
        },
        Transform::from_xyz(2.0, 5.0, 3.0),
    ));
    let floor = meshes.add(Cuboid::new(8.0, 0.1, 8.0));
    commands.spawn((Mesh3d(floor), Transform::from_xyz(0.01, -0.55, 0.02)));
    let handle = meshes.add(Cuboid::new(1.0, 1.0, 1.0));
    let entity = commands
        .spawn((Mesh3d(handle.clone()), Transform::from_xyz(0.0, 0.0, 0.0)))
        .id();
    commands.insert_resource(Cube {
        entity,
        handle,
        x: 0.0,
    });
}

/// A game system: the cube goes where `Cube::x` says, every frame.
fn move_cube(cube: Option<Res<Cube>>, mut q: Query<&mut Transform>) {
    if let Some(cube) = cube
        && let Ok(mut t) = q.get_mut(cube.entity)
        && t.translation.x != cube.x
    {
        t.translation.x = cube.x;
    }
}

/// This frame against the reference: same entity and distance per pixel, shadows on all but
/// a pixel. Returns the pixels the cube covers.
fn check(app: &mut App, what: &str) -> usize {
    let covered = common::check_frame(app, SIZE, what);
    let cube = app.world().get_resource::<Cube>().map(|c| c.entity);
    cube.and_then(|c| covered.get(&c).copied()).unwrap_or(0)
}

#[test]
fn what_bevy_systems_spawn_move_and_despawn_is_traced_in_that_frame() {
    let mut app = game();
    // Small parts placed off the identity are baked into world space (and refitted when they
    // move); with baking off a move is the top level's alone.
    app.world_mut()
        .resource_mut::<kinetrace::bvh::UpdateSettings>()
        .bake_max_triangles = 0;
    app.update();
    let first = check(&mut app, "spawned");
    assert!(first > 20, "the cube covers {first} pixels");
    assert!(
        app.world()
            .resource::<TraceResult>()
            .occluded
            .iter()
            .any(|&o| o)
    );
    // Moved by the game's system: that frame, and only the top level is rebuilt.
    app.world_mut().resource_mut::<Cube>().x = 1.3;
    app.update();
    let moved = check(&mut app, "moved");
    assert!(moved > 20);
    let stats = app.world().resource::<FrameStats>();
    assert_eq!(
        (stats.object_builds, stats.object_refits, stats.tlas_builds),
        (0, 0, 1),
        "a move rebuilds the top level only"
    );
    // Nothing changed: nothing rebuilt.
    app.update();
    check(&mut app, "still");
    let stats = app.world().resource::<FrameStats>();
    assert_eq!(
        (stats.object_builds, stats.object_refits, stats.tlas_builds),
        (0, 0, 0)
    );
    // Despawned: gone that frame.
    let cube = app.world().resource::<Cube>().entity;
    app.world_mut().despawn(cube);
    app.update();
    assert_eq!(check(&mut app, "despawned"), 0);
}

#[test]
fn a_modified_mesh_asset_rebuilds_its_structure_in_that_frame() {
    let mut app = game();
    app.update();
    let before = check(&mut app, "before");
    let (entity, handle) = {
        let c = app.world().resource::<Cube>();
        (c.entity, c.handle.clone())
    };
    let old = app.world().get::<TraceMesh>(entity).unwrap().clone();
    *app.world_mut()
        .resource_mut::<Assets<Mesh>>()
        .get_mut(&handle)
        .unwrap() = Mesh::from(Cuboid::new(2.0, 1.0, 1.6));
    app.update();
    let after = check(&mut app, "after the asset changed");
    assert!(
        after > before,
        "the bigger cube covers more: {after} vs {before}"
    );
    let new = app.world().get::<TraceMesh>(entity).unwrap();
    assert_ne!(new.key(), old.key(), "a new mesh for the new asset");
    assert!(app.world().resource::<FrameStats>().object_builds >= 1);
}

#[test]
fn entities_sharing_a_mesh_handle_share_one_structure() {
    let mut app = game();
    app.update();
    let handle = app.world().resource::<Cube>().handle.clone();
    let twin = app
        .world_mut()
        .spawn((Mesh3d(handle), Transform::from_xyz(-1.6, 0.2, -0.5)))
        .id();
    app.update();
    check(&mut app, "twin");
    let cube = app.world().resource::<Cube>().entity;
    let world = app.world();
    let (a, b) = (
        world.get::<TraceMesh>(cube).unwrap(),
        world.get::<TraceMesh>(twin).unwrap(),
    );
    assert_eq!(a.key(), b.key(), "one converted mesh per asset");
    let (ba, bb) = (
        world.get::<kinetrace::bvh::Blas>(cube).unwrap(),
        world.get::<kinetrace::bvh::Blas>(twin).unwrap(),
    );
    assert!(std::sync::Arc::ptr_eq(&ba.0, &bb.0), "one BVH for both");
    assert_eq!(
        world.resource::<FrameStats>().object_builds,
        0,
        "nothing built for the twin"
    );
}

#[test]
fn the_traced_frame_is_an_image_asset() {
    let mut app = game();
    app.update();
    let world = app.world();
    let handle = world.resource::<TracedImage>().0.clone();
    let image = world.resource::<Assets<Image>>().get(&handle).unwrap();
    let fb = world.resource::<Framebuffer>();
    assert_eq!((image.width(), image.height()), (SIZE, SIZE));
    assert_eq!(image.data.as_deref(), Some(fb.pixels.as_flattened()));
    assert!(fb.pixels.iter().any(|p| p[..3] != [0, 0, 0]));
}

#[test]
fn the_light_and_camera_come_from_bevy() {
    let mut app = game();
    app.update();
    let world = app.world_mut();
    let light = world.query::<&TraceLight>().single(world).unwrap();
    assert_eq!(light.kind, LightKind::Point);
    assert!((light.intensity - 4.0e5 / (4.0 * std::f32::consts::PI)).abs() < 1.0);
    let cam = world.query::<&TraceCamera>().single(world).unwrap();
    assert_eq!(cam.yfov, bevy_camera::PerspectiveProjection::default().fov);
    // A narrower lens that very frame; an inactive camera traces nothing.
    let camera = world
        .query_filtered::<Entity, With<Camera3d>>()
        .single(world)
        .unwrap();
    let narrow = bevy_camera::PerspectiveProjection {
        fov: 0.3,
        ..Default::default()
    };
    world
        .entity_mut(camera)
        .insert(bevy_camera::Projection::Perspective(narrow));
    app.update();
    assert_eq!(app.world().get::<TraceCamera>(camera).unwrap().yfov, 0.3);
    app.world_mut()
        .get_mut::<bevy_camera::Camera>(camera)
        .unwrap()
        .is_active = false;
    app.update();
    assert!(app.world().get::<TraceCamera>(camera).is_none());
    let r = app.world().resource::<TraceResult>();
    assert!(r.primary.iter().all(Option::is_none), "no camera, no hits");
}

/// Bevy's spot and directional lights become kinetrace's of the same kind, colour, cone and
/// units (lumens / 4π; lux), traced and shaded that frame; the camera's `Exposure` (Bevy's
/// default without one) is the traced camera's.
#[test]
fn spot_and_directional_lights_and_the_exposure_come_from_bevy() {
    use bevy_camera::Exposure;
    use bevy_light::{DirectionalLight, SpotLight};
    let mut app = game();
    app.update();
    let world = app.world_mut();
    let camera_exposure = |world: &mut World| {
        let cam = world.query::<&TraceCamera>().single(world).unwrap();
        cam.exposure
    };
    let bevy = Exposure::default().exposure() / std::f32::consts::PI;
    assert!((camera_exposure(world) - bevy).abs() <= 1e-6 * bevy);
    let traced = world.resource::<TraceResult>().exposure;
    assert_eq!(
        traced,
        camera_exposure(world),
        "the frame was shaded with it"
    );
    let spot = world
        .spawn((
            SpotLight {
                intensity: 8.0e5,
                inner_angle: 0.2,
                outer_angle: 0.45,
                ..SpotLight::default()
            },
            Transform::from_xyz(-1.0, 4.0, 1.0).looking_at(Vec3::ZERO, Vec3::Z),
        ))
        .id();
    let sun = world
        .spawn((
            DirectionalLight {
                illuminance: 2.0e3,
                ..DirectionalLight::default()
            },
            Transform::default().looking_to(Vec3::new(0.4, -1.0, -0.3), Vec3::Y),
        ))
        .id();
    let camera = world
        .query_filtered::<Entity, With<Camera3d>>()
        .single(world)
        .unwrap();
    world.entity_mut(camera).insert(Exposure { ev100: 11.0 });
    app.update();
    let world = app.world();
    let l = world.get::<TraceLight>(spot).unwrap();
    let candela = 8.0e5 / (4.0 * std::f32::consts::PI);
    assert_eq!(
        l.kind,
        LightKind::Spot {
            inner_cone: 0.2,
            outer_cone: 0.45
        }
    );
    assert!((l.intensity - candela).abs() < 1e-2 * candela);
    let s = world.get::<TraceLight>(sun).unwrap();
    assert_eq!((s.kind, s.intensity), (LightKind::Directional, 2.0e3));
    let r = world.resource::<TraceResult>();
    assert_eq!(r.lights.len(), 3, "the point light, the spot and the sun");
    let exposure = Exposure { ev100: 11.0 }.exposure() / std::f32::consts::PI;
    assert_eq!(r.exposure, exposure, "a new Exposure that frame");
    // The Exposure taken away: Bevy's default again, that frame.
    let camera = app
        .world_mut()
        .query_filtered::<Entity, With<Camera3d>>()
        .single(app.world())
        .unwrap();
    app.world_mut().entity_mut(camera).remove::<Exposure>();
    app.update();
    let default = Exposure::default().exposure() / std::f32::consts::PI;
    assert_eq!(app.world().resource::<TraceResult>().exposure, default);
    // Removed from Bevy: gone from the trace that frame.
    app.world_mut().entity_mut(spot).remove::<SpotLight>();
    app.update();
    assert!(app.world().get::<TraceLight>(spot).is_none());
    assert_eq!(app.world().resource::<TraceResult>().lights.len(), 2);
}
