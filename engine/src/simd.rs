//! Run-time choice of the instruction set the hot loops are compiled for: the structures'
//! packet and single-ray kernels and the trace stage's ray making.
//!
//! Every such entry point is a [`SimdTask`], generic over a marker type; [`dispatch`]
//! runs it through a function compiled with `#[target_feature]` for the best level the CPU
//! has (AVX-512, AVX2 + FMA) or through the baseline build (SSE2 on x86-64, NEON on
//! aarch64). Because the marker makes each level's copy of the task, and of everything it
//! inlines, a separate instantiation with a single caller, the whole traversal is compiled
//! for that level, without `-C target-cpu=native`. Only what is inlined: a function (or a
//! closure) the task calls out of line is the baseline build, so hot callees are
//! `#[inline(always)]`. And LLVM vectorises lane loops per copy: a loop vectorised in the
//! baseline may stay scalar in the AVX copies (check their disassembly, e.g. for `vdivss`).
//!
//! `KINETRACE_SIMD=baseline|avx2|avx512` in the environment, or [`set_simd_level`], caps the
//! level (a level the CPU lacks is never used).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU8, Ordering};

/// An instruction-set level the hot loops are compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// The target's baseline: SSE2 on x86-64, NEON on aarch64.
    Baseline,
    /// AVX2 with FMA, BMI1/2, LZCNT and POPCNT (x86-64-v3).
    Avx2,
    /// AVX-512 F, VL, BW, DQ on top of AVX2 (x86-64-v4).
    Avx512,
}

impl SimdLevel {
    /// The name used by `KINETRACE_SIMD` and printed by the CLI.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    /// The level called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "baseline" | "scalar" | "sse2" | "neon" => Some(Self::Baseline),
            "avx2" => Some(Self::Avx2),
            "avx512" => Some(Self::Avx512),
            _ => None,
        }
    }

    fn code(self) -> u8 {
        self as u8 + 1
    }
}

/// The best level this CPU supports.
pub fn detected_simd_level() -> SimdLevel {
    static DETECTED: OnceLock<SimdLevel> = OnceLock::new();
    *DETECTED.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let v3 = has!("avx2")
                && has!("fma")
                && has!("bmi1")
                && has!("bmi2")
                && has!("lzcnt")
                && has!("popcnt");
            let v4 =
                v3 && has!("avx512f") && has!("avx512vl") && has!("avx512bw") && has!("avx512dq");
            if v4 {
                return SimdLevel::Avx512;
            }
            if v3 {
                return SimdLevel::Avx2;
            }
        }
        SimdLevel::Baseline
    })
}

/// 0: not capped yet (read `KINETRACE_SIMD` on first use); else `SimdLevel::code`.
static CAP: AtomicU8 = AtomicU8::new(0);

/// Caps the level the hot loops use (`None`: the best the CPU has) and returns the
/// level now in use.
pub fn set_simd_level(cap: Option<SimdLevel>) -> SimdLevel {
    let level = cap.map_or(detected_simd_level(), |c| c.min(detected_simd_level()));
    CAP.store(level.code(), Ordering::Relaxed);
    level
}

/// The level the hot loops use.
pub fn simd_level() -> SimdLevel {
    match CAP.load(Ordering::Relaxed) {
        1 => SimdLevel::Baseline,
        2 => SimdLevel::Avx2,
        3 => SimdLevel::Avx512,
        _ => {
            let env = std::env::var("KINETRACE_SIMD").ok();
            set_simd_level(env.as_deref().and_then(SimdLevel::from_name))
        }
    }
}

/// Marker of the level a task's copy is compiled for.
pub trait Isa {}

/// Baseline marker.
pub struct Baseline;
impl Isa for Baseline {}

/// AVX2 marker.
#[cfg(target_arch = "x86_64")]
pub struct Avx2;
#[cfg(target_arch = "x86_64")]
impl Isa for Avx2 {}

/// AVX-512 marker.
#[cfg(target_arch = "x86_64")]
pub struct Avx512;
#[cfg(target_arch = "x86_64")]
impl Isa for Avx512 {}

/// Asks the CPU to bring the cache lines of `s` into its nearest cache ahead of writes to
/// them (x86-64 `prefetch`, with the intent-to-write hint where the build has PRFCHW; a
/// no-op elsewhere). A prefetch reads or writes nothing and cannot fault.
#[inline(always)]
pub fn prefetch_write<T>(s: &[T]) {
    #[cfg(target_arch = "x86_64")]
    prefetch_lines::<{ core::arch::x86_64::_MM_HINT_ET0 }>(
        s.as_ptr().cast::<i8>(),
        core::mem::size_of_val(s),
        true,
    );
    #[cfg(not(target_arch = "x86_64"))]
    let _ = s;
}

