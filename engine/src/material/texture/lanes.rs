//! [`Sampler::sample`] at many coordinates at once, for the shading's chunks: the wrap, the
//! texel indices and the filter weights as loops over the lanes (vectorised), then every
//! lane's texel loads one after another with nothing between them, so that the loads' cache
//! misses overlap instead of waiting on each other.

#![expect(
    clippy::needless_range_loop,
    reason = "lane l indexes several arrays alike, as loops LLVM vectorises"
)]

use super::{Filter, SRGB8_LINEAR, Sampler, Texels, Texture, Wrap, block_index};

impl Sampler {
    /// Red, green and blue of [`Self::sample`]`(texture, (u[l], v[l]))` for every lane `l`,
    /// bit for bit (the same operations in the same order, lane by lane).
    #[inline(always)]
    pub fn sample_rgb_lanes<const N: usize>(
        &self,
        texture: &Texture,
        u: &[f32; N],
        v: &[f32; N],
    ) -> [[f32; N]; 3] {
        let mut x = axis(self.wrap_u, self.mag, u, texture.width);
        let mut y = axis(self.wrap_v, self.mag, v, texture.height);
        // A non-finite coordinate reads texel (0, 0), as `sample` does.
        let mut finite = [true; N];
        for l in 0..N {
            finite[l] = u[l].is_finite() & v[l].is_finite();
        }
        for l in 0..N {
            if !finite[l] {
                (x.i0[l], x.i1[l], x.f[l]) = (0, 0, 0.0);
                (y.i0[l], y.i1[l], y.f[l]) = (0, 0, 0.0);
            }
        }
        let t00 = fetch(texture, &x.i0, &y.i0);
        if self.mag == Filter::Nearest {
            return t00;
        }
        let t10 = fetch(texture, &x.i1, &y.i0);
        let t01 = fetch(texture, &x.i0, &y.i1);
        let t11 = fetch(texture, &x.i1, &y.i1);
        let (fx, fy) = (&x.f, &y.f);
        let mut out = [[0.0f32; N]; 3];
        for c in 0..3 {
            for l in 0..N {
                // `Vec4::lerp`: `a * (1 - s) + b * s`, per component.
                let top = t00[c][l] * (1.0 - fx[l]) + t10[c][l] * fx[l];
                let bottom = t01[c][l] * (1.0 - fx[l]) + t11[c][l] * fx[l];
                let mixed = top * (1.0 - fy[l]) + bottom * fy[l];
                out[c][l] = if finite[l] { mixed } else { t00[c][l] };
            }
        }
        out
    }
}

/// One axis of every lane's lookup: the texel index each falls in (nearest) or the two
/// around it and the weight of the second (bilinear).
struct Axis<const N: usize> {
    i0: [u32; N],
    i1: [u32; N],
    f: [f32; N],
}

/// [`Axis`] for coordinates `t` over `n` texels, as [`Sampler::sample`] finds them.
///
/// PERF: the wrap mode and filter matched once, outside the lanes' loop, so that each loop
/// has no branch and vectorises (matched per lane, the loop ran lane by lane; measured in
/// this commit's parent).
#[inline(always)]
fn axis<const N: usize>(wrap: Wrap, filter: Filter, t: &[f32; N], n: u32) -> Axis<N> {
    match wrap {
        Wrap::Repeat => axis_with(
            filter,
            t,
            n,
            |t| Wrap::Repeat.fold(t),
            |i| Wrap::Repeat.edge(i, n),
        ),
        Wrap::ClampToEdge => axis_with(
            filter,
            t,
            n,
            |t| Wrap::ClampToEdge.fold(t),
            |i| Wrap::ClampToEdge.edge(i, n),
        ),
        Wrap::MirroredRepeat => axis_with(
            filter,
            t,
            n,
            |t| Wrap::MirroredRepeat.fold(t),
            |i| Wrap::MirroredRepeat.edge(i, n),
        ),
    }
}

