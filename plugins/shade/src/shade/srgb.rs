//! Linear to 8-bit sRGB without a `powf` per channel: the 8-bit code of a linear value is
//! found from the linear values where the codes change (computed once from the exact curve),
//! so the table gives [`linear_to_srgb8`]'s code bit for bit.

use std::sync::LazyLock;

use kinetrace_engine::simd::{SimdLevel, simd_level};

/// Linear `[0, 1]` to 8-bit sRGB by the exact curve (the reference the table is made from).
pub fn linear_to_srgb8(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Buckets: a float's exponent and top seven mantissa bits (each bucket spans at most 2^-7
/// of its values, less than the relative step between two codes anywhere above
/// [`FLOOR`], so a bucket holds at most one code boundary), from [`FLOOR`]'s bucket up to
/// 1.0's. Every value below `FLOOR` has code 0 and falls in the first bucket.
const SHIFT: u32 = 16;
/// A linear value below the least one with code 1 (about 1.5e-4).
const FLOOR: f32 = 1.0e-4;
const FIRST_BUCKET: u32 = FLOOR.to_bits() >> SHIFT;
const BUCKETS: usize = ((1.0f32.to_bits() >> SHIFT) - FIRST_BUCKET + 1) as usize;

/// The encoding table, per bucket: the code of its lowest value, and where in the bucket
/// the next code starts (the low 16 bits of that value, the bits above being the bucket's;
/// `0x1_0000`, past every value of the bucket, when it starts in a later bucket), so that a
/// value's code is the first plus one when its low bits reach the second.
///
/// PERF: both in one 32-bit entry, one load a value (two tables' loads made the encoding
/// the shading's largest single cost), and half the bytes of a 64-bit entry holding the
/// whole value (measured in this commit's parent).
struct Table {
    /// Per bucket: the code of its lowest value above bit 17, the next code's start in the
    /// bucket in the low 17 bits.
    entries: [u32; BUCKETS],
}

/// The least value in `[0, 1]` whose code is at least `k`, by bisection on the float's bits
/// (the curve only rises, and so do non-negative floats' bit patterns).
fn code_start(k: usize) -> f32 {
    if k == 0 {
        return 0.0;
    }
    if k > 255 {
        return f32::INFINITY;
    }
    let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if usize::from(linear_to_srgb8(f32::from_bits(mid))) >= k {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    f32::from_bits(lo)
}

static TABLE: LazyLock<Box<Table>> = LazyLock::new(|| {
    let starts: Vec<f32> = (0..=256).map(code_start).collect();
    assert!(
        FLOOR < starts[1],
        "every value below the first bucket has code 0"
    );
    let mut t = Box::new(Table {
        entries: [0; BUCKETS],
    });
    for b in 0..BUCKETS {
        let lowest = if b == 0 {
            0.0
        } else {
            f32::from_bits((FIRST_BUCKET + b as u32) << SHIFT)
        };
        let k = linear_to_srgb8(lowest);
        let next = starts[usize::from(k) + 1].to_bits();
        let bucket = FIRST_BUCKET + b as u32;
        assert!(
            b == 0 || next >> SHIFT >= bucket,
            "the next code starts above the bucket's lowest value"
        );
        assert!(
            next >> SHIFT > bucket || starts[usize::from(k) + 2].to_bits() >> SHIFT > bucket,
            "a bucket holds at most one code boundary"
        );
        let at = if next >> SHIFT == bucket {
            next & 0xFFFF
        } else {
            0x1_0000
        };
        t.entries[b] = (u32::from(k) << 17) | at;
    }
    t
});

/// An encoder borrowing the table (made on first use).
#[derive(Clone, Copy)]
pub struct Srgb8(&'static Table);

impl Srgb8 {
    /// The encoder.
    pub fn new() -> Self {
        Self(&TABLE)
    }

    /// [`linear_to_srgb8`]`(c)`, bit for bit, for every `c`: the bucket's first code, plus
    /// one when `c` reached the next code's start.
    #[inline(always)]
    pub fn encode(self, c: f32) -> u8 {
        self.code(c) as u8
    }

    /// [`Self::encode`] as a `u32`: one table load.
    #[inline(always)]
    fn code(self, c: f32) -> u32 {
        // `max` maps NaN to 0, as the curve's clamp and cast do (`clamp` would keep NaN);
        // the sign bit is dropped so that -0 lands in the first bucket.
        #[allow(clippy::manual_clamp, reason = "clamp keeps NaN; max maps it to 0")]
        let c = c.max(0.0).min(1.0);
        let bits = c.to_bits() & 0x7FFF_FFFF;
        let b = (bits >> SHIFT).max(FIRST_BUCKET) - FIRST_BUCKET;
        let b = (b as usize).min(BUCKETS - 1);
        let e = self.0.entries[b];
        // Below the first bucket (clamped into it) nothing reaches its `0x1_0000`.
        (e >> 17) + u32::from(bits & 0xFFFF >= e & 0x1_FFFF)
    }

    /// Encodes a row of linear colours, by component, into opaque RGBA8 pixels.
    ///
    /// PERF: the table read value by value; AVX2 gathers of the same loads were slower, of
    /// the 64-bit entries and of the 32-bit ones (measured in this commit's parent, on an
    /// AVX2-only EPYC).
    #[inline(always)]
    pub fn encode_row(self, [r, g, b]: [&[f32]; 3], px: &mut [[u8; 4]]) {
        let n = px.len();
        let (r, g, b) = (&r[..n], &g[..n], &b[..n]);
        for x in 0..n {
            px[x] = self.encode_rgb(r[x], g[x], b[x]);
        }
    }

    /// One opaque RGBA8 pixel.
    #[inline(always)]
    pub fn encode_rgb(self, r: f32, g: f32, b: f32) -> [u8; 4] {
        let (cr, cg, cb) = (self.code(r), self.code(g), self.code(b));
        (cr | (cg << 8) | (cb << 16) | 0xFF00_0000).to_le_bytes()
    }
}

impl Default for Srgb8 {
    fn default() -> Self {
        Self::new()
    }
}

// The fast encoder: the curve evaluated for eight values at once, the table kept for the
// few values it cannot settle.

/// The largest linear value on the curve's linear segment.
const LINEAR_MAX: f32 = 0.003_130_8;

/// `255 * 1.055 * m^(5/12)` by a minimax polynomial in `m` (lowest power first), relative
/// error minimised on `[256 LINEAR_MAX, 2)`: a curve value `c` is `2^(e - 127) m` for its
/// biased exponent `e`, with `m` in `[1, 2)`, except in the curve's lowest octave, which is
/// merged into the next one (`m` below 1 there) so that eight octaves remain, one
/// `vpermps` table of `2^(5 (e - 127) / 12)`.
///
/// PERF: in `m` itself, not centred: the subtraction cost more than the rounding error it
/// saves is worth in the margin (measured in this commit's parent).
const CURVE: [f32; 7] = [
    89.846_45,
    305.396_97,
    -219.190_93,
    137.158_75,
    -55.819_63,
    12.921_361,
    -1.287_675_1,
];

/// The lowest biased exponent the curve's octaves are indexed by (the one below is merged
/// into it).
const LOWEST_OCTAVE: i32 = 119;

/// `2^(5 (e - 127) / 12)` at index `e mod 8`, for the biased exponents `e` from
/// [`LOWEST_OCTAVE`] to 126 (1.0 is clamped below itself, into 126's octave).
const OCTAVE_FACTOR: [f32; 8] = [
    0.132_432_9,
    0.176_776_69,
    0.235_968_57,
    0.314_980_27,
    0.420_448_2,
    0.561_231,
    0.749_153_55,
    0.099_212_565,
];

/// Added to `y = s * 255 + 0.5`: every `y` (in `[0.5, 256)`) then lands in `[512, 1024)`,
/// where the floats are the multiples of `GRID_STEP`, so the rounding of the last FMA puts
/// `y` on that grid and the float's bits hold the code, `floor(y)` modulo 256, at bit
/// [`GRID_BITS`], the fraction below it.
const GRID: f32 = 768.0;
const GRID_BITS: i32 = 14;
const GRID_STEP: f32 = 1.0 / (1 << GRID_BITS) as f32;

/// The safety margin, in grid steps: more than the largest distance, over every float
/// input, between the computed `y` and the reference's `y` (the polynomial's error, the
/// rounding of its evaluation and of the reference's own steps), so that a computed `y`
/// farther than this from every integer has the reference's code.
///
/// It is added to `y` too, so that the values to fall back on are those whose fraction
/// is below twice it: one mask and one compare.
const MARGIN: i32 = 8;

/// The offsets of the curve's and the linear segment's last FMA, the margin included.
const CURVE_OFFSET: f32 = 0.5 - 0.055 * 255.0 + GRID + MARGIN as f32 * GRID_STEP;
const LINEAR_OFFSET: f32 = 0.5 + GRID + MARGIN as f32 * GRID_STEP;
const LINEAR_SLOPE: f32 = 12.92 * 255.0;

/// Rows shorter than this go to the table: setting up the vector encoder costs about as
/// much as it saves on them (measured in this commit's parent, on an AVX2-only EPYC).
const SHORT_ROW: usize = 64;

impl Srgb8 {
    /// [`Self::encode_row`]'s pixels, bit for bit, for every input: with AVX2 and FMA, the
    /// curve evaluated for eight values at a time by a polynomial, the table only for the
    /// rare values whose `y` comes within the polynomial's error of a code boundary; the
    /// table alone elsewhere, and for short rows.
    #[inline]
    #[cfg_attr(
        target_arch = "x86_64",
        expect(
            unsafe_code,
            reason = "calling the AVX2 encoder after run-time detection"
        )
    )]
    pub fn encode_row_fast(self, rgb: [&[f32]; 3], px: &mut [[u8; 4]]) {
        #[cfg(target_arch = "x86_64")]
        if px.len() >= SHORT_ROW && simd_level() >= SimdLevel::Avx2 {
            // SAFETY: `simd_level` never exceeds what was detected, and its AVX2 level has
            // both features `encode_row` enables.
            return unsafe { avx2::encode_row(self, rgb, px) };
        }
        self.encode_row(rgb, px);
    }
}

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_gives_the_curves_code_for_every_float_tried() {
        let enc = Srgb8::new();
        // Around every code boundary, a few ulp either side.
        for k in 1..256 {
            let at = code_start(k).to_bits();
            for bits in at.saturating_sub(4)..=at + 4 {
                let c = f32::from_bits(bits);
                assert_eq!(enc.encode(c), linear_to_srgb8(c), "{c:e} (code {k})");
            }
        }
        // A dense sweep of [0, 1] and beyond, and the odd values.
        for bits in (0..=1.5f32.to_bits()).step_by(4099) {
            let c = f32::from_bits(bits);
            assert_eq!(enc.encode(c), linear_to_srgb8(c), "{c:e}");
        }
        for c in [
            -1.0,
            -0.0,
            0.0,
            1.0,
            2.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ] {
            assert_eq!(enc.encode(c), linear_to_srgb8(c), "{c}");
        }
    }

    #[test]
    fn a_row_encodes_each_component_by_the_curve() {
        let n = 1000;
        let r: Vec<f32> = (0..n).map(|i| i as f32 / 997.0 - 0.001).collect();
        let g: Vec<f32> = r.iter().map(|v| (v.abs() * 0.37).sqrt()).collect();
        let b: Vec<f32> = r.iter().map(|v| 1.0 - v).collect();
        let mut px = vec![[0u8; 4]; n];
        // Odd values among them.
        let (mut r, mut g, mut b) = (r, g, b);
        for (i, odd) in [f32::NAN, -0.0, -1.0, 2.0, f32::INFINITY, 1.0, 0.0]
            .into_iter()
            .enumerate()
        {
            r[i * 3] = odd;
            g[i * 5 + 1] = odd;
            b[i * 7 + 2] = odd;
        }
        Srgb8::new().encode_row([&r, &g, &b], &mut px);
        for i in 0..n {
            let want = [r[i], g[i], b[i]].map(linear_to_srgb8);
            assert_eq!(px[i], [want[0], want[1], want[2], 255], "pixel {i}");
        }
    }

    /// `rgb` encoded by the table, then by the fast encoder; panics on the first difference.
    fn same_as_table(rgb: [&[f32]; 3]) {
        let enc = Srgb8::new();
        let n = rgb[0].len();
        let (mut want, mut got) = (vec![[0u8; 4]; n], vec![[0u8; 4]; n]);
        enc.encode_row(rgb, &mut want);
        enc.encode_row_fast(rgb, &mut got);
        if want != got {
            let x = (0..n).find(|&x| want[x] != got[x]).expect("a difference");
            let c = [rgb[0][x], rgb[1][x], rgb[2][x]];
            panic!(
                "pixel {x} of {n}: {c:?}: {:?} by the table, {:?}",
                want[x], got[x]
            );
        }
    }

    /// Every value of `bits` through each channel: rows of `ROW` values, the green and blue
    /// rows the red one rotated.
    fn exhaustive(bits: impl Iterator<Item = u32>) {
        const ROW: usize = 4096;
        let mut r = Vec::with_capacity(ROW);
        let flush = |r: &mut Vec<f32>| {
            let k = r.len();
            let g: Vec<f32> = (0..k).map(|i| r[(i + k / 3) % k]).collect();
            let b: Vec<f32> = (0..k).map(|i| r[(i + 2 * k / 3) % k]).collect();
            same_as_table([r, &g, &b]);
            r.clear();
        };
        for bits in bits {
            r.push(f32::from_bits(bits));
            if r.len() == ROW {
                flush(&mut r);
            }
        }
        if !r.is_empty() {
            flush(&mut r);
        }
    }

    fn fast_path_used() -> bool {
        cfg!(target_arch = "x86_64") && simd_level() >= SimdLevel::Avx2
    }

    #[test]
    fn every_float_in_the_unit_interval_encodes_as_by_the_table() {
        if !fast_path_used() {
            eprintln!("no AVX2 and FMA here: only the table was compared with itself");
        }
        let top = 1.0f32.to_bits();
        let half = top / 2;
        std::thread::scope(|s| {
            s.spawn(|| exhaustive(0..half));
            exhaustive(half..=top);
        });
    }

    #[test]
    fn floats_outside_the_unit_interval_encode_as_by_the_table() {
        // Negatives (subnormal ones and -0 among them), above 1, infinities and NaNs.
        let stride = (1.0f32.to_bits() + 1..=u32::MAX).step_by(251);
        let odd = [
            -0.0,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE,
            f32::from_bits(1),
            -f32::from_bits(1),
            f32::from_bits(0x007F_FFFF),
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
            f32::from_bits(0x7F80_0001),
            f32::from_bits(0xFFFF_FFFF),
            f32::MAX,
            f32::MIN,
            1.0 + f32::EPSILON,
        ];
        exhaustive(stride.chain(odd.iter().map(|c| c.to_bits())));
    }

    #[test]
    fn the_codes_change_where_the_curve_says() {
        let enc = Srgb8::new();
        let mut r = Vec::new();
        for k in 1..256 {
            let at = code_start(k).to_bits();
            r.extend((at - 4..=at + 4).map(f32::from_bits));
        }
        let n = r.len();
        let (g, b) = (
            r[n / 3..].iter().chain(&r[..n / 3]),
            r[2 * n / 3..].iter().chain(&r[..2 * n / 3]),
        );
        let (g, b): (Vec<f32>, Vec<f32>) = (g.copied().collect(), b.copied().collect());
        let mut px = vec![[0u8; 4]; n];
        enc.encode_row_fast([&r, &g, &b], &mut px);
        for x in 0..n {
            let want = [r[x], g[x], b[x]].map(linear_to_srgb8);
            assert_eq!(
                px[x],
                [want[0], want[1], want[2], 255],
                "{:?}",
                [r[x], g[x], b[x]]
            );
        }
    }

    #[test]
    fn rows_of_every_length_encode_as_by_the_table() {
        // Lengths across the short-row cut, the vector width and the chunks.
        let mut seed = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32 * 1.2 - 0.1
        };
        for n in (0..140).chain(240..280).chain([1000, 1024, 1031]) {
            let [r, g, b]: [Vec<f32>; 3] =
                std::array::from_fn(|_| (0..n).map(|_| next()).collect());
            same_as_table([&r, &g, &b]);
        }
    }

    #[test]
    fn the_octave_factors_are_the_curve_s() {
        for (i, &f) in OCTAVE_FACTOR.iter().enumerate() {
            let e = (LOWEST_OCTAVE..LOWEST_OCTAVE + 8)
                .find(|e| e % 8 == i as i32)
                .expect("e");
            let want = 2.0f64.powf(5.0 * f64::from(e - 127) / 12.0) as f32;
            assert_eq!(f, want, "octave {e}");
        }
    }

    /// The reference's `y` before its cast, clamped as in [`linear_to_srgb8`].
    fn reference_y(c: f32) -> f32 {
        let c = c.clamp(0.0, 1.0);
        let s = if c <= 0.003_130_8 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        };
        s * 255.0 + 0.5
    }

    /// The margin's ground: the distance between the encoder's `y` and the reference's,
    /// over every float from 0 to 1, is below it.
    #[cfg(target_arch = "x86_64")]
    #[test]
    #[expect(
        unsafe_code,
        reason = "calling the AVX2 encoder after run-time detection"
    )]
    fn the_margin_covers_the_error() {
        if !fast_path_used() {
            return;
        }
        let worst = |bits: std::ops::Range<u32>| {
            let (mut worst, mut at) = (0.0f64, 0.0f32);
            let mut x = Vec::with_capacity(1 << 16);
            for start in bits.clone().step_by(1 << 16) {
                x.clear();
                x.extend((start..bits.end.min(start + (1 << 16))).map(f32::from_bits));
                while x.len() % 8 != 0 {
                    x.push(0.0);
                }
                // SAFETY: AVX2 and FMA were detected.
                let z = unsafe { avx2::grid_values(&x) };
                for (&c, &z) in x.iter().zip(&z) {
                    let y =
                        f64::from(z) - f64::from(GRID) - f64::from(MARGIN) * f64::from(GRID_STEP);
                    let d = (y - f64::from(reference_y(c))).abs() / f64::from(GRID_STEP);
                    if d > worst {
                        (worst, at) = (d, c);
                    }
                }
            }
            (worst, at)
        };
        let top = 1.0f32.to_bits() + 1;
        let split = LINEAR_MAX.to_bits() + 1;
        let ((curve, c_at), (linear, l_at)) = std::thread::scope(|s| {
            let h = s.spawn(|| worst(split..top));
            (h.join().expect("curve"), worst(0..split))
        });
        eprintln!(
            "largest |y - reference|: {curve:.4} grid steps on the curve (at {c_at:e}), {linear:.4} on the linear segment (at {l_at:e})"
        );
        assert!(curve < f64::from(MARGIN) && linear < f64::from(MARGIN));
    }

    /// Prints how often the table is fallen back on, by value and by group of eight pixels,
    /// for channels uniform in `[0, 1]` and for their powers, which are more like shaded
    /// pixels.
    #[cfg(target_arch = "x86_64")]
    #[test]
    #[expect(
        unsafe_code,
        reason = "calling the AVX2 encoder after run-time detection"
    )]
    fn the_table_is_rarely_fallen_back_on() {
        if !fast_path_used() {
            return;
        }
        let mut seed = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        let n = 1 << 22;
        let uniform: [Vec<f32>; 3] = std::array::from_fn(|_| (0..n).map(|_| next()).collect());
        let shaded = uniform
            .clone()
            .map(|x| x.into_iter().map(|x| x.powf(2.2)).collect::<Vec<_>>());
        for (name, x) in [("uniform", &uniform), ("x^2.2", &shaded)] {
            // SAFETY: AVX2 and FMA were detected.
            let (values, groups) = unsafe { avx2::fallbacks([&x[0], &x[1], &x[2]]) };
            let (v, g) = (
                values as f64 / (3 * n) as f64,
                groups as f64 / (n / 8) as f64,
            );
            eprintln!(
                "{name}: {:.4} % of values, {:.3} % of groups of eight pixels",
                v * 100.0,
                g * 100.0
            );
            assert!(v < 0.002, "{name}: {v}");
        }
    }
}
