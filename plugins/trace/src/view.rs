//! The camera's primary rays, as `bench/PROTOCOL.md` defines them.

use glam::{Affine3A, Vec3, Vec4};
use kinetrace_engine::{Ray, RayPacket};

/// Columns [`View::row_dirs`] computes at once.
pub const ROW_LANES: usize = 8;
const _: () = assert!(
    ROW_LANES.is_multiple_of(4),
    "rows are made four lanes at a time"
);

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

    /// The unit directions of up to `ROW_LANES` columns of a row (`us` their [`View::u`],
    /// `v` the row's [`View::v`]), by axis: [`View::dir`]'s exact arithmetic, lane by lane, in
    /// a loop that vectorises (the square root and the division were most of the scalar cost
    /// of making rays).
    #[inline(always)]
    pub fn row_dirs(&self, us: &[f32], v: f32) -> [[f32; ROW_LANES]; 3] {
        let mut u = [0.0f32; ROW_LANES];
        u[..us.len()].copy_from_slice(us);
        let mut d = [[0.0f32; ROW_LANES]; 3];
        for h in (0..ROW_LANES).step_by(4) {
            let [x, y, z] = self.dirs4(Vec4::from_slice(&u[h..]), v);
            x.write_to_slice(&mut d[0][h..]);
            y.write_to_slice(&mut d[1][h..]);
            z.write_to_slice(&mut d[2][h..]);
        }
        d
    }

    /// The unit directions of four columns (`u` their [`View::u`]) of row `v`, by axis:
    /// [`View::dir`]'s exact arithmetic in explicit SSE / NEON vectors (glam's `Vec4`; loops
    /// over the lanes stayed scalar in the AVX copies).
    #[inline(always)]
    pub fn dirs4(&self, u: Vec4, v: f32) -> [Vec4; 3] {
        let [r, up, back] = self.basis;
        // `r * u + up * v - back`, component by component as glam's `Vec3` does.
        let x = Vec4::splat(r.x) * u + Vec4::splat(up.x * v) - Vec4::splat(back.x);
        let y = Vec4::splat(r.y) * u + Vec4::splat(up.y * v) - Vec4::splat(back.y);
        let z = Vec4::splat(r.z) * u + Vec4::splat(up.z * v) - Vec4::splat(back.z);
        let inv = Vec4::ONE / (x * x + y * y + z * z).sqrt();
        [x * inv, y * inv, z * inv]
    }

    /// The primary rays of columns `us` of row `v`, pushed onto `out`.
    #[inline]
    pub fn push_row_rays(&self, us: &[f32], v: f32, out: &mut Vec<Ray>) {
        for us in us.chunks(ROW_LANES) {
            let d = self.row_dirs(us, v);
            out.extend(
                (0..us.len())
                    .map(|l| Ray::infinite(self.origin, Vec3::new(d[0][l], d[1][l], d[2][l]))),
            );
        }
    }

    /// The primary rays of columns `us` of row `v`, appended to `out` in SoA form (the same
    /// rays as [`View::push_row_rays`]).
    ///
    /// # Panics
    ///
    /// If they do not fit in `out`.
    #[inline(always)]
    pub fn push_row_packet(&self, us: &[f32], v: f32, out: &mut RayPacket) {
        let start = out.len();
        let end = start + us.len();
        assert!(
            end <= kinetrace_engine::PACKET_RAYS,
            "the row fits the packet"
        );
        let o = self.origin.to_array();
        for (c, us) in us.chunks(4).enumerate() {
            let at = start + 4 * c;
            if let Ok(u) = <[f32; 4]>::try_from(us) {
                // Straight from the vectors into the packet (a round trip through an array
                // of eight lanes stalled store forwarding).
                let d = self.dirs4(Vec4::from_array(u), v);
                for a in 0..3 {
                    d[a].write_to_slice(&mut out.dir[a][at..at + 4]);
                    out.origin[a][at..at + 4].copy_from_slice(&[o[a]; 4]);
                }
                out.tnear[at..at + 4].copy_from_slice(&[0.0; 4]);
                out.tfar[at..at + 4].copy_from_slice(&[f32::INFINITY; 4]);
            } else {
                // The row's last columns, fewer than four.
                let d = self.row_dirs(us, v);
                for (l, i) in (at..at + us.len()).enumerate() {
                    for a in 0..3 {
                        out.dir[a][i] = d[a][l];
                        out.origin[a][i] = o[a];
                    }
                    out.tnear[i] = 0.0;
                    out.tfar[i] = f32::INFINITY;
                }
            }
        }
        out.set_len(end);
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
    fn row_rays_equal_pixel_rays_bit_for_bit() {
        let cam = Affine3A::from_rotation_translation(
            glam::Quat::from_euler(glam::EulerRot::YXZ, 0.7, -0.3, 0.1),
            Vec3::new(1.0, 2.0, 3.0),
        );
        let view = View::new(&cam, 0.8, 37, 23);
        let (us, vs) = view.tables();
        for y in 0..view.height {
            for x0 in (0..view.width).step_by(ROW_LANES) {
                let x1 = (x0 + ROW_LANES as u32).min(view.width);
                let mut rays = Vec::new();
                view.push_row_rays(&us[x0 as usize..x1 as usize], vs[y as usize], &mut rays);
                let mut packet = RayPacket::boxed();
                view.push_row_packet(&us[x0 as usize..x1 as usize], vs[y as usize], &mut packet);
                assert_eq!(packet.len(), rays.len());
                for (i, r) in rays.iter().enumerate() {
                    assert_eq!(packet.ray(i), *r);
                }
                for (x, r) in (x0..x1).zip(&rays) {
                    let want = view.ray(x, y);
                    assert_eq!(r.origin, want.origin);
                    assert_eq!(
                        r.dir.to_array().map(f32::to_bits),
                        want.dir.to_array().map(f32::to_bits)
                    );
                }
            }
        }
    }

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
