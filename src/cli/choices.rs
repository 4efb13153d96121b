//! The values of the CLI's choice flags, as clap `ValueEnum`s (so that `--help` lists them and
//! a wrong one is refused with the list), each turned into the library's own type.

use clap::ValueEnum;
use kinetrace::bvh::{SimdLevel, TriangleTest};
use kinetrace::engine::{AccelKind, AccelMode, TraceMode};
use kinetrace::kdtree::KdSettings;

/// `--update`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Update {
    /// Refit, rebuild past `--threshold`.
    #[default]
    Auto,
    /// Always refit.
    Refit,
    /// Rebuild every frame the geometry changed.
    Rebuild,
}

/// `--trace`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Trace {
    /// Packets for coherent rays.
    #[default]
    Auto,
    /// One ray at a time.
    Single,
    /// Always packets.
    Packet,
}

impl From<Trace> for TraceMode {
    fn from(t: Trace) -> Self {
        match t {
            Trace::Auto => Self::Auto,
            Trace::Single => Self::Single,
            Trace::Packet => Self::Packet,
        }
    }
}

/// `--shade`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Shade {
    /// The first hit's flat colour, no shadow rays (the literature's "raycast only").
    Raycast,
    /// Textures, every light with its shadow rays, emission.
    #[default]
    Full,
}

impl From<Shade> for kinetrace::shade::ShadeMode {
    fn from(s: Shade) -> Self {
        match s {
            Shade::Raycast => Self::Raycast,
            Shade::Full => Self::Full,
        }
    }
}

/// `--simd`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Simd {
    /// The best the CPU has.
    #[default]
    Auto,
    /// SSE2 on x86-64, NEON on aarch64.
    Baseline,
    /// AVX2 (x86-64-v3).
    Avx2,
    /// AVX-512 (x86-64-v4).
    Avx512,
}

impl Simd {
    /// The cap on the kernels' level (`None`: the best the CPU has).
    pub fn level(self) -> Option<SimdLevel> {
        match self {
            Self::Auto => None,
            Self::Baseline => Some(SimdLevel::Baseline),
            Self::Avx2 => Some(SimdLevel::Avx2),
            Self::Avx512 => Some(SimdLevel::Avx512),
        }
    }
}

/// `--accel`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Accel {
    /// The BVH; deforming objects whose BVH keeps being rebuilt try each kind.
    #[default]
    Auto,
    /// Bounding volume hierarchies.
    Bvh,
    /// Uniform grids.
    Grid,
    /// kd-trees.
    Kdtree,
}

impl From<Accel> for AccelMode {
    fn from(a: Accel) -> Self {
        match a {
            Accel::Auto => Self::Auto,
            Accel::Bvh => Self::Fixed(AccelKind::Bvh),
            Accel::Grid => Self::Fixed(AccelKind::Grid),
            Accel::Kdtree => Self::Fixed(AccelKind::KdTree),
        }
    }
}

/// `on` / `off` flags.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnOff {
    /// Enabled.
    On,
    /// Disabled.
    Off,
}

impl From<OnOff> for bool {
    fn from(v: OnOff) -> Self {
        v == OnOff::On
    }
}

/// `--kd-build`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum KdBuild {
    /// Exact SAH (Wald and Havran 2006).
    #[default]
    Exact,
    /// Sampled SAH.
    Approximate,
    /// Approximate, subtrees built when a ray first reaches them (Hunt et al. 2006).
    Lazy,
}

impl From<KdBuild> for KdSettings {
    fn from(k: KdBuild) -> Self {
        match k {
            KdBuild::Exact => Self::exact(),
            KdBuild::Approximate => Self::approximate(),
            KdBuild::Lazy => Self::lazy(),
        }
    }
}

/// `--triangle`.
#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Triangle {
    /// Woop, Benthin and Wald 2013: no ray slips between triangles sharing an edge.
    #[default]
    Watertight,
    /// Faster, not watertight (Embree's default).
    MollerTrumbore,
}

impl From<Triangle> for TriangleTest {
    fn from(t: Triangle) -> Self {
        match t {
            Triangle::Watertight => Self::Watertight,
            Triangle::MollerTrumbore => Self::MollerTrumbore,
        }
    }
}
