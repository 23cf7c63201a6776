//! The one adaptive loop that DOPRI5 and RODAS4 share: steps of the controller's size until the
//! call's `dt` is covered, the last one cut to land on it exactly, each accepted or rejected by the
//! scaled error norm. A method supplies only its step ([`OneStep`]) and its controller.
//!
//! With inputs held, a step also ends where a tendon goes slack or taut. Eq. 7's tension
//! `k_n max(0, s_n)` has a kink there, and a step across it is less accurate than its error
//! estimate says. So a step whose end has a stretch of another sign than its start is tried again,
//! cut to end just past the crossing (by linear interpolation of `s_n` between the two ends), and
//! the step after it resumes the controller's size. DOPRI5 learns which tendons are taut
//! ([`TautMask`]) from the evaluations it makes anyway (`f` at a call's start and at each step's
//! end), and the stretches are formed only for a step whose ends differ; RODAS4 forms the mask
//! apart. Measured on `scenario::HardCase` at the default tolerance (`STUDY_CASES=hard cargo run
//! --release --example integrator_study`, and callgrind on `scenario::replay`): Auto went from
//! 1.17e-6 to 3.4e-7 rad for 7.1 % more instructions, DOPRI5 alone from 1.27e-6 to 3.4e-7 rad.
//! Where no tendon goes slack (the paper's sine, pretensioned, DOPRI5 at the default tolerance)
//! the check costs 1.7 % and changes nothing.

use super::controller::{StepController, ERR_PREV_MIN};
use super::report::StepReport;
use super::system::Eq7;
use crate::dynamics::equations::{Stretches, TautMask};
use crate::dynamics::inputs::{Drive, Drives, Excite};
use crate::dynamics::state::StateVector;
use crate::dynamics::StepError;
use crate::model::{Model, Tolerance};

/// An embedded one-step method as the adaptive loop drives it.
pub(crate) trait OneStep {
    /// Its step-size controller.
    const CONTROL: StepController;
    /// Makes what a step from `y` at absolute time `t` needs (derivatives, Jacobian), unless it
    /// holds it already.
    fn prepare<E: Excite>(
        &mut self,
        sys: &mut Eq7<'_, E>,
        t: f64,
        y: &StateVector,
        rep: &mut StepReport,
    );
    /// One attempt of length `h`: the end state and the scaled error norm, or `None` when the
    /// attempt could not be made.
    fn attempt<E: Excite>(
        &mut self,
        sys: &mut Eq7<'_, E>,
        t: f64,
        y: &StateVector,
        h: f64,
        tol: &Tolerance,
        rep: &mut StepReport,
    ) -> Option<(StateVector, f64)>;
    /// Which tendons are taut where the method last evaluated `f` at a step's start
    /// ([`Self::prepare`]) or end ([`Self::attempt`]), when it evaluated it there, once (`None`:
    /// the loop forms it).
    fn take_mask(&mut self) -> Option<TautMask> {
        None
    }
    /// The last attempt became the state.
    fn accepted(&mut self);
    /// The last attempt was refused; the state stays at absolute time `t`.
    fn rejected<E: Excite>(&mut self, sys: &mut Eq7<'_, E>, t: f64);
}

/// Refuses to go on when the call has used its work budget ([`Tolerance::max_steps`]) short of
/// `dt`, or when the step size `h` has fallen below round-off at absolute time `t0 + t`.
pub(crate) fn keep_going(
    rep: &StepReport,
    tol: &Tolerance,
    t0: f64,
    t: f64,
    dt: f64,
    h: f64,
) -> Result<(), StepError> {
    if t < dt && rep.accepted + rep.rejected >= tol.max_steps {
        return Err(StepError::TooManySteps {
            max_steps: tol.max_steps,
            time: t0 + t,
            left: dt - t,
            step: h,
        });
    }
    if h < 1e-14 * (1.0 + (t0 + t).abs()) {
        return Err(StepError::StepTooSmall {
            time: t0 + t,
            step: h,
        });
    }
    Ok(())
}

/// Integrates `y` from absolute time `t0` over `dt` with method `M`, starting with the step size
/// `hint` (0: none). Returns the state, the step size proposed for the next call, and the counts.
pub(crate) fn integrate<M: OneStep + Default, E: Excite>(
    sys: &mut Eq7<'_, E>,
    mut y: StateVector,
    t0: f64,
    dt: f64,
    hint: f64,
    tol: &Tolerance,
) -> Result<(StateVector, f64, StepReport), StepError> {
    let control = M::CONTROL;
    let mut method = M::default();
    let mut rep = StepReport::default();
    let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
    let mut t = 0.0;
    let mut proposal = h;
    let mut err_prev: f64 = ERR_PREV_MIN;
    let mut rejected_here = false;
    let mut crossings = Crossings::default();
    while t < dt {
        let remaining = dt - t;
        let last = h >= remaining * (1.0 - 1e-12);
        let hs = if last { remaining } else { h };
        method.prepare(sys, t0 + t, &y, &mut rep);
        if !E::VARYING {
            crossings.begin(|| {
                method
                    .take_mask()
                    .unwrap_or_else(|| sys.model.taut_mask(&y, &sys.drives))
            });
        }
        // an attempt that could not be made counts as an infinite error
        let (y_new, err) = method
            .attempt(sys, t0 + t, &y, hs, tol, &mut rep)
            .unwrap_or((y, f64::INFINITY));
        let mut cut = None;
        if !E::VARYING && err <= 1.0 {
            let end = method
                .take_mask()
                .unwrap_or_else(|| sys.model.taut_mask(&y_new, &sys.drives));
            cut = crossings.cut(sys.model, &sys.drives, (&y, &y_new), end, hs, h);
        }
        if let Some(shorter) = cut {
            // not an error: the same point, a shorter step that ends at the crossing
            rep.rejected += 1;
            method.rejected(sys, t0 + t);
            h = shorter;
        } else if err <= 1.0 {
            let mut fac = control.grow(err, err_prev);
            if control.hold_after_reject && rejected_here {
                fac = fac.min(1.0);
            }
            err_prev = err.max(ERR_PREV_MIN);
            proposal = hs * fac;
            t = if last { dt } else { t + hs };
            y = y_new;
            method.accepted();
            rejected_here = false;
            rep.accepted += 1;
            if last && hs < h {
                // the step was cut short to land on dt: keep the longer step the controller was on
                proposal = proposal.max(h);
            }
            proposal = crossings.accepted(proposal);
            h = proposal;
        } else {
            let Some(fac) = control.reject_factor(err) else {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: hs,
                });
            };
            rep.rejected += 1;
            rejected_here = true;
            crossings.refused();
            method.rejected(sys, t0 + t);
            h = hs * fac;
        }
        keep_going(&rep, tol, t0, t, dt, h)?;
    }
    Ok((y, proposal, rep))
}

