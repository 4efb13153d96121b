//! The fast encoder's AVX2 code: see [`super::Srgb8::encode_row_fast`].

use std::mem::MaybeUninit;

use super::*;
use core::arch::x86_64::*;

/// Pixels per pass: each channel's pass over a chunk leaves its values in a buffer
/// for the packing pass, the chunk's inputs, buffers and pixels staying in L1.
///
/// PERF: a loop per channel and one for the packing and the fallback branch. The three
/// channels in one loop (LLVM spills and reloads the constants), blue's pass fused with
/// the packing, and the pixels themselves as the buffer were each slower, the first
/// two no faster than the table; so were smaller and larger chunks, and a branchless
/// list of the groups to fix (measured in this commit's parent, on an AVX2-only EPYC).
const CHUNK: usize = 128;

/// Encodes `px.len()` pixels (at most that many values of each channel are read).
#[target_feature(enable = "avx2,fma")]
#[expect(
    unsafe_code,
    reason = "the chunk's buffers are read only where just written"
)]
pub(super) fn encode_row(enc: Srgb8, [r, g, b]: [&[f32]; 3], px: &mut [[u8; 4]]) {
    let n = px.len();
    let (r, g, b) = (&r[..n], &g[..n], &b[..n]);
    let full = n / 8 * 8;
    // Left uninitialised: zeroing them cost as much as encoding a short row.
    let mut z = [[MaybeUninit::<__m256i>::uninit(); CHUNK / 8]; 3];
    for start in (0..full).step_by(CHUNK) {
        let end = full.min(start + CHUNK);
        for (z, x) in z.iter_mut().zip([r, g, b]) {
            for (z, x) in z.iter_mut().zip(x[start..end].chunks_exact(8)) {
                z.write(grid_y(load(x)));
            }
        }
        for (j, out) in px[start..end].chunks_exact_mut(8).enumerate() {
            // SAFETY: the passes above wrote every channel's first `(end - start) / 8`
            // vectors, `j` among them.
            let (p, near) = unsafe {
                pack(
                    z[0][j].assume_init(),
                    z[1][j].assume_init(),
                    z[2][j].assume_init(),
                )
            };
            store(out, p);
            if _mm256_testz_si256(near, near) == 0 {
                let lanes = _mm256_movemask_ps(_mm256_castsi256_ps(near)) as u32;
                let i = start + 8 * j;
                fix(enc, [&r[i..i + 8], &g[i..i + 8], &b[i..i + 8]], lanes, out);
            }
        }
    }
    for x in full..n {
        px[x] = enc.encode_rgb(r[x], g[x], b[x]);
    }
}

/// The pixels of three channels' [`grid_y`], and all ones in the lanes where any
/// channel's `y` may be on the wrong side of a code boundary: its fraction (after the
/// margin added) below twice the margin.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn pack(zr: __m256i, zg: __m256i, zb: __m256i) -> (__m256i, __m256i) {
    let mask = _mm256_set1_epi32((1 << GRID_BITS) - 1);
    let frac = _mm256_min_epi32(
        _mm256_min_epi32(_mm256_and_si256(zr, mask), _mm256_and_si256(zg, mask)),
        _mm256_and_si256(zb, mask),
    );
    let near = _mm256_cmpgt_epi32(_mm256_set1_epi32(2 * MARGIN), frac);
    // Red's and green's codes into the low half, blue's and alpha into the high one.
    let rg = _mm256_blendv_epi8(
        _mm256_srli_epi32::<GRID_BITS>(zr),
        _mm256_srli_epi32::<{ GRID_BITS - 8 }>(zg),
        _mm256_set1_epi32(0xFF00),
    );
    let ba = _mm256_or_si256(
        _mm256_slli_epi32::<{ 16 - GRID_BITS }>(zb),
        _mm256_set1_epi32(0xFF00_0000u32 as i32),
    );
    (_mm256_blend_epi16::<0b1010_1010>(rg, ba), near)
}

