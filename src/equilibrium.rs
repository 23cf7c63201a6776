//! Static forward kinematics (paper section II.A: "no closed form exists"): the equilibrium
//! orientation and tensions of the joint for given actuator positions and external torque, with the
//! model's tendon stiffness and gravity load. It lives above [`crate::model`] because it needs the
//! model's parameters; the pose-only statics (eqs. 8-10) are [`crate::statics`].

use crate::geometry::kinematics::tendon_geometry;
use crate::geometry::rotation::{angles_from_quaternion, canonical, skew};
use crate::mechanics::{free_length, stiffness, stretch, tension};
use crate::model::Model;
use crate::statics::StaticsError;
use crate::{Mat3, Vec3};
use nalgebra::{Rotation3, UnitQuaternion};

/// Options of [`static_forward_kinematics`].
#[derive(Debug, Clone, Copy)]
pub struct FkOptions {
    /// Converged when the residual torque is below this (N.m).
    pub torque_tolerance: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// Starting orientation (identity when `None`).
    pub initial: Option<UnitQuaternion<f64>>,
}

impl Default for FkOptions {
    fn default() -> Self {
        FkOptions {
            torque_tolerance: 1e-12,
            max_iterations: 200,
            initial: None,
        }
    }
}

/// A static equilibrium.
#[derive(Debug, Clone, PartialEq)]
pub struct Equilibrium {
    /// Orientation (M to F), `w >= 0`.
    pub q: UnitQuaternion<f64>,
    /// Its angles `[theta1, theta2, theta3]` (rad).
    pub theta: [f64; 3],
    /// Tendon tensions (N).
    pub tensions: Vec<f64>,
    /// Which tendons are slack (`s_n <= 0`, zero tension).
    pub slack: Vec<bool>,
    /// Final residual torque `|A t + tau_ext + tau_g|` (N.m).
    pub residual: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// The residual torque `A t + tau_ext + tau_g` (N.m, F) at `rot` and its derivative with respect to a
/// rotation increment `delta` in F (`R <- exp([delta]x) R`), N.m/rad.
fn residual_and_jacobian(
    model: &Model,
    rot: &Rotation3<f64>,
    h: &[f64],
    tau_ext: &Vec3,
) -> (Vec3, Mat3, Vec<f64>) {
    let p = model.params();
    let layout = model.layout();
    let r = layout.radius();
    let l0 = model.rest_lengths();
    let mut f = *tau_ext;
    let mut jac = Mat3::zeros();
    let mut ts = Vec::with_capacity(layout.len());
    for n in 0..layout.len() {
        let g = tendon_geometry(layout, rot, n);
        let k = stiffness(p.ea, p.l_route, l0[n], h[n]);
        let s = stretch(h[n], l0[n], g.arc_length);
        let t = tension(k, s);
        ts.push(t);
        if s > 0.0 {
            let u = g.direction;
            f += u * (r * t);
            let wn = g.sin_phi * r * r;
            let o = layout.origins()[n];
            let du = (Mat3::identity() - u * u.transpose()) * skew(&o) * skew(&g.insertion_f) / wn;
            jac += -(u * u.transpose()) * (k * r * r) + du * (r * t);
        }
    }
    let mg = p.gravity * p.link_mass;
    let rc = rot * p.com;
    f += rc.cross(&mg);
    jac += skew(&mg) * skew(&rc);
    (f, jac, ts)
}

/// Static forward kinematics: the equilibrium orientation and tensions for actuator positions `h`
/// (m) and an external torque `tau_ext` (N.m, F), with the model's gravity load.
///
/// The paper notes that no closed form exists (section II.A). This solves `A(R) t(R) + tau_ext +
/// tau_g(R) = 0` on SO(3) by Levenberg-Marquardt-damped Newton steps with the analytic tangent
/// stiffness, then checks that the equilibrium is stable. It never returns a wrong pose: without
/// convergence, or at an unstable equilibrium, it returns an error.
pub fn static_forward_kinematics(
    model: &Model,
    h: &[f64],
    tau_ext: &Vec3,
    opts: &FkOptions,
) -> Result<Equilibrium, StaticsError> {
    let layout = model.layout();
    if h.len() != layout.len() {
        return Err(StaticsError::WrongLength {
            expected: layout.len(),
            got: h.len(),
        });
    }
    for (i, v) in h.iter().enumerate() {
        if !v.is_finite() {
            return Err(StaticsError::NotFinite {
                name: format!("h{}", i + 1),
                value: *v,
            });
        }
        let free = free_length(model.params().l_route, model.rest_lengths()[i], *v);
        if free <= 0.0 {
            return Err(StaticsError::NoFreeLength {
                tendon: i + 1,
                h: *v,
                free,
            });
        }
    }
    for (name, v) in ["tau_ext_x", "tau_ext_y", "tau_ext_z"]
        .iter()
        .zip(tau_ext.iter())
    {
        if !v.is_finite() {
            return Err(StaticsError::NotFinite {
                name: name.to_string(),
                value: *v,
            });
        }
    }
    let mut q = opts.initial.unwrap_or_else(UnitQuaternion::identity);
    let (mut f, mut jac, mut ts) =
        residual_and_jacobian(model, &q.to_rotation_matrix(), h, tau_ext);
    let mut mu = 1e-6 * (jac.norm() + 1e-12);
    let mut iterations = 0;
    while f.norm() > opts.torque_tolerance {
        if iterations >= opts.max_iterations {
            return Err(StaticsError::NotConverged {
                iterations,
                residual: f.norm(),
            });
        }
        iterations += 1;
        // Levenberg-Marquardt: (J^T J + mu I) delta = -J^T f
        if !(jac.iter().all(|v| v.is_finite()) && f.iter().all(|v| v.is_finite())) {
            return Err(StaticsError::NotConverged {
                iterations,
                residual: f.norm(),
            });
        }
        let jtj = jac.transpose() * jac;
        let rhs = -(jac.transpose() * f);
        let mut accepted = false;
        for _ in 0..40 {
            let m = jtj + Mat3::identity() * mu;
            let Some(mut delta) = m.cholesky().map(|c| c.solve(&rhs)) else {
                mu *= 10.0;
                continue;
            };
            let dn = delta.norm();
            if dn > 0.5 {
                delta *= 0.5 / dn;
            }
            let q_new = UnitQuaternion::from_scaled_axis(delta) * q;
            let rot_new = q_new.to_rotation_matrix();
            let (f_new, jac_new, ts_new) = residual_and_jacobian(model, &rot_new, h, tau_ext);
            if f_new.norm() < f.norm() {
                q = q_new;
                f = f_new;
                jac = jac_new;
                ts = ts_new;
                mu = (mu / 10.0).max(1e-300);
                accepted = true;
                break;
            }
            mu *= 10.0;
        }
        if !accepted {
            return Err(StaticsError::NotConverged {
                iterations,
                residual: f.norm(),
            });
        }
    }
    // Stability: every eigenvalue of the tangent stiffness K = -df/ddelta has a positive real part.
    // By Routh-Hurwitz on det(lambda I + K) = lambda^3 + c2 lambda^2 + c1 lambda + c0 (exact for 3x3,
    // no iteration): c2 = tr K, c1 = sum of principal 2x2 minors, c0 = det K, all > 0 and c2 c1 > c0.
    let k = -jac;
    let slack: Vec<bool> = ts.iter().map(|t| *t <= 0.0).collect();
    let taut = slack.iter().filter(|s| !**s).count();
    if !stable(&k) {
        return Err(StaticsError::Unstable { taut });
    }
    let q = canonical(q);
    Ok(Equilibrium {
        theta: angles_from_quaternion(&q),
        q,
        tensions: ts,
        slack,
        residual: f.norm(),
        iterations,
    })
}

/// Routh-Hurwitz: every eigenvalue of the 3x3 matrix `k` has a real part > 0 (with a relative margin).
fn stable(k: &Mat3) -> bool {
    if !k.iter().all(|v| v.is_finite()) {
        return false;
    }
    let scale = k.norm();
    if scale == 0.0 {
        return false;
    }
    let k = k / scale;
    let c2 = k.trace();
    let c1 = k[(0, 0)] * k[(1, 1)] - k[(0, 1)] * k[(1, 0)] + k[(0, 0)] * k[(2, 2)]
        - k[(0, 2)] * k[(2, 0)]
        + k[(1, 1)] * k[(2, 2)]
        - k[(1, 2)] * k[(2, 1)];
    let c0 = k.determinant();
    let eps = 1e-12;
    c2 > eps && c1 > eps && c0 > eps && c2 * c1 - c0 > eps
}
