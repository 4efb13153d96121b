//! Keyframe samplers: glTF 2.0 animation samplers evaluated as the specification's Appendix C
//! ("Animation Sampler Interpolation Modes") says.
//!
//! - `STEP` holds the value of the key at or before `t`.
//! - `LINEAR` interpolates component-wise, and rotations by spherical linear interpolation
//!   along the shorter arc (the second key is negated when the dot product is negative).
//! - `CUBICSPLINE` is a cubic Hermite spline whose stored in/out tangents are scaled by the key
//!   interval `t[k+1] - t[k]`.
//!
//! Every sampler clamps outside its own key range (the first key's value before it, the last
//! key's after it), and rotations are normalised after every mode. Time is an `f64`, and the
//! key interval is found by comparing the `f32` key times in `f64`, so that a frame time such as
//! `1/30` that rounds onto a key time in `f32` still lands on the same side of it as in the
//! `f64` reference (Embree's benchmark harness evaluates scenes the same way).

use std::fmt::Debug;
use std::ops::{Add, Mul};

use glam::{Quat, Vec3};

use crate::AnimationError;

/// How a sampler interpolates between keys (glTF `animation.sampler.interpolation`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Interpolation {
    /// Component-wise linear; spherical linear (shortest path) for rotations.
    #[default]
    Linear,
    /// The previous key's value, held until the next key.
    Step,
    /// Cubic Hermite spline with stored in-tangent, value and out-tangent per key.
    CubicSpline,
}

impl Interpolation {
    /// How many stored elements one key has per output component: 3 for `CubicSpline`
    /// (in-tangent, value, out-tangent), else 1.
    pub const fn elements_per_key(self) -> usize {
        match self {
            Interpolation::CubicSpline => 3,
            _ => 1,
        }
    }
}

/// A value a sampler can produce: translations and scales (`Vec3`), rotations (`Quat`) and
/// morph-target weights (`f32`, several per key).
pub trait Keyframe:
    Copy + Debug + PartialEq + Send + Sync + 'static + Add<Output = Self> + Mul<f32, Output = Self>
{
    /// Linear interpolation from `a` (at `u = 0`) to `b` (at `u = 1`).
    fn linear(a: Self, b: Self, u: f64) -> Self;

    /// What every mode applies to its result: normalisation for rotations, nothing otherwise.
    fn finish(self) -> Self {
        self
    }

    /// True when every component is finite.
    fn is_finite(self) -> bool;
}

impl Keyframe for f32 {
    fn linear(a: Self, b: Self, u: f64) -> Self {
        ((1.0 - u) * f64::from(a) + u * f64::from(b)) as f32
    }

    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

impl Keyframe for Vec3 {
    fn linear(a: Self, b: Self, u: f64) -> Self {
        (a.as_dvec3() * (1.0 - u) + b.as_dvec3() * u).as_vec3()
    }

    fn is_finite(self) -> bool {
        Vec3::is_finite(self)
    }
}

impl Keyframe for Quat {
    fn linear(a: Self, b: Self, u: f64) -> Self {
        slerp(a, b, u)
    }

    fn finish(self) -> Self {
        let length = self.length();
        if length > 0.0 { self / length } else { self }
    }

    fn is_finite(self) -> bool {
        Quat::is_finite(self)
    }
}

/// Spherical linear interpolation along the shorter arc, normalised, computed in `f64`.
///
/// Keys that are (nearly) equal, where `sin θ` would divide by almost zero, are interpolated
/// linearly before the normalisation.
pub fn slerp(a: Quat, b: Quat, u: f64) -> Quat {
    let (a, b) = (a.as_dquat(), b.as_dquat());
    let dot = a.dot(b);
    let sign = if dot < 0.0 { -1.0 } else { 1.0 };
    let dot = dot.abs();
    let (wa, wb) = if dot > 1.0 - 1e-9 {
        (1.0 - u, u)
    } else {
        let theta = dot.acos();
        let sin = theta.sin();
        (((1.0 - u) * theta).sin() / sin, (u * theta).sin() / sin)
    };
    let q = a * wa + b * (sign * wb);
    let length = q.length();
    let q = if length > 0.0 { q / length } else { q };
    q.as_quat()
}

/// Keyframes of one animated property: increasing key times and, per key, `width` values
/// (`3 * width` for `CubicSpline`: in-tangents, values, out-tangents).
///
/// `width` is 1 for translations, rotations and scales, and the number of morph targets for
/// weights.
///
/// ```
/// use glam::Vec3;
/// use kinetrace_animation::{Interpolation, Sampler};
///
/// let s = Sampler::new(Interpolation::Linear, vec![0.0, 2.0], vec![Vec3::ZERO, Vec3::X]).unwrap();
/// assert_eq!(s.sample(1.0), Vec3::new(0.5, 0.0, 0.0));
/// assert_eq!(s.sample(5.0), Vec3::X); // clamped after the last key
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Sampler<T> {
    interpolation: Interpolation,
    times: Vec<f32>,
    values: Vec<T>,
    width: usize,
}

impl<T: Keyframe> Sampler<T> {
    /// A sampler with one value per key (translation, rotation, scale).
    pub fn new(
        interpolation: Interpolation,
        times: Vec<f32>,
        values: Vec<T>,
    ) -> Result<Self, AnimationError> {
        Self::with_width(interpolation, times, values, 1)
    }