/// Asks the CPU to bring the cache lines of `x` into its nearest cache ahead of reads
/// (x86-64 `prefetcht0`; a no-op elsewhere). A prefetch reads or writes nothing and cannot
/// fault.
#[inline(always)]
pub fn prefetch_read<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        // A `T` may start this far into a cache line; the line of its last byte needs a
        // prefetch of its own only when that makes it span more lines than its size does
        // (not for the BVH's nodes and leaf blocks: decided at compile time).
        let (size, slack) = (
            core::mem::size_of::<T>(),
            64 - core::mem::align_of::<T>().min(64),
        );
        let tail = (size + slack).div_ceil(64) > size.div_ceil(64);
        prefetch_lines::<{ core::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast::<i8>(),
            size,
            tail,
        );
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Prefetches (with hint `HINT`) the `bytes` bytes at `p` a cache line apart from `p`, and
/// the line of the last byte when `tail`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[expect(unsafe_code, reason = "SSE prefetch, part of the x86-64 baseline")]
fn prefetch_lines<const HINT: i32>(p: *const i8, bytes: usize, tail: bool) {
    use core::arch::x86_64::_mm_prefetch;
    let mut off = 0;
    while off < bytes {
        // SAFETY: SSE is part of the x86-64 baseline; a prefetch has no effect a program
        // can observe (any address may be given).
        unsafe { _mm_prefetch::<HINT>(p.wrapping_add(off)) };
        off += 64;
    }
    if tail && bytes > 0 {
        // SAFETY: as above (the last line, when `p` does not start on a line boundary).
        unsafe { _mm_prefetch::<HINT>(p.wrapping_add(bytes - 1)) };
    }
}

/// Sixteen lane flags (a lane-wise comparison's result) as the bits of a `u16`, lane `l` at
/// bit `l`: the step from a vector compare to a ray mask in the structures' packet kernels.
///
/// PERF: on x86-64, the flags sign-extended to bytes (0 or `0xFF`) and gathered by one SSE2
/// `pmovmskb`, which the AVX-512 copies turn into one `kmovw` of the compare's mask; bytes
/// 0 or 1 made LLVM rebuild and test a byte vector at every 16-ray test (measured in a0f9025).
/// Elsewhere the bytes (0 or 1) are gathered by one multiplication per eight lanes, each
/// lane's bit landing in the top byte without carries (`8 i - 7 j` is distinct for every
/// `i, j < 8`).
#[inline(always)]
#[cfg_attr(
    target_arch = "x86_64",
    expect(unsafe_code, reason = "SSE2 intrinsics, part of the x86-64 baseline")
)]
pub fn lane_bits(m: &[bool; 16]) -> u16 {
    #[cfg(target_arch = "x86_64")]
    {
        use core::arch::x86_64::{__m128i, _mm_movemask_epi8};
        let bytes: [u8; 16] = m.map(|x| 0u8.wrapping_sub(u8::from(x)));
        let v: __m128i = bytemuck::cast(bytes);
        // SAFETY: SSE2 is part of the x86-64 baseline, so this runs on every x86-64 CPU.
        let b = unsafe { _mm_movemask_epi8(v) };
        b as u16
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        const GATHER: u64 = 0x0102_0408_1020_4080;
        let b = m.map(u8::from);
        let lo = u64::from_le_bytes(b[..8].try_into().expect("8 bytes"));
        let hi = u64::from_le_bytes(b[8..].try_into().expect("8 bytes"));
        let lo = lo.wrapping_mul(GATHER) >> 56;
        let hi = hi.wrapping_mul(GATHER) >> 56;
        (lo | (hi << 8)) as u16
    }
}

/// A piece of work compiled once per level: `run::<S>` must be `#[inline(always)]`.
pub trait SimdTask {
    /// What the task returns.
    type Out;
    /// Does the work; `S` only makes the copies distinct.
    fn run<S: Isa>(self) -> Self::Out;
}

/// Runs `task` compiled for [`simd_level`].
#[inline]
#[cfg_attr(
    target_arch = "x86_64",
    expect(
        unsafe_code,
        reason = "calling target_feature functions after run-time detection"
    )
)]
pub fn dispatch<K: SimdTask>(task: K) -> K::Out {
    #[cfg(target_arch = "x86_64")]
    match simd_level() {
        SimdLevel::Avx512 => {
            // SAFETY: `simd_level` never exceeds `detected_simd_level`, which found every
            // feature `run_avx512` enables.
            return unsafe { run_avx512(task) };
        }
        SimdLevel::Avx2 => {
            // SAFETY: as above, for the features of `run_avx2`.
            return unsafe { run_avx2(task) };
        }
        SimdLevel::Baseline => {}
    }
    task.run::<Baseline>()
}

// Never inlined: a task dispatched from inside another (already compiled for the level)
// stays one copy out of line rather than being inlined at every call site.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
#[target_feature(enable = "avx512f,avx512vl,avx512bw,avx512dq,avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn run_avx512<K: SimdTask>(task: K) -> K::Out {
    task.run::<Avx512>()
}

#[cfg(target_arch = "x86_64")]
#[inline(never)]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn run_avx2<K: SimdTask>(task: K) -> K::Out {
    task.run::<Avx2>()
}

#[cfg(test)]
mod tests {
    use super::lane_bits;

    #[test]
    fn lane_bits_gathers_every_lane_pattern() {
        for pattern in (0..=u16::MAX)
            .step_by(7)
            .chain([0u16, 1, 0x8000, 0xFFFF, 0xA5A5, 0x1234, 0x7FFE])
        {
            let m: [bool; 16] = core::array::from_fn(|l| pattern & (1 << l) != 0);
            assert_eq!(lane_bits(&m), pattern);
        }
        for l in 0..16 {
            let m: [bool; 16] = core::array::from_fn(|k| k == l);
            assert_eq!(lane_bits(&m), 1 << l);
        }
    }
}