/// A crossing this close to a step's start or end (as a fraction of the step) is left inside it:
/// the kink's error vanishes at both ends, and cutting a step to a sliver costs a step.
const KINK_LOW: f64 = 1e-3;
const KINK_HIGH: f64 = 0.98;
/// A step cut for a kink ends this factor past the estimated crossing, so that the crossing falls
/// inside it, near its end, rather than at the start of the next.
const KINK_PAST: f64 = 1.01;

/// A held call's slack/taut crossings (the module documentation): which tendons are taut where
/// the step starts and where its last attempt ended, and the controller's step to resume after
/// one cut short to end at a crossing. The adaptive loop and `stick_slip` share it.
#[derive(Default)]
pub(crate) struct Crossings {
    start: Option<TautMask>,
    end: Option<TautMask>,
    resume: Option<f64>,
}

impl Crossings {
    /// The taut tendons where the step starts, formed by `at_start` when not known yet.
    pub(crate) fn begin(&mut self, at_start: impl FnOnce() -> TautMask) {
        self.start.get_or_insert_with(at_start);
    }

    /// The step to take instead of an attempt of length `hs` (the controller on `h`) from `y.0`
    /// to `y.1`, where the taut tendons are `end`: `None` when none crossed within it, or the
    /// crossing is at its edge ([`kink_fraction`]). Called after [`Self::begin`].
    pub(crate) fn cut(
        &mut self,
        model: &Model,
        drives: &Drives,
        y: (&StateVector, &StateVector),
        end: TautMask,
        hs: f64,
        h: f64,
    ) -> Option<f64> {
        self.end = Some(end);
        if self.start == Some(end) {
            return None;
        }
        let floor: Stretches = drives.iter().map(stretch_roundoff).collect();
        let theta = kink_fraction(
            &model.stretches_at(y.0, drives),
            &model.stretches_at(y.1, drives),
            &floor,
        )?;
        self.resume.get_or_insert(h);
        Some(hs * theta)
    }

