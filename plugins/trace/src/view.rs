//! The camera's primary rays, as `bench/PROTOCOL.md` defines them.

use glam::{Affine3A, Vec3};
use kinetrace_engine::Ray;

/// A pinhole camera at a world position with an orthonormal basis, producing the protocol's
/// ray for each pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Camera position in world space.
    pub origin: Vec3,
    /// Camera right, up and backward (+Z) axes in world space: the world matrix's columns,
    /// normalised.
    pub basis: [Vec3; 3],
    /// `tan(yfov / 2)`.
    pub tan_half_fov: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl View {
    /// The view of a camera whose entity has `world_from_camera`, with vertical field of
    /// view `yfov` (radians), rendering `width x height` pixels.
    pub fn new(world_from_camera: &Affine3A, yfov: f32, width: u32, height: u32) -> Self {
        let m = world_from_camera.matrix3;
        Self {
            origin: world_from_camera.translation.into(),
            basis: [m.x_axis, m.y_axis, m.z_axis].map(|c| Vec3::from(c).normalize_or_zero()),
            tan_half_fov: (0.5 * yfov).tan(),
            width,
            height,
        }
    }

    /// Unit direction of pixel `(x, y)`, `y = 0` the top row:
    /// `normalize(R (u, v, -1))` with `u = (2 (x + 0.5) / W - 1) tan(yfov / 2) W / H` and
    /// `v = (1 - 2 (y + 0.5) / H) tan(yfov / 2)`.
    #[inline]
    pub fn dir(&self, x: u32, y: u32) -> Vec3 {
        self.dir_uv(self.u(x), self.v(y))
    }

    /// The screen coordinate `u` of column `x`.
    #[inline]
    pub fn u(&self, x: u32) -> f32 {
        let aspect = self.width as f32 / self.height as f32;
        (2.0 * (x as f32 + 0.5) / self.width as f32 - 1.0) * self.tan_half_fov * aspect
    }

    /// The screen coordinate `v` of row `y`.
    #[inline]
    pub fn v(&self, y: u32) -> f32 {
        (1.0 - 2.0 * (y as f32 + 0.5) / self.height as f32) * self.tan_half_fov
    }

    /// The unit direction through screen coordinates `(u, v)` ([`View::u`], [`View::v`]):
    /// callers that trace many pixels compute those once per column and row.
    #[inline]
    pub fn dir_uv(&self, u: f32, v: f32) -> Vec3 {
        let [r, up, back] = self.basis;
        let d = r * u + up * v - back;
        d * (1.0 / d.length())
    }

    /// `u` of every column and `v` of every row.
    pub fn tables(&self) -> (Vec<f32>, Vec<f32>) {
        (
            (0..self.width).map(|x| self.u(x)).collect(),
            (0..self.height).map(|y| self.v(y)).collect(),
        )
    }

    /// The primary ray of pixel `(x, y)`: `tnear = 0`, `tfar = +inf`.
    #[inline]
    pub fn ray(&self, x: u32, y: u32) -> Ray {
        Ray::infinite(self.origin, self.dir(x, y))
    }

    /// Pixel count.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_down_minus_z_and_corners_span_the_fov() {
        let view = View::new(&Affine3A::IDENTITY, 90f32.to_radians(), 2, 2);
        let d = view.dir(0, 0);
        // Pixel (0, 0) centre sits at u = -0.5, v = 0.5 for a 90 degree fov.
        let expect = Vec3::new(-0.5, 0.5, -1.0).normalize();
        assert!(d.distance(expect) < 1e-6, "{d}");
        let rotated = View::new(
            &Affine3A::from_rotation_y(core::f32::consts::FRAC_PI_2),
            0.5,
            1,
            1,
        );
        assert!(rotated.dir(0, 0).distance(Vec3::NEG_X) < 1e-6);
    }
}
