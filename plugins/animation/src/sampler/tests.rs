use std::f32::consts::FRAC_PI_2;

use glam::{Quat, Vec3};

use super::*;
use crate::{AnimationLibrary, ClipInfo, wrap_time};

fn vec3s(values: &[[f32; 3]]) -> Vec<Vec3> {
    values.iter().map(|&v| Vec3::from(v)).collect()
}

#[test]
fn linear_translation_between_keys() {
    let s = Sampler::new(
        Interpolation::Linear,
        vec![0.0, 1.0, 3.0],
        vec3s(&[[0.0; 3], [2.0, 0.0, 0.0], [2.0, 4.0, 0.0]]),
    )
    .unwrap();
    assert_eq!(s.sample(0.5), Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(s.sample(2.0), Vec3::new(2.0, 2.0, 0.0));
    assert_eq!(s.sample(1.0), Vec3::new(2.0, 0.0, 0.0), "exactly on a key");
}

#[test]
fn slerp_takes_the_shortest_path_across_a_sign_flip() {
    let quarter = Quat::from_rotation_z(FRAC_PI_2);
    // -quarter is the same rotation; the short way from identity is still +45 degrees at u = 0.5.
    let s = Sampler::new(
        Interpolation::Linear,
        vec![0.0, 1.0],
        vec![Quat::IDENTITY, -quarter],
    )
    .unwrap();
    let mid = s.sample(0.5);
    let x = mid * Vec3::X;
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert!(x.abs_diff_eq(Vec3::new(h, h, 0.0), 1e-6), "{x}");
    assert!((mid.length() - 1.0).abs() < 1e-6);
    let third = s.sample(1.0 / 3.0) * Vec3::X;
    let a = std::f32::consts::PI / 6.0;
    assert!(
        third.abs_diff_eq(Vec3::new(a.cos(), a.sin(), 0.0), 1e-6),
        "slerp is uniform in angle"
    );
}

#[test]
fn slerp_of_equal_keys_is_that_key() {
    let q = Quat::from_rotation_y(0.3);
    assert!(slerp(q, q, 0.4).abs_diff_eq(q, 1e-7));
    assert!(slerp(q, -q, 0.4).abs_diff_eq(q, 1e-7));
}

#[test]
fn step_holds_the_previous_key() {
    let s = Sampler::new(
        Interpolation::Step,
        vec![0.0, 1.0, 2.0],
        vec3s(&[[1.0; 3], [2.0; 3], [3.0; 3]]),
    )
    .unwrap();
    assert_eq!(s.sample(0.999), Vec3::splat(1.0));
    assert_eq!(s.sample(1.0), Vec3::splat(2.0));
    assert_eq!(s.sample(1.5), Vec3::splat(2.0));
    assert_eq!(s.sample(2.5), Vec3::splat(3.0));
}

#[test]
fn key_times_are_compared_in_f64() {
    // 1/30 rounds up in f32: frame 1 at 30 fps lies just before this key, as in an f64 reference.
    let key = (1.0f64 / 30.0) as f32;
    assert!(f64::from(key) > 1.0 / 30.0);
    let s = Sampler::new(Interpolation::Step, vec![0.0, key], vec![0.0f32, 1.0]).unwrap();
    assert_eq!(s.sample(1.0 / 30.0), 0.0);
}

/// Two keys at t = 1 and t = 3 with tangents; see `cubic_spline_matches_hand_computed_hermite`.
fn cubic() -> Sampler<Vec3> {
    Sampler::new(
        Interpolation::CubicSpline,
        vec![1.0, 3.0],
        vec3s(&[
            [9.0, 9.0, 9.0],  // in-tangent of key 0 (never used)
            [0.0, 2.0, 0.0],  // value 0
            [1.0, 0.0, 0.0],  // out-tangent 0
            [2.0, -4.0, 0.0], // in-tangent 1
            [1.0, 2.0, 0.0],  // value 1
            [7.0, 7.0, 7.0],  // out-tangent of the last key (never used)
        ]),
    )
    .unwrap()
}

#[test]
fn cubic_spline_matches_hand_computed_hermite() {
    let s = cubic();
    // u = 0.5: h00 = h01 = 0.5, h10 = 0.125, h11 = -0.125; tangents scale by dt = 2.
    // x = 0.125 * 2 * 1 + 0.5 * 1 - 0.125 * 2 * 2 = 0.25; y = 0.5 * 2 + 0.5 * 2 + 0.125 * 2 * 4 = 3.
    assert!(s.sample(2.0).abs_diff_eq(Vec3::new(0.25, 3.0, 0.0), 1e-6));
    // u = 0.25: h00 = 0.84375, h10 = 0.140625, h01 = 0.15625, h11 = -0.046875.
    // y = 0.84375 * 2 + 0.15625 * 2 + 0.046875 * 2 * 4 = 2.375.
    assert!(s.sample(1.5).abs_diff_eq(Vec3::new(0.25, 2.375, 0.0), 1e-6));
    assert_eq!(s.sample(1.0), Vec3::new(0.0, 2.0, 0.0));
}

#[test]
fn cubic_spline_rotation_is_normalised() {
    let (a, b) = (Quat::IDENTITY, Quat::from_rotation_x(1.0));
    let tangent = Quat::from_xyzw(0.3, 0.0, 0.0, 0.0);
    let s = Sampler::new(
        Interpolation::CubicSpline,
        vec![0.0, 1.0],
        vec![tangent, a, tangent, tangent, b, tangent],
    )
    .unwrap();
    assert!((s.sample(0.4).length() - 1.0).abs() < 1e-6);
}

#[test]
fn samplers_clamp_outside_their_keys() {
    let s = cubic();
    assert_eq!(
        s.sample(0.0),
        Vec3::new(0.0, 2.0, 0.0),
        "before the first key: value 0"
    );
    assert_eq!(s.sample(-1.0), Vec3::new(0.0, 2.0, 0.0));
    assert_eq!(
        s.sample(10.0),
        Vec3::new(1.0, 2.0, 0.0),
        "after the last key: last value"
    );
    let linear = Sampler::new(Interpolation::Linear, vec![0.5], vec![Vec3::X]).unwrap();
    assert_eq!(linear.sample(0.0), Vec3::X, "one key: constant");
    assert_eq!(linear.sample(9.0), Vec3::X);
}

#[test]
fn weights_sample_every_target() {
    let s = Sampler::with_width(
        Interpolation::Linear,
        vec![0.0, 1.0],
        vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
        3,
    )
    .unwrap();
    let mut out = [9.0; 4];
    s.sample_into(0.25, &mut out);
    assert_eq!(
        out,
        [0.25, 0.75, 0.25, 9.0],
        "a fourth weight is not animated"
    );
    let mut short = [0.0; 2];
    s.sample_into(1.0, &mut short);
    assert_eq!(short, [1.0, 0.0]);
}

#[test]
fn bad_samplers_are_rejected() {
    let none = Sampler::<f32>::new(Interpolation::Linear, vec![], vec![]);
    assert_eq!(none, Err(AnimationError::NoKeys));
    let unsorted = Sampler::new(Interpolation::Linear, vec![1.0, 0.5], vec![0.0f32, 1.0]);
    assert!(matches!(
        unsorted,
        Err(AnimationError::KeyTimes { key: 1, .. })
    ));
    let nan = Sampler::new(
        Interpolation::Linear,
        vec![0.0, f32::NAN],
        vec![0.0f32, 1.0],
    );
    assert!(matches!(nan, Err(AnimationError::KeyTimes { key: 1, .. })));
    let short = Sampler::new(Interpolation::CubicSpline, vec![0.0, 1.0], vec![0.0f32; 4]);
    assert!(matches!(short, Err(AnimationError::ValueCount { .. })));
    let value = Sampler::new(Interpolation::Step, vec![0.0], vec![Vec3::INFINITY]);
    assert_eq!(value, Err(AnimationError::NonFiniteValue { index: 0 }));
}

#[test]
fn time_wraps_at_the_longest_playing_clip() {
    assert_eq!(wrap_time(2.5, 2.0), 0.5);
    assert_eq!(wrap_time(2.0, 2.0), 0.0);
    assert_eq!(wrap_time(7.0, 0.0), 0.0, "no duration: t = 0");
    let library = AnimationLibrary::new(vec![
        ClipInfo {
            name: "a".into(),
            duration: 1.5,
        },
        ClipInfo {
            name: "b".into(),
            duration: 3.0,
        },
    ]);
    assert_eq!(library.duration(), 3.0);
    assert_eq!(library.time_at(5.0), 2.0);
    let mut only_a = library.clone();
    only_a.select("0").unwrap();
    assert_eq!(
        only_a.time_at(5.0),
        0.5,
        "wrapped at the playing clip's end"
    );
    assert!(!only_a.plays(1));
    let err = only_a.select("c").unwrap_err().to_string();
    assert!(err.contains("0 \"a\", 1 \"b\""), "{err}");
}
