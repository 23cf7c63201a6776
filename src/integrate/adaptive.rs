//! The one adaptive loop that DOPRI5 and RODAS4 share: steps of the controller's size until the
//! call's `dt` is covered, the last one cut to land on it exactly, each accepted or rejected by the
//! scaled error norm. A method supplies only its step ([`OneStep`]) and its controller.

use super::controller::{StepController, ERR_PREV_MIN};
use super::report::StepReport;
use super::system::Eq7;
use crate::dynamics::inputs::Excite;
use crate::dynamics::state::StateVector;
use crate::dynamics::StepError;
use crate::model::Tolerance;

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
    while t < dt {
        let remaining = dt - t;
        let last = h >= remaining * (1.0 - 1e-12);
        let hs = if last { remaining } else { h };
        method.prepare(sys, t0 + t, &y, &mut rep);
        // an attempt that could not be made counts as an infinite error
        let (y_new, err) = method
            .attempt(sys, t0 + t, &y, hs, tol, &mut rep)
            .unwrap_or((y, f64::INFINITY));
        if err <= 1.0 {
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
            method.rejected(sys, t0 + t);
            h = hs * fac;
        }
        keep_going(&rep, tol, t0, t, dt, h)?;
    }
    Ok((y, proposal, rep))
}