    /// A sampler with `width` values per key (morph-target weights).
    ///
    /// Fails when there are no keys, when key times are not finite and non-decreasing, when
    /// a value is not finite, or when `values.len()` is not `keys * width` (times 3 for
    /// `CubicSpline`).
    pub fn with_width(
        interpolation: Interpolation,
        times: Vec<f32>,
        values: Vec<T>,
        width: usize,
    ) -> Result<Self, AnimationError> {
        check_times(&times)?;
        let expected = times.len() * width * interpolation.elements_per_key();
        if width == 0 || values.len() != expected {
            return Err(AnimationError::ValueCount {
                values: values.len(),
                keys: times.len(),
                width,
                interpolation,
            });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(AnimationError::NonFiniteValue { index });
        }
        Ok(Self {
            interpolation,
            times,
            values,
            width,
        })
    }

    /// The interpolation mode.
    pub fn interpolation(&self) -> Interpolation {
        self.interpolation
    }

    /// Key times in seconds, non-decreasing.
    pub fn times(&self) -> &[f32] {
        &self.times
    }

    /// The stored values (with tangents for `CubicSpline`), key after key.
    pub fn values(&self) -> &[T] {
        &self.values
    }

    /// Values per key and output (1, or the number of morph targets).
    pub fn width(&self) -> usize {
        self.width
    }

    /// The last key time: where this sampler stops changing.
    pub fn end(&self) -> f32 {
        self.times.last().copied().unwrap_or(0.0)
    }

    /// The (first) value at time `t` in seconds; for samplers of width 1.
    pub fn sample(&self, t: f64) -> T {
        self.sample_component(t, 0)
    }

    /// The values at time `t` into `out`, component `c` into `out[c]`, for
    /// `c < min(out.len(), width)`; the rest of `out` is left as it is.
    pub fn sample_into(&self, t: f64, out: &mut [T]) {
        for (c, slot) in out.iter_mut().enumerate().take(self.width) {
            *slot = self.sample_component(t, c);
        }
    }

    fn sample_component(&self, t: f64, c: usize) -> T {
        let n = self.times.len();
        if n == 1 || t <= f64::from(self.times[0]) {
            return self.value(0, c).finish();
        }
        if t >= f64::from(self.times[n - 1]) {
            return self.value(n - 1, c).finish();
        }
        // k with times[k] <= t < times[k + 1]; both ends are excluded above, so 0 <= k <= n - 2.
        let k = self
            .times
            .partition_point(|&x| f64::from(x) <= t)
            .clamp(1, n - 1)
            - 1;
        let (t0, t1) = (f64::from(self.times[k]), f64::from(self.times[k + 1]));
        let dt = t1 - t0;
        let u = (t - t0) / dt;
        match self.interpolation {
            Interpolation::Step => self.value(k, c).finish(),
            Interpolation::Linear => T::linear(self.value(k, c), self.value(k + 1, c), u),
            Interpolation::CubicSpline => self.hermite(k, c, u, dt).finish(),
        }
    }

    /// The stored value (not a tangent) of key `k`, component `c`.
    fn value(&self, k: usize, c: usize) -> T {
        let slot = (self.interpolation.elements_per_key() * k
            + usize::from(self.interpolation == Interpolation::CubicSpline))
            * self.width
            + c;
        self.values[slot]
    }

    /// Cubic Hermite between keys `k` and `k + 1` at `u` in `[0, 1)`; tangents times `dt`.
    fn hermite(&self, k: usize, c: usize, u: f64, dt: f64) -> T {
        let w = self.width;
        let p0 = self.values[(3 * k + 1) * w + c];
        let out_tangent0 = self.values[(3 * k + 2) * w + c];
        let in_tangent1 = self.values[(3 * k + 3) * w + c];
        let p1 = self.values[(3 * k + 4) * w + c];
        let (u2, u3) = (u * u, u * u * u);
        let h00 = 2.0 * u3 - 3.0 * u2 + 1.0;
        let h10 = u3 - 2.0 * u2 + u;
        let h01 = -2.0 * u3 + 3.0 * u2;
        let h11 = u3 - u2;
        p0 * h00 as f32
            + out_tangent0 * (h10 * dt) as f32
            + p1 * h01 as f32
            + in_tangent1 * (h11 * dt) as f32
    }
}

fn check_times(times: &[f32]) -> Result<(), AnimationError> {
    if times.is_empty() {
        return Err(AnimationError::NoKeys);
    }
    let mut previous = f32::NEG_INFINITY;
    for (key, &time) in times.iter().enumerate() {
        if !time.is_finite() || time < previous {
            return Err(AnimationError::KeyTimes { key, time });
        }
        previous = time;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
