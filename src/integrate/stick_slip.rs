//! The integrator with ball-socket dry friction: stick and slip as events, smooth sliding between
//! them. Used whenever the model's friction is on, whatever [`crate::model::Method`] says.

use super::adaptive::{keep_going, Crossings};
use super::controller::{error_norm, DOPRI5_CONTROL, ERR_PREV_MIN, RODAS4_CONTROL};
use super::dopri5::dopri_step;
use super::report::StepReport;
use super::rodas4::rodas_step;
use super::system::{time_derivative, Eq7, Sliding, System};
use crate::dynamics::inputs::Excite;
use crate::dynamics::jacobian::Jacobian;
use crate::dynamics::state::StateVector;
use crate::dynamics::StepError;
use crate::model::Tolerance;
use crate::{Mat3, Vec3};

/// While stuck under a time-varying signal (`Model::advance`), the stick condition is checked at
/// this interval (s) and the breakaway time then bisected.
pub const STICK_SCAN: f64 = 1e-3;

/// While sliding, a step of length h is taken with RODAS4 instead of DOPRI5 when
/// `h mu_k r N |J^-1| > FRICTION_STIFF |omega|`: DOPRI5's stability interval on the negative real
/// axis ends near 3.3, so beyond it the friction's stiffness, not the accuracy, would set the step.
pub const FRICTION_STIFF: f64 = 1.0;

