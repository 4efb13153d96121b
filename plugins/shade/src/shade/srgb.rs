//! Linear to 8-bit sRGB without a `powf` per channel: the 8-bit code of a linear value is
//! found from the linear values where the codes change (computed once from the exact curve),
//! so the table gives [`linear_to_srgb8`]'s code bit for bit.

use std::sync::LazyLock;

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
}