#[inline(always)]
fn axis_with<const N: usize>(
    filter: Filter,
    t: &[f32; N],
    n: u32,
    fold: impl Fn(f32) -> f32,
    edge: impl Fn(i32) -> u32,
) -> Axis<N> {
    let mut a = Axis {
        i0: [0; N],
        i1: [0; N],
        f: [0.0; N],
    };
    match filter {
        Filter::Nearest => {
            for l in 0..N {
                a.i0[l] = ((fold(t[l]) * n as f32) as u32).min(n - 1);
            }
        }
        Filter::Linear => {
            for l in 0..N {
                // Texel centres sit at half-integers.
                let x = fold(t[l]) * n as f32 - 0.5;
                let x0 = x.floor();
                a.f[l] = x - x0;
                let x0 = x0 as i32;
                (a.i0[l], a.i1[l]) = (edge(x0), edge(x0 + 1));
            }
        }
    }
    a
}

/// The linear red, green and blue of texel `(x[l], y[l])` for every lane.
#[inline(always)]
fn fetch<const N: usize>(texture: &Texture, x: &[u32; N], y: &[u32; N]) -> [[f32; N]; 3] {
    let mut out = [[0.0f32; N]; 3];
    let mut at = [0u32; N];
    match &texture.texels {
        Texels::Linear(t) => {
            for l in 0..N {
                at[l] = y[l] * texture.width + x[l];
            }
            for l in 0..N {
                let c = t[at[l] as usize];
                (out[0][l], out[1][l], out[2][l]) = (c.x, c.y, c.z);
            }
        }
        Texels::Srgb8 {
            blocks,
            blocks_wide,
        } => {
            for l in 0..N {
                at[l] = block_index(*blocks_wide, x[l], y[l]) as u32;
            }
            let lin = &*SRGB8_LINEAR;
            for l in 0..N {
                let [r, g, b, _] = blocks[at[l] as usize];
                (out[0][l], out[1][l], out[2][l]) = (
                    lin[usize::from(r)],
                    lin[usize::from(g)],
                    lin[usize::from(b)],
                );
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use glam::{Vec2, Vec4};

    use super::*;

    fn textures() -> [Texture; 2] {
        // 7 x 5: 4 x 4 blocks cut at both edges.
        let (w, h) = (7u32, 5u32);
        let bytes = super::super::tests::coded_bytes(w, h);
        let floats = (0..w * h)
            .map(|i| Vec4::new(i as f32 * 0.03, 1.0 - i as f32 * 0.02, (i % 3) as f32, 1.0))
            .collect();
        [
            Texture::from_srgb8("s", w, h, &bytes).unwrap(),
            Texture::new("f", w, h, floats).unwrap(),
        ]
    }

    #[test]
    fn lanes_sample_as_one_lookup_at_a_time_bit_for_bit() {
        let odd = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1e30,
            1e30,
            -0.0,
            1.0,
            1.0 - f32::EPSILON / 4.0,
            -f32::MIN_POSITIVE,
        ];
        let wraps = [Wrap::Repeat, Wrap::ClampToEdge, Wrap::MirroredRepeat];
        for t in &textures() {
            for filter in [Filter::Nearest, Filter::Linear] {
                for wrap_u in wraps {
                    for wrap_v in wraps {
                        let s = Sampler {
                            wrap_u,
                            wrap_v,
                            mag: filter,
                            min: filter,
                        };
                        for round in 0..40 {
                            let mut u = [0.0f32; 16];
                            let mut v = [0.0f32; 16];
                            for l in 0..16 {
                                let i = (round * 16 + l) as f32;
                                u[l] = i * 0.0137 - 1.3;
                                v[l] = i * 0.0291 - 2.1;
                            }
                            if round < odd.len() {
                                u[round % 16] = odd[round];
                                v[(round * 5 + 3) % 16] = odd[(round + 4) % odd.len()];
                            }
                            let got = s.sample_rgb_lanes(t, &u, &v);
                            for l in 0..16 {
                                let want = s.sample(t, Vec2::new(u[l], v[l]));
                                let got = [got[0][l], got[1][l], got[2][l]];
                                assert_eq!(
                                    got.map(f32::to_bits),
                                    [want.x, want.y, want.z].map(f32::to_bits),
                                    "{} {s:?} at ({}, {})",
                                    t.name,
                                    u[l],
                                    v[l]
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
