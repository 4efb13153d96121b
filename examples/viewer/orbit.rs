//! The viewer's orbit camera: yaw and pitch around a target at a distance, moved by dragging
//! and scrolling.

use bevy_transform::components::Transform;
use glam::{Affine3A, Vec3};

/// A camera turning around `target`.
#[derive(Clone, Copy, Debug)]
pub struct Orbit {
    /// The point looked at.
    pub target: Vec3,
    /// Distance from the target.
    pub distance: f32,
    /// Turn about +Y, radians.
    pub yaw: f32,
    /// Elevation above the target's horizontal plane, radians.
    pub pitch: f32,
}

impl Orbit {
    /// The orbit that puts the camera where `world_from_camera` has it, looking at `target`.
    pub fn from_camera(world_from_camera: &Affine3A, target: Vec3) -> Self {
        let eye = Vec3::from(world_from_camera.translation);
        let offset = eye - target;
        let distance = offset.length().max(1e-3);
        Self {
            target,
            distance,
            yaw: offset.x.atan2(offset.z),
            pitch: (offset.y / distance).clamp(-1.0, 1.0).asin(),
        }
    }

    /// Turns by a drag of `(dx, dy)` pixels on a window `height` pixels high.
    pub fn drag(&mut self, dx: f32, dy: f32, height: f32) {
        let per_pixel = std::f32::consts::PI / height.max(1.0);
        self.yaw -= dx * per_pixel;
        let limit = 0.5 * std::f32::consts::PI - 1e-3;
        self.pitch = (self.pitch + dy * per_pixel).clamp(-limit, limit);
    }

    /// Moves closer (positive `steps`) or farther, a tenth of the distance a step.
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * 0.9f32.powf(steps)).max(1e-3);
    }

    /// The camera's local transform (it has no parent).
    pub fn transform(&self) -> Transform {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let eye = self.target + self.distance * Vec3::new(sy * cp, sp, cy * cp);
        Transform::from_translation(eye).looking_at(self.target, Vec3::Y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_orbit_from_a_camera_puts_it_back_where_it_was() {
        let eye = Vec3::new(1.0, 2.0, 3.0);
        let target = Vec3::new(0.5, 0.0, -1.0);
        let t = Transform::from_translation(eye).looking_at(target, Vec3::Y);
        let orbit = Orbit::from_camera(&t.compute_affine(), target);
        let back = orbit.transform();
        assert!(back.translation.distance(eye) < 1e-4);
        assert!(back.rotation.dot(t.rotation).abs() > 1.0 - 1e-5);
    }
}