/// `y + GRID + MARGIN GRID_STEP` on the grid, as bits, for eight linear-light values
/// (`y` within the margin of the reference's).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn grid_y(x: __m256) -> __m256i {
    // `vmaxps` gives its second operand, zero, for NaN, as the reference's clamp and
    // cast give code 0; 1 and above are clamped to the float below 1 (code 255 too),
    // which keeps the exponent in the table's octaves.
    let c = _mm256_castps_si256(_mm256_max_ps(x, _mm256_setzero_ps()));
    let c = _mm256_min_epi32(c, _mm256_set1_epi32(0x3F7F_FFFF));
    let octave = _mm256_max_epi32(
        _mm256_and_si256(c, _mm256_set1_epi32(0x7F80_0000)),
        _mm256_set1_epi32(LOWEST_OCTAVE << 23),
    );
    let t = OCTAVE_FACTOR;
    let table = _mm256_setr_ps(t[0], t[1], t[2], t[3], t[4], t[5], t[6], t[7]);
    let factor = _mm256_permutevar8x32_ps(table, _mm256_srli_epi32::<23>(octave));
    // `c / 2^(e - 127)` by moving the exponent: its octave's in `[1, 2)`, the merged
    // octave's below 1.
    let m = _mm256_add_epi32(_mm256_sub_epi32(c, octave), _mm256_set1_epi32(127 << 23));
    let m = _mm256_castsi256_ps(m);
    let mut p = _mm256_set1_ps(CURVE[CURVE.len() - 1]);
    for &k in CURVE[..CURVE.len() - 1].iter().rev() {
        p = _mm256_fmadd_ps(p, m, _mm256_set1_ps(k));
    }
    let curve = _mm256_fmadd_ps(p, factor, _mm256_set1_ps(CURVE_OFFSET));
    // Its rounding differs from the reference's two, by far less than the margin.
    let linear = _mm256_fmadd_ps(
        _mm256_castsi256_ps(c),
        _mm256_set1_ps(LINEAR_SLOPE),
        _mm256_set1_ps(LINEAR_OFFSET),
    );
    // Non-negative floats order as their bits.
    let on_curve = _mm256_cmpgt_epi32(c, _mm256_set1_epi32(LINEAR_MAX.to_bits() as i32));
    _mm256_castps_si256(_mm256_blendv_ps(
        linear,
        curve,
        _mm256_castsi256_ps(on_curve),
    ))
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn load(x: &[f32]) -> __m256 {
    let v: [f32; 8] = x.try_into().expect("eight values");
    bytemuck::cast(v)
}

#[inline]
#[target_feature(enable = "avx2,fma")]
fn store(px: &mut [[u8; 4]], v: __m256i) {
    let out: &mut [[u8; 4]; 8] = px.try_into().expect("eight pixels");
    *out = bytemuck::cast(v);
}

/// The values of `rgb` (each a multiple of eight long), and the groups of eight pixels,
/// that [`encode_row`] re-encodes by the table.
#[cfg(test)]
#[target_feature(enable = "avx2,fma")]
pub(super) fn fallbacks([r, g, b]: [&[f32]; 3]) -> (usize, usize) {
    let near_lanes = |near: __m256i| _mm256_movemask_ps(_mm256_castsi256_ps(near)).count_ones();
    let (mut values, mut groups) = (0, 0);
    for ((r, g), b) in r
        .chunks_exact(8)
        .zip(g.chunks_exact(8))
        .zip(b.chunks_exact(8))
    {
        let z = [r, g, b].map(|x| grid_y(load(x)));
        for z in z {
            values += near_lanes(pack(z, z, z).1) as usize;
        }
        groups += usize::from(near_lanes(pack(z[0], z[1], z[2]).1) > 0);
    }
    (values, groups)
}

/// [`grid_y`] of each of `x` (a multiple of eight values), as floats.
#[cfg(test)]
#[target_feature(enable = "avx2,fma")]
pub(super) fn grid_values(x: &[f32]) -> Vec<f32> {
    let mut out = Vec::with_capacity(x.len());
    for x in x.chunks_exact(8) {
        let z: [f32; 8] = bytemuck::cast(grid_y(load(x)));
        out.extend(z);
    }
    out
}

/// Re-encodes by the table the pixels of `lanes` (bits).
#[cold]
#[inline(never)]
fn fix(enc: Srgb8, [r, g, b]: [&[f32]; 3], mut lanes: u32, px: &mut [[u8; 4]]) {
    while lanes != 0 {
        let x = lanes.trailing_zeros() as usize;
        px[x] = enc.encode_rgb(r[x], g[x], b[x]);
        lanes &= lanes - 1;
    }
}
