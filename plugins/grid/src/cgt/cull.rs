//! SIMD frustum culling: the planes bounding each 16-ray chunk of a packet in grid space,
//! and a triangle tested against the planes of all sixteen chunks at once (one lane per
//! chunk), so a triangle outside a chunk's rays is never tested against them.
//!
//! With the march axis `K` and march coordinate `s = sign * (K - K0) >= 0` along every ray
//! segment, a ray's other coordinates are `U = a + b s` and `V = a' + b' s`. A chunk's rays
//! all lie in `U >= min a + s min b` and the three other such half-spaces (planes in `(U, s)`
//! and `(V, s)`); a triangle with its three corners outside one of them misses every ray of
//! the chunk. The bounds are rounded outwards, so culling never drops a hit.

use super::{CHUNKS, LANES};

/// Per chunk (lane `c`): `[a_min_u, b_min_u, a_max_u, b_max_u, a_min_v, b_min_v, a_max_v,
/// b_max_v, s_min, s_max]`, the last two the march range of the chunk's segments (a
/// triangle wholly before or after it misses them: shadow rays from scattered points);
/// a chunk without rays has bounds that exclude everything.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub(crate) struct ChunkPlanes(pub [[f32; CHUNKS]; 10]);

const _: () = assert!(CHUNKS == LANES, "one cull lane per chunk");

impl ChunkPlanes {
    /// Planes that cull every triangle.
    pub fn empty() -> Self {
        let lo = [f32::INFINITY; CHUNKS];
        let hi = [f32::NEG_INFINITY; CHUNKS];
        let z = [0.0; CHUNKS];
        Self([lo, z, hi, z, lo, z, hi, z, lo, hi])
    }

    /// Widens chunk `c`'s bounds by a ray with `U = au + bu s`, `V = av + bv s`, over
    /// `s` in `seg`.
    #[inline(always)]
    pub fn add_ray(&mut self, c: usize, [au, bu, av, bv]: [f64; 4], seg: [f64; 2], pad: f64) {
        let down = |x: f64| (x - pad - 1e-6 * x.abs()) as f32;
        let up = |x: f64| (x + pad + 1e-6 * x.abs()) as f32;
        let slope_down = |x: f64| (x - 1e-6 * (1.0 + x.abs())) as f32;
        let slope_up = |x: f64| (x + 1e-6 * (1.0 + x.abs())) as f32;
        let p = &mut self.0;
        let fresh = p[0][c] == f32::INFINITY;
        let min = |old: f32, new: f32| if fresh || new < old { new } else { old };
        let max = |old: f32, new: f32| if fresh || new > old { new } else { old };
        // The slopes are widened with the offsets: a plane is (a, b) together, so a chunk's
        // bound is (min a, min b), valid for s >= 0.
        p[0][c] = min(p[0][c], down(au));
        p[1][c] = min(p[1][c], slope_down(bu));
        p[2][c] = max(p[2][c], up(au));
        p[3][c] = max(p[3][c], slope_up(bu));
        p[4][c] = min(p[4][c], down(av));
        p[5][c] = min(p[5][c], slope_down(bv));
        p[6][c] = max(p[6][c], up(av));
        p[7][c] = max(p[7][c], slope_up(bv));
        p[8][c] = min(p[8][c], down(seg[0]));
        p[9][c] = max(p[9][c], up(seg[1]));
    }

    /// The chunks whose planes the triangle with corners `(U, V, s)` may cross, one bit per
    /// chunk.
    #[inline(always)]
    pub fn overlap(&self, corners: &[[f32; 3]; 3]) -> u16 {
        let p = &self.0;
        let mut keep = [false; LANES];
        for c in 0..LANES {
            let below_u = |q: usize| corners[q][0] < p[0][c] + p[1][c] * corners[q][2];
            let above_u = |q: usize| corners[q][0] > p[2][c] + p[3][c] * corners[q][2];
            let below_v = |q: usize| corners[q][1] < p[4][c] + p[5][c] * corners[q][2];
            let above_v = |q: usize| corners[q][1] > p[6][c] + p[7][c] * corners[q][2];
            let before = |q: usize| corners[q][2] < p[8][c];
            let after = |q: usize| corners[q][2] > p[9][c];
            let out = (below_u(0) & below_u(1) & below_u(2))
                | (before(0) & before(1) & before(2))
                | (after(0) & after(1) & after(2))
                | (above_u(0) & above_u(1) & above_u(2))
                | (below_v(0) & below_v(1) & below_v(2))
                | (above_v(0) & above_v(1) & above_v(2));
            keep[c] = !out;
        }
        super::kernel::bits(&keep)
    }
}
