//! Where a tracker's frames sit relative to the joint's ([`Registration`]): the tracker reports
//! `A R B` for the joint's orientation `R` (M in F, contract section 2), with `A` the base
//! registration (F as the tracker's base body sees it) and `B` the marker registration (the
//! tracker's end-effector body in M).

use crate::geometry::rotation::{angles_from_quaternion, quaternion_wxyz};
use crate::Vec3;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

/// The rotations between a tracker's frames and the joint's, each a rotation vector (axis times
/// angle, rad; the identity when zero). The tracker reports [`Registration::seen`]`(R) = A R B`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Registration {
    /// `A`: the rotation from F to the tracker's base frame, rad.
    pub base: [f64; 3],
    /// `B`: the rotation from the tracker's marker frame to M, rad.
    pub marker: [f64; 3],
}

impl Registration {
    /// The tracker's frames are the joint's.
    pub const IDENTITY: Registration = Registration {
        base: [0.0; 3],
        marker: [0.0; 3],
    };

    /// Whether both rotations are the identity.
    pub fn is_identity(&self) -> bool {
        *self == Registration::IDENTITY
    }

    /// `A`.
    pub fn base_rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(Vec3::from(self.base))
    }

    /// `B`.
    pub fn marker_rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_scaled_axis(Vec3::from(self.marker))
    }

    /// What the tracker reports for the joint's orientation `q`: `A q B`.
    pub fn seen(&self, q: &UnitQuaternion<f64>) -> UnitQuaternion<f64> {
        if self.is_identity() {
            return *q;
        }
        self.base_rotation() * q * self.marker_rotation()
    }

    /// A prediction's angles and quaternion (`[w, x, y, z]`, contract section 1) as the tracker
    /// reports them: those of `A q B` (w >= 0). The identity gives them back unchanged, so a twin
    /// without a registration compares exactly the joint's outputs.
    pub fn seen_outputs(&self, theta: [f64; 3], q: [f64; 4]) -> ([f64; 3], [f64; 4]) {
        if self.is_identity() {
            return (theta, q);
        }
        let joint = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
        let seen = self.seen(&joint);
        (angles_from_quaternion(&seen), quaternion_wxyz(&seen))
    }

    /// A registration from the two rotations (their rotation vectors, each of angle <= pi).
    pub fn from_rotations(base: &UnitQuaternion<f64>, marker: &UnitQuaternion<f64>) -> Self {
        Registration {
            base: base.scaled_axis().into(),
            marker: marker.scaled_axis().into(),
        }
    }

    /// The first component that is not finite or whose rotation is beyond pi rad, named
    /// (`registration.base[2]`), with its value and why.
    pub fn invalid(&self) -> Option<(String, f64, &'static str)> {
        for (name, v) in [("base", self.base), ("marker", self.marker)] {
            for (i, x) in v.iter().enumerate() {
                if !x.is_finite() {
                    return Some((
                        format!("registration.{name}[{i}]"),
                        *x,
                        "must be finite (rad)",
                    ));
                }
            }
            let angle = Vec3::from(v).norm();
            if angle > std::f64::consts::PI {
                return Some((
                    format!("registration.{name}"),
                    angle,
                    "a rotation vector's angle must be at most pi rad",
                ));
            }
        }
        None
    }
}

/// The rotation `Q` that best carries the points `from` onto `to` (least squares, Kabsch's
/// method through the SVD of `sum from_n to_n^T`; a proper rotation).
pub fn best_rotation(from: &[Vec3], to: &[Vec3]) -> UnitQuaternion<f64> {
    let h: Matrix3<f64> = from
        .iter()
        .zip(to)
        .map(|(a, b)| a * b.transpose())
        .fold(Matrix3::zeros(), |s, m| s + m);
    let svd = h.svd(true, true);
    let (u, v_t) = (
        svd.u.expect("U was asked for"),
        svd.v_t.expect("V^T was asked for"),
    );
    let v = v_t.transpose();
    let d = (v * u.transpose()).determinant().signum();
    let q = v * Matrix3::from_diagonal(&Vec3::new(1.0, 1.0, d)) * u.transpose();
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(q))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seen_composes_base_joint_and_marker() {
        let reg = Registration {
            base: [0.01, -0.02, 0.03],
            marker: [-0.04, 0.0, 0.02],
        };
        let q = UnitQuaternion::from_euler_angles(0.2, -0.1, 0.3);
        let a = UnitQuaternion::from_scaled_axis(Vec3::new(0.01, -0.02, 0.03));
        let b = UnitQuaternion::from_scaled_axis(Vec3::new(-0.04, 0.0, 0.02));
        assert!(reg.seen(&q).angle_to(&(a * q * b)) < 1e-15);
        assert_eq!(Registration::IDENTITY.seen(&q), q);
        // as outputs: the angles of A q B, and the identity gives its input back bit for bit
        let wxyz = [q.w, q.i, q.j, q.k];
        let (theta, seen) = reg.seen_outputs([9.0, 9.0, 9.0], wxyz);
        let want = crate::geometry::rotation::canonical(a * q * b);
        assert!(seen[0] >= 0.0);
        for (s, w) in seen.iter().zip([want.w, want.i, want.j, want.k]) {
            assert!((s - w).abs() < 1e-15);
        }
        let (roll, pitch, yaw) = (a * q * b).euler_angles();
        for (t, w) in theta.iter().zip([pitch, yaw, roll]) {
            assert!((t - w).abs() < 1e-14);
        }
        let out = Registration::IDENTITY.seen_outputs([9.0, 8.0, 7.0], wxyz);
        assert_eq!(out, ([9.0, 8.0, 7.0], wxyz));
        let back = Registration::from_rotations(&a, &b);
        for i in 0..3 {
            assert!((back.base[i] - reg.base[i]).abs() < 1e-15);
            assert!((back.marker[i] - reg.marker[i]).abs() < 1e-15);
        }
    }

    #[test]
    fn best_rotation_recovers_a_rotation_and_is_least_squares() {
        let pts = [
            Vec3::new(1.0, 0.2, 0.1),
            Vec3::new(-0.3, 1.0, 0.4),
            Vec3::new(0.2, -0.5, 1.0),
            Vec3::new(-0.7, -0.6, -0.2),
        ];
        let q = UnitQuaternion::from_scaled_axis(Vec3::new(0.3, -0.2, 0.5));
        let moved: Vec<Vec3> = pts.iter().map(|p| q * p).collect();
        assert!(best_rotation(&pts, &moved).angle_to(&q) < 1e-12);
        // with noise, no nearby rotation fits better
        let noisy: Vec<Vec3> = moved
            .iter()
            .enumerate()
            .map(|(i, p)| p + Vec3::new(0.01 * i as f64, -0.02, 0.015 * (i % 2) as f64))
            .collect();
        let best = best_rotation(&pts, &noisy);
        let cost = |r: &UnitQuaternion<f64>| -> f64 {
            pts.iter()
                .zip(&noisy)
                .map(|(a, b)| (r * a - b).norm_squared())
                .sum()
        };
        for axis in [Vec3::x(), Vec3::y(), Vec3::z()] {
            for s in [-1e-3, 1e-3] {
                let near = UnitQuaternion::from_scaled_axis(axis * s) * best;
                assert!(cost(&near) > cost(&best));
            }
        }
    }
}
