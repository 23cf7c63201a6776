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
    // an unstable equilibrium (a saddle of the potential, such as two opposed tendons taut and
    // the others slack) is left along its most unstable direction and settled from, once
    let mut escaped = false;
    loop {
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
            let step = damped_step(&jtj, &rhs, &mut mu, 0.5, &q, |q_new, _| {
                let next = residual_and_jacobian(model, &q_new.to_rotation_matrix(), h, tau_ext);
                (next.0.norm() < f.norm()).then_some(next)
            });
            if let Some((q_new, next)) = step {
                q = q_new;
                (f, jac, ts) = next;
            } else {
                // no step lowers |residual|: a stationary point of |f|^2 that is not an equilibrium
                // (a tendon slack where the ball must turn on to take it up). Settle as the rig would:
                // down the potential energy, then on by Newton steps
                let budget = opts.max_iterations.saturating_sub(iterations);
                let settled = settle(model, q, h, tau_ext, budget);
                let Some((q_new, used)) = settled else {
                    return Err(StaticsError::NotConverged {
                        iterations,
                        residual: f.norm(),
                    });
                };
                iterations += used;
                q = q_new;
                (f, jac, ts) = residual_and_jacobian(model, &q.to_rotation_matrix(), h, tau_ext);
                mu = 1e-6 * (jac.norm() + 1e-12);
            }
        }
        if escaped || stable(&-jac) {
            break;
        }
        escaped = true;
        let Some((q_new, used)) = escape(
            model,
            q,
            &jac,
            h,
            tau_ext,
            opts.max_iterations.saturating_sub(iterations),
        ) else {
            break;
        };
        iterations += used;
        q = q_new;
        (f, jac, ts) = residual_and_jacobian(model, &q.to_rotation_matrix(), h, tau_ext);
        mu = 1e-6 * (jac.norm() + 1e-12);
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

/// The first of up to 40 damped steps from `q` that `better` takes (it is given the new
/// orientation and the step, and says what it found there): `(a + mu I) delta = rhs`, capped at
/// `cap` rad, `mu` raised tenfold after each refusal (or a failed factorisation) and lowered
/// tenfold after the step taken. `None` when none was taken.
fn damped_step<T>(
    a: &Mat3,
    rhs: &Vec3,
    mu: &mut f64,
    cap: f64,
    q: &UnitQuaternion<f64>,
    mut better: impl FnMut(&UnitQuaternion<f64>, &Vec3) -> Option<T>,
) -> Option<(UnitQuaternion<f64>, T)> {
    for _ in 0..40 {
        let m = a + Mat3::identity() * *mu;
        let Some(mut delta) = m.cholesky().map(|c| c.solve(rhs)) else {
            *mu *= 10.0;
            continue;
        };
        let dn = delta.norm();
        if dn > cap {
            delta *= cap / dn;
        }
        let q_new = UnitQuaternion::from_scaled_axis(delta) * q;
        if let Some(found) = better(&q_new, &delta) {
            *mu = (*mu / 10.0).max(1e-300);
            return Some((q_new, found));
        }
        *mu *= 10.0;
    }
    None
}

/// The potential energy (J) at `rot` up to a constant, with actuator positions `h`: the tendons'
/// elastic `sum 0.5 k_n max(0, s_n)^2` and the link's `-m g . (R c)` (the part of
/// [`Model::energy`] that does not move).
pub(crate) fn potential(model: &Model, rot: &Rotation3<f64>, h: &[f64]) -> f64 {
    let p = model.params();
    let layout = model.layout();
    let l0 = model.rest_lengths();
    let elastic: f64 = (0..layout.len())
        .map(|n| {
            let k = stiffness(p.ea, p.l_route, l0[n], h[n]);
            let s = stretch(h[n], l0[n], tendon_geometry(layout, rot, n).arc_length).max(0.0);
            0.5 * k * s * s
        })
        .sum();
    elastic - (p.gravity * p.link_mass).dot(&(rot * p.com))
}

/// Steps from `q` down the potential energy, the external torque's work `tau_ext . delta` taken
/// off (the rig settling with `h` held), with `(K + mu I) delta = f`, `K` the symmetric part of
/// the tangent stiffness (a large `mu` makes it a short step along the torque), each step taken
/// only where it lowers the energy, until `|f|` has fallen below a thousandth of where it
/// stalled with a stable tangent stiffness there (not near a saddle, where Newton's steps would
/// go on to an unstable equilibrium), or the energy stops falling; at most `budget` steps.
/// Returns the orientation and the steps taken, or `None` when no step lowered the energy.
fn settle(
    model: &Model,
    mut q: UnitQuaternion<f64>,
    h: &[f64],
    tau_ext: &Vec3,
    budget: usize,
) -> Option<(UnitQuaternion<f64>, usize)> {
    let (mut f, mut jac, _) = residual_and_jacobian(model, &q.to_rotation_matrix(), h, tau_ext);
    let stalled = f.norm();
    let mut e = potential(model, &q.to_rotation_matrix(), h);
    let mut mu = jac.norm() + 1e-12;
    let mut steps = 0;
    while steps < budget && !(f.norm() <= 1e-3 * stalled && stable(&-jac)) {
        let k = -(jac + jac.transpose()) * 0.5;
        let step = damped_step(&k, &f, &mut mu, 0.1, &q, |q_new, delta| {
            let e_new = potential(model, &q_new.to_rotation_matrix(), h);
            (e_new - tau_ext.dot(delta) < e).then_some(e_new)
        });
        let Some((q_new, e_new)) = step else {
            break;
        };
        q = q_new;
        e = e_new;
        (f, jac, _) = residual_and_jacobian(model, &q.to_rotation_matrix(), h, tau_ext);
        steps += 1;
    }
    (steps > 0).then_some((q, steps))
}

/// From an equilibrium `q` whose tangent stiffness `-jac` is not stable: a small turn (1 mrad)
/// along the eigenvector of the stiffness's symmetric part with the lowest eigenvalue, the way
/// the energy falls, then [`settle`]. `None` when neither way lowers the energy.
fn escape(
    model: &Model,
    q: UnitQuaternion<f64>,
    jac: &Mat3,
    h: &[f64],
    tau_ext: &Vec3,
    budget: usize,
) -> Option<(UnitQuaternion<f64>, usize)> {
    let eig = (-(jac + jac.transpose()) * 0.5).symmetric_eigen();
    let v = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
    let e0 = potential(model, &q.to_rotation_matrix(), h);
    let (e, turned) = [1e-3, -1e-3]
        .iter()
        .map(|a| {
            let turned = UnitQuaternion::from_scaled_axis(v * *a) * q;
            let e = potential(model, &turned.to_rotation_matrix(), h) - tau_ext.dot(&(v * *a));
            (e, turned)
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    if e.partial_cmp(&e0) != Some(std::cmp::Ordering::Less) {
        return None;
    }
    settle(model, turned, h, tau_ext, budget.saturating_sub(1)).map(|(q, n)| (q, n + 1))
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