    /// The attempt was accepted with the controller's `proposal`: the step to go on with, at
    /// least the one the controller was on before a step was cut for a crossing.
    pub(crate) fn accepted(&mut self, proposal: f64) -> f64 {
        self.start = self.end.take();
        self.resume.take().map_or(proposal, |r| proposal.max(r))
    }

    /// The attempt was refused for its error: the step before a cut is no guide then.
    pub(crate) fn refused(&mut self) {
        self.resume = None;
    }
}

/// How far a stretch may move (m) and still be round-off: [`STRETCH_ULPS`] units in the last
/// place of the terms it is formed from (`s_n = h_n - (L0_n - l_n)`, with the arc `l_n` about as
/// long as `L0_n`).
fn stretch_roundoff(d: &Drive) -> f64 {
    STRETCH_ULPS * f64::EPSILON * (d.l0.abs() + d.h.abs())
}

/// A stretch's round-off in ulps of its terms, for [`stretch_roundoff`]. Measured: a joint at
/// rest on its kinks (every tendon at zero stretch, the virtual rig at its start) has stretches
/// of +/-2e-16 m, about 60 ulps of `L0_n` (16 mm), whose signs change from evaluation to evaluation.
/// The crossings they made each cut the step again from the same point, down to 6e-15 s, where
/// the loop gave up (the 60 s soak's restarted twin, 2026-12-24). A tension of `k_n` times this
/// floor (8e-11 N on the prototype) is far below anything the tolerance sees.
const STRETCH_ULPS: f64 = 1024.0;

/// Where, as a fraction of the step, the first tendon whose stretch changed sign between the
/// step's start `s0` and end `s1` crossed zero (by linear interpolation), times [`KINK_PAST`]:
/// the step to take instead. `None` when no tendon changed by more than its round-off `floor`,
/// or the crossing is within [`KINK_LOW`] of the start or beyond [`KINK_HIGH`].
fn kink_fraction(s0: &[f64], s1: &[f64], floor: &[f64]) -> Option<f64> {
    let first = s0
        .iter()
        .zip(s1)
        .zip(floor)
        .filter(|((a, b), f)| (**a > 0.0) != (**b > 0.0) && (*a - *b).abs() > **f)
        .map(|((a, b), _)| a / (a - b))
        .fold(f64::INFINITY, f64::min);
    (first > KINK_LOW && first < KINK_HIGH).then_some(first * KINK_PAST)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_cut_just_past_the_first_crossing_and_never_to_a_sliver() {
        let f = [1e-9; 3];
        // tendon 2 crosses at 1/4 of the step, tendon 1 at 1/2: the first one counts
        let cut = kink_fraction(&[1.0, 1.0, -2.0], &[-1.0, -3.0, -1.0], &f).unwrap();
        assert!((cut - 0.25 * KINK_PAST).abs() < 1e-15, "{cut}");
        // slack to taut counts as well
        let cut = kink_fraction(&[-1.0, 5.0], &[3.0, 4.0], &f).unwrap();
        assert!((cut - 0.25 * KINK_PAST).abs() < 1e-15, "{cut}");
        // no sign changed
        assert_eq!(kink_fraction(&[1.0, -1.0], &[2.0, -0.5], &f), None);
        // a crossing at the very start (a tendon on its kink) or end is left inside the step
        assert_eq!(kink_fraction(&[0.0, 1.0], &[1.0, 1.0], &f), None);
        assert_eq!(kink_fraction(&[1e-5, 1.0], &[-1.0, 1.0], &f), None);
        assert_eq!(kink_fraction(&[0.99, 1.0], &[-0.01, 1.0], &f), None);
    }

    #[test]
    fn a_change_of_sign_within_round_off_is_no_crossing() {
        // the stretches of a joint at rest on its kinks (the soak's restarted twin, 2026-12-24)
        let s0 = [2.787394466136201e-17, -1.4236569407583128e-16];
        let s1 = [-2.069831266598859e-17, -1.7465603805501165e-17];
        let d = Drive {
            h: 0.0,
            k: 2.4e4,
            l0: 0.0159,
        };
        let floor = [stretch_roundoff(&d); 2];
        assert!(floor[0] > 1e-15 && floor[0] < 1e-14, "{floor:?}");
        assert_eq!(kink_fraction(&s0, &s1, &floor), None);
        // the same crossing, a thousand times larger (4e-14 m), is cut
        let (a, b) = (s0[0] * 1e3, s1[0] * 1e3);
        let cut = kink_fraction(&[a], &[b], &floor[..1]).unwrap();
        assert!((cut - a / (a - b) * KINK_PAST).abs() < 1e-12, "{cut}");
    }
}
