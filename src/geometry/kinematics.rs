//! Tendon kinematics (paper section II.A, eqs. 1-2, 4-5; Appendix I).
//!
//! All functions take the orientation as `R` (M to F). Lengths in m, angles in rad.

use crate::geometry::layout::Layout;
use crate::geometry::rotation::{angle_rate_matrix, rotation_from_angles};
use crate::Vec3;
use nalgebra::{Matrix3xX, Rotation3};

/// The geometry of one tendon at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TendonGeometry {
    /// Arc angle `phi_n` between `R I_n` and `O_n` (rad), eq. 13.
    pub phi: f64,
    /// `sin(phi_n) = |R I_n x O_n| / r^2`: 0 at a singularity (section II.B).
    pub sin_phi: f64,
    /// Arc length on the ball `L_n = r phi_n` (m), eq. 1.
    pub arc_length: f64,
    /// Unit torque direction `u_n = (R I_n x O_n)/|R I_n x O_n|` in F (zero at a singularity).
    pub direction: Vec3,
    /// `R I_n` in F (m).
    pub insertion_f: Vec3,
}

/// Geometry of tendon `n` (from 0) at orientation `rot`.
///
/// `phi_n = atan2(|R I_n x O_n|, R I_n . O_n)`, which equals the contract's
/// `acos(clamp(R I_n . O_n / r^2, -1, 1))` and keeps full precision near 0 and pi.
#[inline]
pub fn tendon_geometry(layout: &Layout, rot: &Rotation3<f64>, n: usize) -> TendonGeometry {
    let r = layout.radius();
    let o = &layout.origins()[n];
    let a = rot * layout.insertions()[n];
    let w = a.cross(o);
    let wn = w.norm();
    let phi = wn.atan2(a.dot(o));
    TendonGeometry {
        phi,
        sin_phi: wn / (r * r),
        arc_length: r * phi,
        direction: if wn > 0.0 { w / wn } else { Vec3::zeros() },
        insertion_f: a,
    }
}

/// Arc lengths `L_n = r acos(R I_n/r . O_n/r)` (m), eq. 1.
pub fn arc_lengths(layout: &Layout, rot: &Rotation3<f64>) -> Vec<f64> {
    (0..layout.len())
        .map(|n| tendon_geometry(layout, rot, n).arc_length)
        .collect()
}

/// Rest lengths `L0_n = L_n(R = identity)` (m): the paper's `Li_n`, eq. 2.
pub fn rest_lengths(layout: &Layout) -> Vec<f64> {
    arc_lengths(layout, &Rotation3::identity())
}

/// Inverse kinematics: actuator positions `h_n = L0_n - L_n(R)` (m) for inextensible tendons, eq. 2.
/// A pull is positive.
pub fn actuator_positions(layout: &Layout, rot: &Rotation3<f64>) -> Vec<f64> {
    let l0 = rest_lengths(layout);
    arc_lengths(layout, rot)
        .iter()
        .zip(&l0)
        .map(|(l, l0)| l0 - l)
        .collect()
}

/// The moment-arm matrix `A(R) = [r u_1 ... r u_N]` (3 x N, m), in F.
///
/// `tau = A t` is the torque of tensions t on the ball (normalised eq. 3; eq. 6) and
/// `dh/dt = A^T omega` while the tendons are taut (eq. 5 in terms of omega).
pub fn moment_arms(layout: &Layout, rot: &Rotation3<f64>) -> Matrix3xX<f64> {
    let r = layout.radius();
    Matrix3xX::from_iterator(
        layout.len(),
        (0..layout.len()).flat_map(|n| {
            let u = tendon_geometry(layout, rot, n).direction * r;
            [u.x, u.y, u.z]
        }),
    )
}

/// The tendon Jacobian `P(theta) = dh/dtheta = E(theta)^T A` (3 x N, m/rad), eq. 4, for the
/// contract's angles `theta = [theta1, theta2, theta3]` (rad). `dh/dt = P^T dtheta/dt` (eq. 5) and
/// `P t` are the generalised torques of tensions t conjugate to theta (eq. 6).
pub fn tendon_jacobian(layout: &Layout, theta: [f64; 3]) -> Matrix3xX<f64> {
    let rot = rotation_from_angles(theta);
    angle_rate_matrix(theta).transpose() * moment_arms(layout, &rot)
}

/// The singularity margin `min_n sin(phi_n)` (dimensionless, section II.B): 0 when some tendon's
/// origin, insertion and the centre are collinear.
pub fn singularity_margin(layout: &Layout, rot: &Rotation3<f64>) -> f64 {
    (0..layout.len())
        .map(|n| tendon_geometry(layout, rot, n).sin_phi)
        .fold(f64::INFINITY, f64::min)
}
