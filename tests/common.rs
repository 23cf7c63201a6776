//! Shared helpers for the integration tests.
#![allow(dead_code)]

use nalgebra::Rotation3;
use tendon_joint::{Layout, Vec3};

/// A 6-tendon layout (the symmetric family with N = 6).
pub fn six_tendons() -> Layout {
    Layout::symmetric(
        0.0125,
        6,
        105f64.to_radians(),
        40f64.to_radians(),
        40f64.to_radians(),
    )
    .expect("6-tendon layout")
}

/// Rotation by a rotation vector (rad).
pub fn rotvec(v: [f64; 3]) -> Rotation3<f64> {
    Rotation3::from_scaled_axis(Vec3::new(v[0], v[1], v[2]))
}