/// The integrator with ball-socket dry friction ([`Friction`](crate::model::Friction), contract
/// section 3 `tau_f`; paper section III.A), whatever [`crate::Tolerance::method`] says, with
/// event location, a documented choice: the stick/slip switches are events, and between them
/// the sliding dynamics are smooth.
///
/// The mode is read from the state: `omega == 0` exactly is stuck. While stuck, q and omega
/// stay exactly as they are as long as `|tau_o| <= mu_s r N` (`tau_o = A t + tau_ext + tau_g`,
/// the torque of everything but friction at rest); with held inputs that holds for the whole
/// call, with a signal the condition is checked every [`STICK_SCAN`] and the breakaway time
/// bisected. On breakaway the joint slides along the direction in which omega grows; the step
/// from rest holds the friction torque along it (its error across that direction, omega's
/// component there, joins the step's error estimate), since letting it follow omega there, where
/// omega's components across it relax without bound, amplified round-off until the step failed
/// when the torque beyond the static bound was a small fraction of `mu_k r N` (`mu_s = mu_k`,
/// and nearly equal coefficients). While
/// sliding, a step whose end velocity no longer points along the step's starting direction
/// (`omega . d0 <= 0`) contains the stop: the step length where `omega . d0 = 0` is found by
/// the Illinois method (re-taking the step from its start with the same method), the state
/// there is taken with omega set to exactly 0 (which only removes kinetic energy), and the
/// stick test decides what follows.
///
/// Sliding makes the equations stiff: omega's components across its direction relax at about
/// `lambda = mu_k r N / (J |omega|)` (the friction torque `-mu_k r N omega/|omega|` turns omega
/// towards the driving torque), which grows without bound as the joint slows and would hold
/// DOPRI5 to steps of about `3.3 / lambda`. Where `h lambda` exceeds [`FRICTION_STIFF`], the
/// step is taken by RODAS4 with the friction's `d(tau_f)/d(omega) = -(mu_k r N / |omega|)
/// (I - d d^T)` in its Jacobian (the pose derivatives, N's among them, analytic:
/// [`Model::friction_dphi`]), and its error estimate filtered on omega by
/// `(I - h gamma S)^-1` (S the friction's part of `d(domega)/d(omega)`); elsewhere by DOPRI5.
pub(crate) fn integrate<E: Excite>(
    eq: &mut Eq7<'_, E>,
    mut y: StateVector,
    t0: f64,
    dt: f64,
    hint: f64,
    tol: &Tolerance,
) -> Result<(StateVector, f64, StepReport), StepError> {
    let tol = *tol;
    let mut rep = StepReport::default();
    let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
    let mut proposal = h;
    let mut t = 0.0;
    let mut err_prev: f64 = ERR_PREV_MIN;
    // the derivative at y, the sliding direction it was evaluated with, and whether the
    // step starts from rest
    let mut k1: Option<(StateVector, Vec3, bool)> = None;
    // the RODAS4 Jacobian and df/dt at the current point, while the friction is stiff there
    let mut point: Option<(Jacobian, StateVector, Mat3)> = None;
    // mu_k r N at the call's first evaluation (N changes little within a call)
    let mut fk_call: Option<f64> = None;
    // the first accepted attempt after the call's first one (whether that was accepted or not):
    // after a jump of held inputs the controller has by then shrunk the step to the transient's
    // scale. Taking it only when the first attempt was refused (starting the next call from the
    // last step's proposal otherwise) cost more refusals and was less accurate on the friction
    // bench (254,350 evaluations and 2.8e-8 rad against 248,063 and 1.9e-8 at mu 0.6/0.5; README,
    // "Not reached")
    let mut first: Option<f64> = None;
    let mut attempts = 0u32;
    // held inputs: steps end where a tendon goes slack or taut (as in the adaptive loop)
    let mut crossings = Crossings::default();
    while t < dt {
        let (k, d0, from_rest) = match k1 {
            Some(k) => k,
            None => {
                eq.at(t0 + t);
                let omega = Vec3::new(y[4], y[5], y[6]);
                let (d0, from_rest) = if omega != Vec3::zeros() {
                    (omega / omega.norm(), false)
                } else {
                    rep.evaluations += 1;
                    match eq.model.breakaway(&y, &eq.drives, &eq.tau) {
                        Some(d) => (d, true),
                        None if !E::VARYING => {
                            // stuck, and nothing changes while the inputs are held
                            break;
                        }
                        None => {
                            let tb = if dt - t <= STICK_SCAN {
                                dt
                            } else {
                                t + STICK_SCAN
                            };
                            eq.at(t0 + tb);
                            rep.evaluations += 1;
                            if eq.model.breakaway(&y, &eq.drives, &eq.tau).is_none() {
                                t = tb;
                                continue;
                            }
                            let (mut a, mut b) = (t, tb);
                            for _ in 0..64 {
                                let m = 0.5 * (a + b);
                                if !(m > a && m < b) {
                                    break;
                                }
                                eq.at(t0 + m);
                                rep.evaluations += 1;
                                if eq.model.breakaway(&y, &eq.drives, &eq.tau).is_some() {
                                    b = m;
                                } else {
                                    a = m;
                                }
                            }
                            t = b;
                            eq.at(t0 + t);
                            rep.evaluations += 1;
                            match eq.model.breakaway(&y, &eq.drives, &eq.tau) {
                                Some(d) => (d, true),
                                None => continue,
                            }
                        }
                    }
                };
                let (k, fk) = eq.model.rhs_friction_fk(&y, &eq.drives, &eq.tau, &d0);
                rep.evaluations += 1;
                fk_call.get_or_insert(fk);
                let k = (k, d0, from_rest);
                k1 = Some(k);
                k
            }
        };
        let remaining = dt - t;
        if remaining <= 1e-13 * (1.0 + (t0 + dt).abs()) {
            // an event landed within time round-off of the end
            break;
        }
        let last = h >= remaining * (1.0 - 1e-12);
        let hs = if last { remaining } else { h };
        // From rest the friction torque stays along the breakaway direction for the whole step:
        // omega's components across it relax at mu_k r N / (J |omega|), without bound at rest,
        // and a step that let the friction follow omega amplified their round-off (with
        // mu_s = mu_k, where the torque beyond the static bound can be any small fraction of
        // mu_k r N, every step from rest turned back, down to 1e-14 s)
        let mut sys = Sliding {
            eq: &mut *eq,
            d0,
            follow: !from_rest,
        };
        // Sliding slowly, omega's components across d0 relax at a rate of about
        // lambda = mu_k r N / (J |omega|), which grows without bound as the joint slows and
        // would hold DOPRI5 to steps of about 3.3 / lambda: take a RODAS4 step with the
        // friction in its Jacobian where h lambda exceeds [`FRICTION_STIFF`].
        if point.is_none() && !from_rest {
            let speed = Vec3::new(y[4], y[5], y[6]).norm();
            // every call evaluates k before its first step
            let fk = fk_call.unwrap_or_default();
            if fk * sys.eq.model.inertia_inv.norm() * hs > FRICTION_STIFF * speed {
                let (jac, stiff_part) = sys.eq.model.friction_jacobian(&y, &k, &d0, &sys.eq.drives);
                rep.evaluations += 1;
                let ft = time_derivative(&mut sys, t0 + t, &y, &k, &mut rep);
                point = Some((jac, ft, stiff_part));
            }
        }
        // one attempt of length s from y by the method chosen: the end state, the FSAL
        // derivative (DOPRI5) with the taut tendons there, and the error norm (infinite where
        // RODAS4's matrix is singular)
        let attempt = |s: f64, sys: &mut Sliding<'_, '_, E>| match &point {
            Some((jac, ft, stiff_part)) => {
                let step = rodas_step(sys, Some(stiff_part), t0 + t, &y, &k, jac, ft, s, &tol);
                (step.unwrap_or((y, f64::INFINITY)), None, 5)
            }
            None => {
                let (yn, k7, err, mask) = dopri_step(sys, t0 + t, &y, &k, s, &tol);
                ((yn, err), Some((k7, mask)), 6)
            }
        };
        let ((y_new, err), fsal, n) = attempt(hs, &mut sys);
        // the error of holding the friction along d0 from rest: where the joint really slides
        // omega's components across its direction are held near zero (they relax without bound
        // at rest), where the step lets them grow
        let err = if from_rest {
            let w = Vec3::new(y_new[4], y_new[5], y_new[6]);
            let a = w - d0 * w.dot(&d0);
            let est = [0.0, 0.0, 0.0, 0.0, a.x, a.y, a.z];
            err.max(error_norm(&est, &y, &y_new, &tol))
        } else {
            err
        };
        let (k7, mask) = (fsal.map(|f| f.0), fsal.map(|f| f.1));
        rep.evaluations += n;
        if !err.is_finite() && point.is_none() {
            return Err(StepError::StepTooSmall {
                time: t0 + t,
                step: hs,
            });
        }
        let stiff = point.is_some();
        let g1 = d0.dot(&Vec3::new(y_new[4], y_new[5], y_new[6]));
        if !E::VARYING && err <= 1.0 && g1 > 0.0 {
            let (model, drives) = (sys.eq.model, &sys.eq.drives);
            crossings.begin(|| model.taut_mask(&y, drives));
            let end = mask.unwrap_or_else(|| model.taut_mask(&y_new, drives));
            if let Some(shorter) = crossings.cut(model, drives, (&y, &y_new), end, hs, h) {
                // a tendon went slack or taut within the step: end the step there instead
                rep.rejected += 1;
                sys.at(t0 + t);
                h = shorter;
                keep_going(&rep, &tol, t0, t, dt, h)?;
                continue;
            }
        }
        attempts += 1;
        if err <= 1.0 && attempts > 1 && first.is_none() {
            first = Some(hs);
        }
        if err <= 1.0 && g1 > 0.0 {
            let fac = if stiff {
                RODAS4_CONTROL.grow(err, err_prev)
            } else {
                DOPRI5_CONTROL.grow(err, err_prev)
            };
            err_prev = err.max(ERR_PREV_MIN);
            proposal = hs * fac;
            t = if last { dt } else { t + hs };
            y = y_new;
            point = None;
            let omega = Vec3::new(y[4], y[5], y[6]);
            // FSAL after DOPRI5: k7 used omega/|omega| (it points along d0), the next step's
            // direction; after a step from rest k7 had the friction along d0, so the next step
            // evaluates its own
            k1 = k7
                .filter(|_| !from_rest)
                .map(|k7| (k7, omega / omega.norm(), false));
            rep.accepted += 1;
            if last && hs < h {
                proposal = proposal.max(h);
            }
            proposal = crossings.accepted(proposal);
            h = proposal;
        } else if err <= 1.0 && !from_rest {
            // the velocity reached zero within the step: locate the stop (Illinois on
            // g(s) = omega(s) . d0, g(0) = |omega_0| > 0 >= g(hs)), re-taking the step from y
            // with the same method
            let (mut a, mut ga) = (0.0, d0.dot(&Vec3::new(y[4], y[5], y[6])));
            let (mut b, mut gb, mut yb) = (hs, g1, y_new);
            let mut side = 0;
            for _ in 0..80 {
                if b - a <= 1e-10 * hs || -gb <= 1e-13 * ga {
                    break;
                }
                let mut s = (a * gb - b * ga) / (gb - ga);
                if !(s > a && s < b) {
                    s = 0.5 * (a + b);
                }
                let ((ys, err_s), _, n) = attempt(s, &mut sys);
                rep.evaluations += n;
                if point.is_some() && !err_s.is_finite() {
                    break;
                }
                let gs = d0.dot(&Vec3::new(ys[4], ys[5], ys[6]));
                if gs > 0.0 {
                    a = s;
                    ga = gs;
                    if side == -1 {
                        gb *= 0.5;
                    }
                    side = -1;
                } else {
                    b = s;
                    gb = gs;
                    yb = ys;
                    if side == 1 {
                        ga *= 0.5;
                    }
                    side = 1;
                }
            }
            y = yb;
            y[4] = 0.0;
            y[5] = 0.0;
            y[6] = 0.0;
            t = if last && b == hs { dt } else { t + b };
            k1 = None;
            point = None;
            crossings = Crossings::default();
            rep.accepted += 1;
        } else {
            // error too large, or a start from rest that turned back within the step
            rep.rejected += 1;
            crossings.refused();
            sys.at(t0 + t);
            let fac = if err <= 1.0 {
                // a start from rest that turned back: halve the step
                0.5
            } else if stiff {
                RODAS4_CONTROL
                    .reject_factor(err)
                    .expect("RODAS4 retries a non-finite error with a shorter step")
            } else {
                DOPRI5_CONTROL.shrink(err)
            };
            h = hs * fac;
        }
        keep_going(&rep, &tol, t0, t, dt, h)?;
    }
    // the next call starts at no more than twice that step: with held inputs it begins with the
    // same kind of jump
    let proposal = first.map_or(proposal, |f| proposal.min(2.0 * f));
    Ok((y, proposal, rep))
}
