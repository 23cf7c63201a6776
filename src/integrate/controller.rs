//! The adaptive step-size control the integrators share: the scaled error norm of a step, and the
//! factor by which the next step grows after an accepted step or shrinks after a rejected one
//! (Hairer, Norsett & Wanner I, section II.4; the PI form, Hairer & Wanner II, section IV.2).

use crate::dynamics::state::StateVector;
use crate::model::Tolerance;

/// What a non-finite error estimate means for a method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum NonFinite {
    /// The solution itself blew up: the call fails.
    Fail,
    /// The attempt could not be made (a singular iteration matrix): retry with the step times this.
    Shrink(f64),
}

/// A step-size controller: `h_new = h * factor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct StepController {
    /// Exponent of the error in the growth factor.
    pub alpha: f64,
    /// Exponent of the previous accepted step's error (the PI controller's beta; 0 for a plain
    /// controller).
    pub beta: f64,
    /// Bounds of the factor after an accepted step.
    pub grow_min: f64,
    pub grow_max: f64,
    /// Exponent of the error in the factor after a rejected step, and that factor's bounds.
    pub reject_exponent: f64,
    pub shrink_min: f64,
    pub shrink_max: f64,
    /// No growth on the step accepted right after a rejection at the same point (as `rodas.f`).
    pub hold_after_reject: bool,
    /// What a non-finite error estimate means.
    pub non_finite: NonFinite,
}

/// DOPRI5's PI controller (beta = 0.04, `dopri5.f`'s defaults).
pub(crate) const DOPRI5_CONTROL: StepController = StepController {
    alpha: 0.7 / 5.0,
    beta: 0.4 / 5.0,
    grow_min: 0.2,
    grow_max: 5.0,
    reject_exponent: 0.2,
    shrink_min: 0.1,
    shrink_max: 1.0,
    hold_after_reject: false,
    non_finite: NonFinite::Fail,
};

/// RODAS4's controller: error to the power 1/(3 + 1) (its embedded solution is of order 3).
pub(crate) const RODAS4_CONTROL: StepController = StepController {
    alpha: 0.25,
    beta: 0.0,
    grow_min: 0.2,
    grow_max: 6.0,
    reject_exponent: 0.25,
    shrink_min: 0.1,
    shrink_max: 0.5,
    hold_after_reject: true,
    non_finite: NonFinite::Shrink(0.1),
};

/// The exponential method's controller: error to the power 1/(3 + 1) (its estimate is that of
/// an embedded solution of order 3).
pub(crate) const EXPONENTIAL_CONTROL: StepController = StepController {
    alpha: 0.25,
    beta: 0.0,
    grow_min: 0.2,
    grow_max: 4.0,
    reject_exponent: 0.25,
    shrink_min: 0.1,
    shrink_max: 0.5,
    hold_after_reject: false,
    non_finite: NonFinite::Shrink(0.1),
};

/// The smallest previous error the PI controller remembers (a near-zero error must not make the
/// next step explode).
pub(crate) const ERR_PREV_MIN: f64 = 1e-4;

impl StepController {
    /// The factor after an accepted step with scaled error `err <= 1`, the previous accepted step's
    /// being `err_prev`.
    #[inline(always)]
    pub fn grow(&self, err: f64, err_prev: f64) -> f64 {
        (0.9 * err.max(1e-10).powf(-self.alpha) * err_prev.powf(self.beta))
            .clamp(self.grow_min, self.grow_max)
    }

    /// The factor after a rejected step with finite scaled error `err > 1`.
    #[inline(always)]
    pub fn shrink(&self, err: f64) -> f64 {
        (0.9 * err.powf(-self.reject_exponent)).clamp(self.shrink_min, self.shrink_max)
    }

    /// The factor after a rejected step with scaled error `err > 1` or not finite; `None` when a
    /// non-finite error fails the call ([`NonFinite::Fail`]).
    #[inline(always)]
    pub fn reject_factor(&self, err: f64) -> Option<f64> {
        if err.is_finite() {
            Some(self.shrink(err))
        } else {
            match self.non_finite {
                NonFinite::Fail => None,
                NonFinite::Shrink(f) => Some(f),
            }
        }
    }
}

/// The scaled RMS norm of an error estimate `est` of a step from `y` to `yn`: a step is accepted
/// when it is at most 1, i.e. when every component is within `atol + rtol max(|y|, |yn|)` in the
/// mean (q is dimensionless, omega in rad/s).
#[inline(always)]
pub(crate) fn error_norm(
    est: &StateVector,
    y: &StateVector,
    yn: &StateVector,
    tol: &Tolerance,
) -> f64 {
    let mut acc = 0.0;
    for i in 0..7 {
        let sc = tol.atol + tol.rtol * y[i].abs().max(yn[i].abs());
        acc += (est[i] / sc) * (est[i] / sc);
    }
    (acc / 7.0).sqrt()
}
