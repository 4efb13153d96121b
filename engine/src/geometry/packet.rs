//! Coherent rays in SoA form: what the trace stage hands a structure for a screen tile.

use glam::Vec3;

use super::Ray;

/// Most rays in one [`RayPacket`] (a 16 x 16 tile).
pub const PACKET_RAYS: usize = 256;

/// Up to [`PACKET_RAYS`] rays stored by component (origin x of every ray, then origin y, ...),
/// so that a structure loads them into SIMD registers with plain vector loads and the trace
/// stage writes them from its vectorised ray-making loops without going through [`Ray`].
///
/// A packet carries no frustum: each structure bounds the rays in the space it walks (the
/// two-level BVH in every instance's object space, a grid in its own canonical space).
#[derive(Clone, Debug)]
#[repr(C, align(64))]
pub struct RayPacket {
    /// Origins by axis; rays `0..len` are in use.
    pub origin: [[f32; PACKET_RAYS]; 3],
    /// Directions by axis (not necessarily normalised, as [`Ray::dir`]).
    pub dir: [[f32; PACKET_RAYS]; 3],
    /// Smallest accepted `t` of each ray.
    pub tnear: [f32; PACKET_RAYS],
    /// Largest accepted `t` of each ray.
    pub tfar: [f32; PACKET_RAYS],
    len: usize,
}

impl RayPacket {
    /// An empty packet on the heap (it is about 8 KB).
    pub fn boxed() -> Box<Self> {
        let z = [0.0f32; PACKET_RAYS];
        Box::new(Self {
            origin: [z; 3],
            dir: [z; 3],
            tnear: z,
            tfar: z,
            len: 0,
        })
    }

    /// A packet holding `rays` (at most [`PACKET_RAYS`]).
    ///
    /// # Panics
    ///
    /// If there are more than [`PACKET_RAYS`] rays.
    pub fn from_rays(rays: &[Ray]) -> Box<Self> {
        let mut p = Self::boxed();
        for r in rays {
            p.push(r);
        }
        p
    }

    /// Rays in use.
    #[inline]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no ray is in use.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether no more rays fit.
    #[inline]
    pub fn is_full(&self) -> bool {
        self.len == PACKET_RAYS
    }

    /// Drops every ray.
    #[inline]
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Appends `ray`.
    ///
    /// # Panics
    ///
    /// If the packet is full.
    #[inline]
    pub fn push(&mut self, ray: &Ray) {
        self.push_parts(ray.origin.into(), ray.dir.into(), ray.tnear, ray.tfar);
    }

    /// Appends the ray `origin + t dir`, `t` in `[tnear, tfar]`.
    ///
    /// # Panics
    ///
    /// If the packet is full.
    #[inline]
    pub fn push_parts(&mut self, origin: [f32; 3], dir: [f32; 3], tnear: f32, tfar: f32) {
        let i = self.len;
        assert!(
            i < PACKET_RAYS,
            "a ray packet holds at most {PACKET_RAYS} rays"
        );
        for a in 0..3 {
            self.origin[a][i] = origin[a];
            self.dir[a][i] = dir[a];
        }
        self.tnear[i] = tnear;
        self.tfar[i] = tfar;
        self.len = i + 1;
    }

    /// Sets the number of rays in use to `len`, for callers that wrote the arrays directly.
    ///
    /// # Panics
    ///
    /// If `len` exceeds [`PACKET_RAYS`].
    #[inline]
    pub fn set_len(&mut self, len: usize) {
        assert!(
            len <= PACKET_RAYS,
            "a ray packet holds at most {PACKET_RAYS} rays"
        );
        self.len = len;
    }

    /// Ray `i`.
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        let v = |c: &[[f32; PACKET_RAYS]; 3]| Vec3::new(c[0][i], c[1][i], c[2][i]);
        Ray::new(v(&self.origin), v(&self.dir), self.tnear[i], self.tfar[i])
    }

    /// The rays in use, appended to `out` (cleared first).
    pub fn rays_into(&self, out: &mut Vec<Ray>) {
        out.clear();
        out.extend((0..self.len).map(|i| self.ray(i)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_round_trip_through_the_packet() {
        let rays: Vec<Ray> = (0..37)
            .map(|i| {
                let f = i as f32;
                Ray::new(
                    Vec3::new(f, -f, 0.5 * f),
                    Vec3::new(1.0, f, -2.0),
                    0.1 * f,
                    10.0 + f,
                )
            })
            .collect();
        let p = RayPacket::from_rays(&rays);
        assert_eq!(p.len(), rays.len());
        let mut back = Vec::new();
        p.rays_into(&mut back);
        assert_eq!(back, rays);
    }

    #[test]
    #[should_panic(expected = "at most 256 rays")]
    fn a_full_packet_refuses_one_more_ray() {
        let mut p = RayPacket::boxed();
        let r = Ray::infinite(Vec3::ZERO, Vec3::X);
        for _ in 0..=PACKET_RAYS {
            p.push(&r);
        }
    }
}
