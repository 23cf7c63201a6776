//! Orientation conventions of the contract (section 1).
//!
//! `R` maps the moving frame M to the fixed frame F. The people-facing angles are
//! theta3 about x (roll), theta1 about y and theta2 about z, all about FIXED axes and applied x first:
//! `R = Rz(theta2) * Ry(theta1) * Rx(theta3)`. Angles are always given as `[theta1, theta2, theta3]` (rad).
//! Quaternions are `(w, x, y, z)` and are reported with `w >= 0`.

use crate::{Mat3, Vec3};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion};

/// The rotation `R = Rz(theta2) Ry(theta1) Rx(theta3)` for `theta = [theta1, theta2, theta3]` (rad).
pub fn rotation_from_angles(theta: [f64; 3]) -> Rotation3<f64> {
    // nalgebra's from_euler_angles(roll, pitch, yaw) is Rz(yaw) Ry(pitch) Rx(roll).
    Rotation3::from_euler_angles(theta[2], theta[0], theta[1])
}

/// The angles `[theta1, theta2, theta3]` (rad) of a rotation; theta1 is in [-pi/2, pi/2], the others in (-pi, pi].
pub fn angles_from_rotation(rot: &Rotation3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = rot.euler_angles();
    [pitch, yaw, roll]
}

/// The unit quaternion of `theta = [theta1, theta2, theta3]` (rad), with `w >= 0`.
pub fn quaternion_from_angles(theta: [f64; 3]) -> UnitQuaternion<f64> {
    canonical(UnitQuaternion::from_euler_angles(
        theta[2], theta[0], theta[1],
    ))
}

/// The angles `[theta1, theta2, theta3]` (rad) of a unit quaternion.
pub fn angles_from_quaternion(q: &UnitQuaternion<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = q.euler_angles();
    [pitch, yaw, roll]
}

/// The same rotation with `w >= 0` (the contract's reporting convention).
pub fn canonical(q: UnitQuaternion<f64>) -> UnitQuaternion<f64> {
    if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    }
}

/// `[w, x, y, z]` of a unit quaternion, with `w >= 0`.
pub fn quaternion_wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = canonical(*q);
    [c.w, c.i, c.j, c.k]
}

/// A unit quaternion from `[w, x, y, z]`; `None` when the norm is zero or a component is not finite.
pub fn quaternion_from_wxyz(wxyz: [f64; 4]) -> Option<UnitQuaternion<f64>> {
    let q = Quaternion::new(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
    let n = q.norm();
    if !n.is_finite() || n == 0.0 {
        return None;
    }
    Some(UnitQuaternion::new_normalize(q))
}

/// `E(theta)`, with `omega = E(theta) dtheta/dt` (omega in F, theta = `[theta1, theta2, theta3]`).
///
/// From `R = Rz(theta2) Ry(theta1) Rx(theta3)`: `omega = z theta2' + Rz(theta2) y theta1' + Rz(theta2) Ry(theta1) x theta3'`.
/// Singular where `cos(theta1) = 0` (gimbal lock of the display angles only; the simulation never
/// integrates angles). Used for `P = E^T A` (eq. 4).
pub fn angle_rate_matrix(theta: [f64; 3]) -> Mat3 {
    let (s1, c1) = theta[0].sin_cos();
    let (s2, c2) = theta[1].sin_cos();
    Mat3::from_columns(&[
        Vec3::new(-s2, c2, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(c1 * c2, c1 * s2, -s1),
    ])
}

/// The skew-symmetric matrix `[v]x` with `[v]x w = v x w`.
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The rotation angle (rad, in [0, pi]) between two orientations.
pub fn angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convention_matches_the_contract() {
        let t = [0.3, -0.2, 0.5];
        let r = rotation_from_angles(t);
        let rz = Rotation3::from_axis_angle(&Vec3::z_axis(), t[1]);
        let ry = Rotation3::from_axis_angle(&Vec3::y_axis(), t[0]);
        let rx = Rotation3::from_axis_angle(&Vec3::x_axis(), t[2]);
        let expect = rz * ry * rx;
        assert!((r.matrix() - expect.matrix()).norm() < 1e-14);
        let back = angles_from_rotation(&r);
        for i in 0..3 {
            assert!((back[i] - t[i]).abs() < 1e-13);
        }
        let q = quaternion_from_angles(t);
        assert!(q.w >= 0.0);
        assert!((q.to_rotation_matrix().matrix() - expect.matrix()).norm() < 1e-14);
        let tq = angles_from_quaternion(&q);
        for i in 0..3 {
            assert!((tq[i] - t[i]).abs() < 1e-13);
        }
    }

    #[test]
    fn angle_rate_matrix_matches_finite_differences() {
        let t = [0.4, -0.7, 1.1];
        let dt = [0.2, -0.5, 0.9];
        let eps = 1e-6;
        let tp: Vec<f64> = (0..3).map(|i| t[i] + eps * dt[i]).collect();
        let tm: Vec<f64> = (0..3).map(|i| t[i] - eps * dt[i]).collect();
        let rp = rotation_from_angles([tp[0], tp[1], tp[2]]);
        let rm = rotation_from_angles([tm[0], tm[1], tm[2]]);
        let r = rotation_from_angles(t);
        // dR/dt R^T = [omega]x
        let w = (rp.matrix() - rm.matrix()) / (2.0 * eps) * r.matrix().transpose();
        let omega = Vec3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        let e = angle_rate_matrix(t) * Vec3::new(dt[0], dt[1], dt[2]);
        assert!((omega - e).norm() < 1e-8, "{omega} vs {e}");
    }
}
