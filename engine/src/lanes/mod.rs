//! The packet core every structure's packet traversal shares: rays sixteen to a SIMD chunk
//! ([`LANES`], [`Lanes`], [`Mask`]), the rays' SoA header with the watertight test's
//! per-ray constants ([`RayLanes`]), and the one triangle kernel that tests a triangle
//! against a chunk's rays ([`watertight_chunk`]), the engine's single-ray watertight test
//! lane by lane, so that a packet's hits are bit for bit its rays' single-ray hits in every
//! structure.
//!
//! The kernels are plain loops over sixteen lanes that LLVM vectorises (AVX-512: one register
//! per value; AVX2: two; SSE2 or NEON: four); each structure compiles its walk for every
//! level of [`crate::simd`] and picks one at run time, and these `#[inline(always)]` pieces
//! are compiled into each copy.

mod rays;
mod watertight;

pub use rays::RayLanes;
pub use watertight::{MIXED_AXES, found, pack_axes, record_hits, unpack_axes, watertight_chunk};

use crate::geometry::PACKET_RAYS;

/// Rays in one SIMD chunk of a packet.
pub const LANES: usize = 16;

/// Chunks of [`LANES`] rays in a full packet ([`PACKET_RAYS`] rays).
pub const CHUNKS: usize = PACKET_RAYS / LANES;

/// Which rays of a packet take part, one bit per ray, chunk by chunk.
pub type Mask = [u16; CHUNKS];

/// Sixteen lane flags as the bits of a `u16` ([`crate::simd::lane_bits`]).
pub use crate::simd::lane_bits as bits;

/// One value per ray of a full packet, aligned for 512-bit loads.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Lanes<T>(pub [T; PACKET_RAYS]);

impl<T: Copy> Lanes<T> {
    /// Every lane `x`.
    pub const fn splat(x: T) -> Self {
        Self([x; PACKET_RAYS])
    }

    /// The values of chunk `c`.
    #[inline(always)]
    pub fn chunk(&self, c: usize) -> &[T; LANES] {
        self.0[c * LANES..][..LANES]
            .try_into()
            .expect("chunk in range")
    }

    /// The values of chunk `c`, to write.
    #[inline(always)]
    pub fn chunk_mut(&mut self, c: usize) -> &mut [T; LANES] {
        (&mut self.0[c * LANES..][..LANES])
            .try_into()
            .expect("chunk in range")
    }
}

/// Per lane, `yes` where chunk mask `m` has the lane's bit, else `no`.
///
/// PERF: as bit operations on lane-wide masks, which vectorise to a blend (AVX-512: one
/// `vpternlogd`). The masks come four lanes at a time from a table by the mask's nibbles
/// ([`NIBBLE_LANES`]): testing `m` against each lane's bit made LLVM assemble the AVX-512
/// mask register with a chain of mask shifts and ors at every recorded hit (measured in
/// 3ba0757). A select `if on[l] { yes[l] } else { no[l] }` over the lane flags as
/// `[bool; 16]` stayed scalar (LLVM kept the bytes in memory), in the triangle kernels, the
/// closest-so-far bound and the instance entry alike (measured in 56757b2).
#[inline(always)]
pub fn blend<T: bytemuck::Pod>(m: u16, yes: &[T; LANES], no: &[T; LANES]) -> [T; LANES] {
    const { assert!(core::mem::size_of::<T>() == 4) };
    let (y, n): (&[u32; LANES], &[u32; LANES]) = (bytemuck::cast_ref(yes), bytemuck::cast_ref(no));
    let m = usize::from(m);
    let q = [
        NIBBLE_LANES[m & 15],
        NIBBLE_LANES[(m >> 4) & 15],
        NIBBLE_LANES[(m >> 8) & 15],
        NIBBLE_LANES[m >> 12],
    ];
    let mut out = [0u32; LANES];
    for l in 0..LANES {
        let on = q[l / 4][l % 4];
        out[l] = (y[l] & on) | (n[l] & !on);
    }
    bytemuck::cast(out)
}

/// For each four-bit mask, its lanes as `u32` masks (all ones where the bit is set).
const NIBBLE_LANES: [[u32; 4]; 16] = {
    let mut t = [[0u32; 4]; 16];
    let mut i = 0;
    while i < 16 {
        let mut l = 0;
        while l < 4 {
            if i & (1 << l) != 0 {
                t[i][l] = u32::MAX;
            }
            l += 1;
        }
        i += 1;
    }
    t
};

/// The mask of the first `n` rays.
#[inline(always)]
pub fn first_rays(n: usize) -> Mask {
    let mut m = [0u16; CHUNKS];
    for (c, bits) in m.iter_mut().enumerate().take(n.div_ceil(LANES)) {
        let left = n - c * LANES;
        *bits = if left >= LANES {
            u16::MAX
        } else {
            (1u16 << left) - 1
        };
    }
    m
}

/// The first ray set in `m`'s first `chunks` chunks, if any.
#[inline(always)]
pub fn first_ray(m: &Mask, chunks: usize) -> Option<usize> {
    m[..chunks]
        .iter()
        .position(|&b| b != 0)
        .map(|c| c * LANES + m[c].trailing_zeros() as usize)
}

/// Rays set in `m`'s first `chunks` chunks.
#[inline(always)]
pub fn count(m: &Mask, chunks: usize) -> u32 {
    m[..chunks].iter().map(|b| b.count_ones()).sum()
}

/// The rays set in `m`'s first `chunks` chunks, one index at a time.
#[inline(always)]
pub fn for_each(m: &Mask, chunks: usize, mut f: impl FnMut(usize)) {
    for (c, &bits) in m[..chunks].iter().enumerate() {
        let mut b = bits;
        while b != 0 {
            f(c * LANES + b.trailing_zeros() as usize);
            b &= b - 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_takes_yes_exactly_where_the_mask_has_the_lane() {
        let yes: [u32; LANES] = core::array::from_fn(|l| 100 + l as u32);
        let no: [u32; LANES] = core::array::from_fn(|l| 200 + l as u32);
        for m in (0..=u16::MAX).step_by(5).chain([u16::MAX, 0x8000, 0x0001]) {
            let want: [u32; LANES] =
                core::array::from_fn(|l| if m & (1 << l) != 0 { yes[l] } else { no[l] });
            assert_eq!(blend(m, &yes, &no), want, "mask {m:#06x}");
        }
    }

    #[test]
    fn masks_count_and_list_their_rays() {
        for n in [0, 1, 15, 16, 17, 100, PACKET_RAYS] {
            let m = first_rays(n);
            let chunks = n.div_ceil(LANES);
            assert_eq!(count(&m, chunks), n as u32);
            let mut seen = Vec::new();
            for_each(&m, chunks, |i| seen.push(i));
            assert_eq!(seen, (0..n).collect::<Vec<_>>());
            assert_eq!(first_ray(&m, chunks), (n > 0).then_some(0));
        }
        let mut m = [0u16; CHUNKS];
        m[3] = 0b1010_0000;
        assert_eq!(first_ray(&m, 4), Some(3 * LANES + 5));
        assert_eq!(first_ray(&m, 3), None);
        assert_eq!(count(&m, 4), 2);
    }
}
