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

/// Buckets: a float's exponent and top seven mantissa bits, from 0 to 1.0 (each bucket
/// spans at most 2^-7 of its values, less than the relative step between two codes anywhere
/// in `[0, 1]`, so a bucket holds at most one code boundary).
const SHIFT: u32 = 16;
const BUCKETS: usize = (0x3F80_0000 >> SHIFT) + 1;

/// The encoding table: where each code starts, and the code of each bucket's lowest value.
struct Table {
    /// `starts[k]`: the least linear value whose code is `k` (`starts[0] = 0`), with
    /// `starts[256] = +inf`.
    starts: [f32; 257],
    /// The code of each bucket's lowest value.
    first: [u8; BUCKETS],
}

static TABLE: LazyLock<Box<Table>> = LazyLock::new(|| {
    let mut starts = [f32::INFINITY; 257];
    starts[0] = 0.0;
    for (k, start) in starts.iter_mut().enumerate().take(256).skip(1) {
        // The least c in [0, 1] with code >= k, by bisection on the float's bits (the curve
        // only rises, and so do non-negative floats' bit patterns).
        let (mut lo, mut hi) = (0u32, 1.0f32.to_bits());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if usize::from(linear_to_srgb8(f32::from_bits(mid))) >= k {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        *start = f32::from_bits(lo);
    }
    let mut first = [0u8; BUCKETS];
    for (b, f) in first.iter_mut().enumerate() {
        *f = linear_to_srgb8(f32::from_bits((b as u32) << SHIFT));
    }
    Box::new(Table { starts, first })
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
    /// one when `c` passed the next code's start.
    #[inline(always)]
    pub fn encode(self, c: f32) -> u8 {
        // `max` maps NaN to 0, as the curve's clamp and cast do (`clamp` would keep NaN);
        // the sign bit is dropped so that -0 lands in bucket 0.
        #[allow(clippy::manual_clamp, reason = "clamp keeps NaN; max maps it to 0")]
        let c = c.max(0.0).min(1.0);
        let b = ((c.to_bits() & 0x7FFF_FFFF) >> SHIFT) as usize;
        let k = self.0.first[b.min(BUCKETS - 1)];
        k + u8::from(c >= self.0.starts[usize::from(k) + 1])
    }

    /// Encodes a row of linear colours into opaque RGBA8 pixels.
    #[inline(always)]
    pub fn encode_row(self, row: &[glam::Vec3], px: &mut [[u8; 4]]) {
        for (p, c) in px.iter_mut().zip(row) {
            *p = [self.encode(c.x), self.encode(c.y), self.encode(c.z), 255];
        }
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
        let t = enc.0;
        // Around every code boundary, a few ulp either side.
        for k in 1..256 {
            let at = t.starts[k].to_bits();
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
}
