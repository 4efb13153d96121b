//! What the structures' tests share (the `testing` feature, enabled by their
//! dev-dependencies), so that one seed means one set of cases and one check means one
//! standard in every crate: the seeded generator of their non-proptest scenes ([`Rng`]),
//! the seeded proptest runner and strategies ([`runner`], [`arb_triangles`],
//! [`arb_rays_for`], ...), closed meshes ([`uv_sphere`], [`icosphere`]), and the exact
//! reference check of a closest hit ([`check_closest`]).

use glam::Vec3;

mod check;
mod shapes;
mod strategies;

pub use check::{check_closest, close, watertight_t};
pub use shapes::{corners, icosphere, uv_sphere};
pub use strategies::{
    SEED, arb_ray, arb_rays_for, arb_triangle, arb_triangles, coord, point, runner,
};

/// Splitmix64 (Steele, Lea and Flood 2014): the seeded generator of the non-proptest tests.
#[derive(Debug, Clone)]
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in the cube `[-1, 1)^3`.
    pub fn cube(&mut self) -> Vec3 {
        Vec3::new(self.f32(), self.f32(), self.f32()) * 2.0 - Vec3::ONE
    }

    /// Uniform on the unit sphere.
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = self.cube();
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}
