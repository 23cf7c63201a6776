//! Why a controller or sensor refused its parameters or inputs.

use crate::statics::StaticsError;

/// Why a controller or sensor refused its parameters or inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A parameter out of its range. `name` is the parameter (`t_min`, `t_max`, `Kp`, `rate`, ...).
    #[error("parameter {name} = {value} is invalid: {reason}")]
    Parameter {
        /// The parameter's name.
        name: String,
        /// Its value.
        value: f64,
        /// What is wrong.
        reason: String,
    },
    /// The load-compensation gain `Kg` of eq. 11 is `>= 1`.
    #[error(
        "parameter Kg = {0} is refused: eq. 11 feeds the observed tendon torque back with loop gain Kg \
         (the command balances Kg times the torque the tendons were seen to carry). With Kg >= 1 a \
         tension disturbance - an inertial or load transient - is reproduced at full or larger size at \
         every sample instead of decaying, so the commanded tensions never settle (Kg = 1) or grow \
         without bound (Kg > 1); the paper requires Kg < 1 (section II.D)"
    )]
    UnstableLoadGain(f64),
    /// An input value that is NaN or infinite (`theta_ref1`, `t_obs3`, `q_w`, `time`, ...).
    #[error("{name} = {value} is not finite")]
    NotFinite {
        /// Which input.
        name: String,
        /// Its value.
        value: f64,
    },
    /// A time beyond what a sample or frame clock counts: its index would not be exact.
    #[error("{name} = {value:e} s is out of range: the {clock} counts at most 2^53 periods of {period} s")]
    ClockRange {
        /// Which input (`time`).
        name: String,
        /// Its value (s).
        value: f64,
        /// Which clock (`tracker's frame clock`, `servo's sample clock`).
        clock: &'static str,
        /// Its period (s).
        period: f64,
    },
    /// A vector input of the wrong length.
    #[error("{name}: expected {expected} values, got {got}")]
    WrongLength {
        /// Which input (`t_obs`, ...).
        name: String,
        /// N.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// No tensions in `[t_min, t_max]` balance the load at this pose.
    #[error(
        "no tensions with t_min = {t_min} N <= t <= t_max = {t_max} N balance the load at this pose; \
         raise t_max, lower t_min or reduce the load"
    )]
    Infeasible {
        /// Lower bound (N).
        t_min: f64,
        /// Upper bound (N).
        t_max: f64,
    },
    /// The moment arms at this pose have rank < 3: the tendons cannot produce every torque.
    #[error("the moment-arm matrix A has rank < 3 at this pose (singular tendon layout)")]
    RankDeficient,
    /// The bounded distribution's exact active-set search is limited to this many tendons.
    #[error("the bounded tension distribution supports N <= {max} tendons (exact active-set enumeration, 3^N cases); got N = {n}")]
    TooManyTendons {
        /// N.
        n: usize,
        /// The limit.
        max: usize,
    },
    /// The statics (eqs. 8-10) refused.
    #[error(transparent)]
    Statics(#[from] StaticsError),
    /// A frame captured after the latest reference the servo's clock was given.
    #[error(
        "the frame's capture time {t_capture} s is after the servo's latest sample ({latest} s)"
    )]
    FrameAfterLatestSample {
        /// The frame's capture time (s).
        t_capture: f64,
        /// The latest reference's time (s).
        latest: f64,
    },
    /// A frame captured before the oldest reference the servo's clock keeps.
    #[error("the frame's capture time {t_capture} s is before the oldest reference the servo keeps ({oldest} s; it keeps the last {kept} samples)")]
    FrameBeforeHistory {
        /// The frame's capture time (s).
        t_capture: f64,
        /// The oldest reference's time (s).
        oldest: f64,
        /// How many references the clock keeps.
        kept: usize,
    },
}

impl ControlError {
    /// The parameter or input the error is about, when there is one.
    pub fn parameter(&self) -> Option<String> {
        match self {
            ControlError::Parameter { name, .. }
            | ControlError::NotFinite { name, .. }
            | ControlError::ClockRange { name, .. }
            | ControlError::WrongLength { name, .. } => Some(name.clone()),
            ControlError::UnstableLoadGain(_) => Some("Kg".into()),
            ControlError::Infeasible { .. } => Some("t_max".into()),
            ControlError::TooManyTendons { .. } => Some("N".into()),
            ControlError::Statics(StaticsError::BadMinTension(_)) => Some("t_min".into()),
            ControlError::Statics(StaticsError::NotFinite { name, .. }) => Some(name.clone()),
            // the frame's capture time: the servo FMU's input t_meas
            ControlError::FrameAfterLatestSample { .. }
            | ControlError::FrameBeforeHistory { .. } => Some("t_meas".into()),
            _ => None,
        }
    }

    pub(crate) fn bad(name: &str, value: f64, reason: &str) -> ControlError {
        ControlError::Parameter {
            name: name.into(),
            value,
            reason: reason.into(),
        }
    }
}

/// Checks that every value is finite, naming the first that is not `name1`, `name2`, ... (from 1).
pub(crate) fn check_finite(name: &str, values: &[f64]) -> Result<(), ControlError> {
    for (i, v) in values.iter().enumerate() {
        if !v.is_finite() {
            return Err(ControlError::NotFinite {
                name: format!("{name}{}", i + 1),
                value: *v,
            });
        }
    }
    Ok(())
}

/// The largest period count a sample or frame clock keeps exactly (2^53: every integer up to it
/// is an f64).
pub(crate) const MAX_PERIODS: f64 = 9_007_199_254_740_992.0;

/// The index of the period that `periods` (a time in periods, >= 0) falls in, refusing a time
/// beyond [`MAX_PERIODS`], where the index would lose its last digits and the clock would skip or
/// repeat samples.
pub(crate) fn period_index(
    periods: f64,
    time: f64,
    clock: &'static str,
    period: f64,
) -> Result<u64, ControlError> {
    // NaN (a time that is not a number) is refused with the rest
    if periods.is_nan() || periods >= MAX_PERIODS {
        return Err(ControlError::ClockRange {
            name: "time".into(),
            value: time,
            clock,
            period,
        });
    }
    Ok(periods.floor().max(0.0) as u64)
}
