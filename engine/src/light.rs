//! The scene's lights (`KHR_lights_punctual`: point, spot, directional) and the irradiance
//! each gives a point, as the shading and the shadow rays take them.

use bevy_ecs::prelude::*;
use glam::{Affine3A, Vec3};

/// A light of the scene (`KHR_lights_punctual`): at its entity's world position, shining
/// along its entity's local -Z (spot and directional lights).
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct TraceLight {
    /// Point, spot or directional.
    pub kind: LightKind,
    /// Linear RGB colour.
    pub color: Vec3,
    /// Candela for point and spot lights, lux for directional ones.
    pub intensity: f32,
    /// Distance beyond which a point or spot light has no effect, if any.
    pub range: Option<f32>,
}

/// What kind of light a [`TraceLight`] is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LightKind {
    /// Light from a point in every direction.
    Point,
    /// Light from a point within a cone about the light's -Z: full inside `inner_cone`, none
    /// outside `outer_cone` (radians from the axis), a smooth falloff between.
    Spot {
        /// Half angle of the fully lit cone.
        inner_cone: f32,
        /// Half angle beyond which nothing is lit.
        outer_cone: f32,
    },
    /// Parallel light along the light's -Z, as from the sun.
    Directional,
}

impl TraceLight {
    /// A white point light of `candela`.
    pub fn point(candela: f32) -> Self {
        Self {
            kind: LightKind::Point,
            color: Vec3::ONE,
            intensity: candela,
            range: None,
        }
    }

    /// A white spot light of `candela` with the given cone half angles (radians).
    pub fn spot(candela: f32, inner_cone: f32, outer_cone: f32) -> Self {
        Self {
            kind: LightKind::Spot {
                inner_cone,
                outer_cone,
            },
            ..Self::point(candela)
        }
    }

    /// A white directional light of `lux`.
    pub fn directional(lux: f32) -> Self {
        Self {
            kind: LightKind::Directional,
            ..Self::point(lux)
        }
    }

    /// This light placed by its entity's world transform, for this frame.
    pub fn placed(&self, world: &Affine3A) -> PlacedLight {
        PlacedLight {
            light: *self,
            position: world.translation.into(),
            direction: world.transform_vector3(-Vec3::Z).normalize_or(-Vec3::Z),
        }
    }
}

impl Default for TraceLight {
    fn default() -> Self {
        Self::point(1.0)
    }
}

/// A light where it is this frame (see [`TraceLight::placed`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedLight {
    /// The light.
    pub light: TraceLight,
    /// World position (unused by a directional light).
    pub position: Vec3,
    /// World unit direction it shines along (spot and directional lights).
    pub direction: Vec3,
}

impl PlacedLight {
    /// The unit direction from `p` toward the light, and the light's coloured irradiance at `p`
    /// on a surface facing it (before the cosine and the shadow): `intensity / d²` for point
    /// and spot lights, windowed by the range and, for spots, by the cone as the
    /// `KHR_lights_punctual` specification recommends; `intensity` for a directional light.
    #[inline]
    pub fn toward(&self, p: Vec3) -> (Vec3, Vec3) {
        let l = &self.light;
        if l.kind == LightKind::Directional {
            return (-self.direction, l.color * l.intensity);
        }
        let v = self.position - p;
        let d2 = v.length_squared().max(f32::MIN_POSITIVE);
        let to = v / d2.sqrt();
        let mut e = l.intensity / d2;
        if let Some(range) = l.range.filter(|&r| r > 0.0) {
            let q = d2 / (range * range);
            e *= (1.0 - q * q).clamp(0.0, 1.0);
        }
        if let LightKind::Spot {
            inner_cone,
            outer_cone,
        } = l.kind
        {
            let (cos_outer, cos_inner) = (outer_cone.cos(), inner_cone.cos());
            let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
            let a = ((self.direction.dot(-to) - cos_outer) * scale).clamp(0.0, 1.0);
            e *= a * a;
        }
        (to, l.color * e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(light: TraceLight, position: Vec3, direction: Vec3) -> PlacedLight {
        PlacedLight {
            light,
            position,
            direction,
        }
    }

    #[test]
    fn a_point_light_falls_off_with_the_square_of_the_distance() {
        let l = at(
            TraceLight::point(8.0),
            Vec3::new(0.0, 4.0, 0.0),
            Vec3::NEG_Z,
        );
        let (to, e) = l.toward(Vec3::new(0.0, 2.0, 0.0));
        assert_eq!((to, e), (Vec3::Y, Vec3::splat(2.0)));
        let (_, e) = l.toward(Vec3::ZERO);
        assert_eq!(e, Vec3::splat(0.5));
    }

    #[test]
    fn the_range_windows_the_light_to_nothing_at_its_end() {
        let mut light = TraceLight::point(16.0);
        light.range = Some(4.0);
        let l = at(light, Vec3::ZERO, Vec3::NEG_Z);
        // d = 2: 16 / 4 * (1 - (2/4)^4).
        let (_, e) = l.toward(Vec3::new(2.0, 0.0, 0.0));
        assert!((e.x - 4.0 * (1.0 - 0.0625)).abs() < 1e-6, "{e}");
        assert_eq!(l.toward(Vec3::new(0.0, 4.0, 0.0)).1, Vec3::ZERO);
        assert_eq!(l.toward(Vec3::new(0.0, 0.0, 5.0)).1, Vec3::ZERO);
    }

    #[test]
    fn a_spot_light_is_full_inside_its_inner_cone_and_dark_outside_its_outer() {
        let mut light = TraceLight::spot(1.0, 0.2, 0.5);
        light.color = Vec3::new(1.0, 0.5, 0.0);
        let l = at(light, Vec3::ZERO, Vec3::NEG_Z);
        let point_at = |angle: f32| Vec3::new(angle.sin(), 0.0, -angle.cos());
        assert_eq!(
            l.toward(point_at(0.1)).1,
            light.color,
            "inside the inner cone"
        );
        assert_eq!(
            l.toward(point_at(0.6)).1,
            Vec3::ZERO,
            "outside the outer cone"
        );
        assert_eq!(l.toward(Vec3::Z).1, Vec3::ZERO, "behind");
        // Between: the squared linear ramp of the cosines.
        let a: f32 = 0.35;
        let t = (a.cos() - 0.5f32.cos()) / (0.2f32.cos() - 0.5f32.cos());
        let (_, e) = l.toward(point_at(a));
        assert!(
            (e.x - t * t).abs() < 1e-5 && (e.y - 0.5 * t * t).abs() < 1e-5,
            "{e}"
        );
    }

    #[test]
    fn a_directional_light_is_the_same_everywhere_along_its_entitys_minus_z() {
        let world = Affine3A::from_rotation_x(-std::f32::consts::FRAC_PI_2);
        let l = TraceLight::directional(3.0).placed(&world);
        assert!(
            l.direction.abs_diff_eq(Vec3::NEG_Y, 1e-6),
            "{}",
            l.direction
        );
        for p in [Vec3::ZERO, Vec3::splat(1e4)] {
            let (to, e) = l.toward(p);
            assert!(to.abs_diff_eq(Vec3::Y, 1e-6));
            assert_eq!(e, Vec3::splat(3.0));
        }
    }
}
