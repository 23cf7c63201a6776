//! Tendon mechanics (paper section II.B, eqs. 3, 5, 6; Appendix II; contract section 2).
//!
//! Tendons are unilateral linear springs: `t_n = k_n max(0, s_n)`, where the stretch
//! `s_n = h_n - (L0_n - L_n(R))` is the actuator pull beyond what the geometry takes up (eq. 2), and the
//! stiffness depends on the free length between actuator and insertion,
//! `k_n = EA / (L_route + L0_n - h_n)`.
//!
//! **Eq. 3.** The paper prints `tau_n = t_n (R I_n x O_n) / r`, whose magnitude is `r t_n sin(phi_n)`.
//! That contradicts its own Appendix II (magnitude `r t_n`) and its Jacobian (eqs. 4-6). We use the
//! normalised form `tau_n = r t_n u_n`, `u_n = (R I_n x O_n)/|R I_n x O_n|`, the one consistent with
//! virtual work (`tau . omega = t . dh/dt`, checked in the tests).

use crate::geometry::kinematics::tendon_geometry;
use crate::{Layout, Vec3};
use nalgebra::Rotation3;

/// Free length of tendon n between actuator and insertion, `L_route + L0_n - h_n` (m).
#[inline]
pub fn free_length(l_route: f64, rest_length: f64, h: f64) -> f64 {
    l_route + rest_length - h
}

/// Axial stiffness `k_n = EA / (L_route + L0_n - h_n)` (N/m); `ea` in N, lengths in m.
/// The caller guarantees a positive free length (the model checks its inputs).
#[inline]
pub fn stiffness(ea: f64, l_route: f64, rest_length: f64, h: f64) -> f64 {
    ea / free_length(l_route, rest_length, h)
}

/// Stretch `s_n = h_n - (L0_n - L_n)` (m): positive when taut, negative when slack (contract section 2).
#[inline]
pub fn stretch(h: f64, rest_length: f64, arc_length: f64) -> f64 {
    h - (rest_length - arc_length)
}

/// Unilateral tension `t_n = k_n max(0, s_n)` (N): a slack tendon carries nothing and never pushes.
#[inline]
pub fn tension(k: f64, s: f64) -> f64 {
    k * s.max(0.0)
}

/// The stretch `s` that gives tension `t` (N) when the geometric (inextensible) actuator position is
/// `h_kin` (m): the exact solution of `t = EA s / (L_route + L0 - h_kin - s)`, i.e.
/// `s = t (L_route + L0 - h_kin) / (EA + t)`. This is eq. 10 (`h_t = K^-1 t`) with the
/// length-dependent stiffness of the contract.
#[inline]
pub fn stretch_for_tension(t: f64, ea: f64, l_route: f64, rest_length: f64, h_kin: f64) -> f64 {
    t * free_length(l_route, rest_length, h_kin) / (ea + t)
}

/// Torque on the ball (N.m, in F) of tensions `t` (N) at orientation `rot`:
/// `tau = sum_n r t_n u_n = A t` (normalised eq. 3, eq. 6).
pub fn torque_from_tensions(layout: &Layout, rot: &Rotation3<f64>, tensions: &[f64]) -> Vec3 {
    let r = layout.radius();
    tensions
        .iter()
        .enumerate()
        .map(|(n, t)| tendon_geometry(layout, rot, n).direction * (r * t))
        .sum()
}

/// Tensions (N) of tendons with stiffness parameters `ea` (N), `l_route` (m) at actuator positions
/// `h` (m) and orientation `rot`. Slack tendons give exactly 0.
pub fn tensions(
    layout: &Layout,
    rot: &Rotation3<f64>,
    ea: f64,
    l_route: f64,
    h: &[f64],
) -> Vec<f64> {
    let l0 = crate::geometry::kinematics::rest_lengths(layout);
    (0..layout.len())
        .map(|n| {
            let g = tendon_geometry(layout, rot, n);
            let k = stiffness(ea, l_route, l0[n], h[n]);
            tension(k, stretch(h[n], l0[n], g.arc_length))
        })
        .collect()
}
