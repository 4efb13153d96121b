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

    /// The planes of every chunk from its rays' line bounds in f64 (`l`, as the rows of
    /// this struct, with `+inf` minima for a chunk without rays) and march range
    /// `[s_in, s_out]`, rounded outwards by `pad` and a relative margin (the rounding to
    /// f32 is monotone, so this equals widening by each ray in turn).
    pub fn from_lines(
        l: &[[f64; CHUNKS]; 8],
        s_in: &[f64; CHUNKS],
        s_out: &[f64; CHUNKS],
        pad: f64,
    ) -> Self {
        let down = |x: f64| (x - pad - 1e-6 * x.abs()) as f32;
        let up = |x: f64| (x + pad + 1e-6 * x.abs()) as f32;
        let slope_down = |x: f64| (x - 1e-6 * (1.0 + x.abs())) as f32;
        let slope_up = |x: f64| (x + 1e-6 * (1.0 + x.abs())) as f32;
        let mut out = Self::empty();
        let p = &mut out.0;
        for c in 0..CHUNKS {
            if l[0][c] == f64::INFINITY {
                continue;
            }
            // The slopes are widened with the offsets: a plane is (a, b) together, so a
            // chunk's bound is (min a, min b), valid for s >= 0.
            p[0][c] = down(l[0][c]);
            p[1][c] = slope_down(l[1][c]);
            p[2][c] = up(l[2][c]);
            p[3][c] = slope_up(l[3][c]);
            p[4][c] = down(l[4][c]);
            p[5][c] = slope_down(l[5][c]);
            p[6][c] = up(l[6][c]);
            p[7][c] = slope_up(l[7][c]);
            p[8][c] = down(s_in[c]);
            p[9][c] = up(s_out[c]);
        }
        out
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
        kinetrace_engine::lanes::bits(&keep)
    }
}
