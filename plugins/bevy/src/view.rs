//! Bevy's cameras and lights in: a `Camera3d` with a perspective `Projection` gets a
//! [`TraceCamera`] of the same vertical field of view (both look down their local -Z with +Y
//! up); a `PointLight` gets a [`TracePointLight`] of the same colour, its luminous power
//! (lumens) turned into the intensity (candela) kinetrace's shading takes.

use bevy_camera::{Camera, Camera3d, Projection};
use bevy_ecs::prelude::*;
use bevy_light::PointLight;
use glam::Vec3;
use kinetrace_engine::{Diagnostics, TraceCamera, TracePointLight};

/// Marks a component the bridge made from one of Bevy's (so that it removes only its own).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct FromBevy;

/// Cameras whose projection or activity may have changed, or that have no trace camera yet.
type CameraChanged = Or<(Changed<Projection>, Changed<Camera>, Without<TraceCamera>)>;

/// What [`sync_cameras`] reads of a camera.
type CameraRow = (
    Entity,
    Option<&'static Projection>,
    Option<&'static Camera>,
    Has<FromBevy>,
);

/// Keeps a [`TraceCamera`] on each active perspective `Camera3d`.
pub(crate) fn sync_cameras(
    mut commands: Commands,
    mut diagnostics: ResMut<Diagnostics>,
    cameras: Query<CameraRow, (With<Camera3d>, CameraChanged)>,
    ours: Query<(), With<FromBevy>>,
    mut removed: RemovedComponents<Camera3d>,
) {
    for e in removed.read().filter(|&e| ours.contains(e)) {
        commands.entity(e).remove::<(TraceCamera, FromBevy)>();
    }
    for (entity, projection, camera, ours) in &cameras {
        let active = camera.is_none_or(|c| c.is_active);
        let yfov = match projection {
            None => Some(bevy_camera::PerspectiveProjection::default().fov),
            Some(Projection::Perspective(p)) => Some(p.fov),
            Some(_) => {
                if !ours {
                    diagnostics.warnings.push(format!(
                        "camera {entity}: only perspective projections are traced"
                    ));
                }
                None
            }
        };
        let mut e = commands.entity(entity);
        match (active, yfov) {
            (true, Some(yfov)) => {
                e.insert((TraceCamera { yfov }, FromBevy));
            }
            _ => {
                e.remove::<TraceCamera>().insert(FromBevy);
            }
        }
    }
}

/// Keeps a [`TracePointLight`] on each `PointLight`.
pub(crate) fn sync_point_lights(
    mut commands: Commands,
    lights: Query<(Entity, &PointLight), Changed<PointLight>>,
    ours: Query<(), With<FromBevy>>,
    mut removed: RemovedComponents<PointLight>,
) {
    for e in removed.read().filter(|&e| ours.contains(e)) {
        commands.entity(e).remove::<(TracePointLight, FromBevy)>();
    }
    for (entity, light) in &lights {
        commands
            .entity(entity)
            .insert((point_light(light), FromBevy));
    }
}

/// kinetrace's point light for Bevy's: the same linear colour, and the intensity in candela
/// of an isotropic source of `light.intensity` lumens (`lm / 4π`).
pub fn point_light(light: &PointLight) -> TracePointLight {
    let c = light.color.to_linear();
    TracePointLight {
        color: Vec3::new(c.red, c.green, c.blue),
        intensity: light.intensity / (4.0 * std::f32::consts::PI),
        range: (light.range.is_finite() && light.range > 0.0).then_some(light.range),
    }
}
