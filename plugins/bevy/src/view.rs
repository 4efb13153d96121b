//! Bevy's cameras and lights in: a `Camera3d` with a perspective `Projection` gets a
//! [`TraceCamera`] of the same vertical field of view (both look down their local -Z with +Y
//! up) and the exposure of its `Exposure` (Bevy's default without one); a `PointLight`, `SpotLight` or
//! `DirectionalLight` gets a [`TraceLight`] of the same colour, range and cone, its luminous
//! power (lumens) turned into the intensity (candela) kinetrace's shading takes, a
//! directional light's illuminance (lux) kept. (kinetrace windows a range as
//! `KHR_lights_punctual` recommends, `1 - (d/r)^4`; Bevy squares that window.)

use bevy_camera::{Camera, Camera3d, Exposure, Projection};
use bevy_ecs::prelude::*;
use bevy_light::{DirectionalLight, PointLight, SpotLight};
use glam::Vec3;
use kinetrace_engine::{Diagnostics, TraceCamera, TraceLight};

/// Marks a component the bridge made from one of Bevy's (so that it removes only its own).
#[derive(Component, Debug, Clone, Copy, Default)]
pub struct FromBevy;

/// Cameras whose projection or activity may have changed, or that have no trace camera yet.
type CameraChanged = Or<(
    Changed<Projection>,
    Changed<Camera>,
    Changed<Exposure>,
    Without<TraceCamera>,
)>;

/// What [`sync_cameras`] reads of a camera.
type CameraRow = (
    Entity,
    Option<&'static Projection>,
    Option<&'static Camera>,
    Option<&'static Exposure>,
    Has<FromBevy>,
);

/// Keeps a [`TraceCamera`] on each active perspective `Camera3d`.
pub(crate) fn sync_cameras(
    mut commands: Commands,
    mut diagnostics: ResMut<Diagnostics>,
    cameras: Query<CameraRow, (With<Camera3d>, CameraChanged)>,
    ours: Query<(), With<FromBevy>>,
    mut removed: (RemovedComponents<Camera3d>, RemovedComponents<Exposure>),
    mut traced: Query<&mut TraceCamera, (With<Camera3d>, With<FromBevy>)>,
) {
    for e in removed.0.read().filter(|&e| ours.contains(e)) {
        commands.entity(e).remove::<(TraceCamera, FromBevy)>();
    }
    // A camera that lost its `Exposure` is exposed as Bevy exposes it then: by default.
    for e in removed.1.read() {
        if let Ok(mut camera) = traced.get_mut(e) {
            camera.exposure = exposure(None);
        }
    }
    for (entity, projection, camera, bevy_exposure, ours) in &cameras {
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
                let exposure = exposure(bevy_exposure);
                e.insert((TraceCamera { yfov, exposure }, FromBevy));
            }
            _ => {
                e.remove::<TraceCamera>().insert(FromBevy);
            }
        }
    }
}

/// Bevy's lights the bridge reads (each entity holds one).
type BevyLight = (
    Entity,
    Option<&'static PointLight>,
    Option<&'static SpotLight>,
    Option<&'static DirectionalLight>,
);

/// Bevy lights new or changed.
type LightChanged = Or<(
    Changed<PointLight>,
    Changed<SpotLight>,
    Changed<DirectionalLight>,
)>;

/// Keeps a [`TraceLight`] on each `PointLight`, `SpotLight` and `DirectionalLight`.
pub(crate) fn sync_lights(
    mut commands: Commands,
    lights: Query<BevyLight, LightChanged>,
    ours: Query<(), With<FromBevy>>,
    mut removed: (
        RemovedComponents<PointLight>,
        RemovedComponents<SpotLight>,
        RemovedComponents<DirectionalLight>,
    ),
) {
    let gone: Vec<Entity> = removed
        .0
        .read()
        .chain(removed.1.read())
        .chain(removed.2.read())
        .collect();
    for e in gone.into_iter().filter(|&e| ours.contains(e)) {
        commands.entity(e).remove::<(TraceLight, FromBevy)>();
    }
    for (entity, point, spot, sun) in &lights {
        let light = match (point, spot, sun) {
            (Some(p), _, _) => point_light(p),
            (_, Some(s), _) => spot_light(s),
            (_, _, Some(d)) => directional_light(d),
            _ => continue,
        };
        commands.entity(entity).insert((light, FromBevy));
    }
}

/// The linear RGB of a Bevy colour.
fn rgb(color: bevy_color::Color) -> Vec3 {
    let c = color.to_linear();
    Vec3::new(c.red, c.green, c.blue)
}

/// A range kinetrace can use: finite and positive.
fn range(r: f32) -> Option<f32> {
    (r.is_finite() && r > 0.0).then_some(r)
}

/// kinetrace's point light for Bevy's: the same linear colour and range, and the intensity
/// in candela of an isotropic source of `light.intensity` lumens (`lm / 4π`, as Bevy converts).
pub fn point_light(light: &PointLight) -> TraceLight {
    TraceLight {
        color: rgb(light.color),
        range: range(light.range),
        ..TraceLight::point(light.intensity / (4.0 * std::f32::consts::PI))
    }
}

/// kinetrace's spot light for Bevy's: as [`point_light`] (Bevy gives spots the candela of a
/// point light of the same lumens), with its inner and outer cone angles.
pub fn spot_light(light: &SpotLight) -> TraceLight {
    TraceLight {
        color: rgb(light.color),
        range: range(light.range),
        ..TraceLight::spot(
            light.intensity / (4.0 * std::f32::consts::PI),
            light.inner_angle,
            light.outer_angle,
        )
    }
}

/// kinetrace's directional light for Bevy's: the same colour and illuminance (lux).
pub fn directional_light(light: &DirectionalLight) -> TraceLight {
    TraceLight {
        color: rgb(light.color),
        ..TraceLight::directional(light.illuminance)
    }
}

/// kinetrace's exposure for a Bevy camera's: Bevy's `2^-ev100 / 1.2`, over π for Bevy's
/// Lambertian `albedo / π` (kinetrace's shading leaves the π out).
pub fn exposure(exposure: Option<&Exposure>) -> f32 {
    exposure.copied().unwrap_or_default().exposure() / std::f32::consts::PI
}
