//! Controllers and sensors of the paper (sections II.D-E, II.F, III).
//!
//! * [`open_loop`]: the open-loop controller `theta_ref -> h = h_kin + K^-1 t` (eqs. 1-2, 9-10), with
//!   two tension distributions: the paper's minimum pretension ([`Distribution::MinPretension`],
//!   eqs. 9-10) and a bounded, continuous, minimal-norm one ([`Distribution::Bounded`]).
//! * [`load_compensation`]: eq. 11, the open-loop controller refined by observed tensions with a gain
//!   `0 <= Kg < 1`.
//! * [`visual_servo`]: eq. 12, a PI loop in tendon space from a measured orientation `R_vis`, with the
//!   paper's integrator saturation and sign-scheduled integral gain.
//! * [`tracker`]: a seeded, reproducible model of the optical tracker (noise, rate, latency).
//! * [`closed_loop`]: the visual servo, tracker and plant simulated together.
//!
//! Frames and units are the contract's: `R` maps M to F, angles `[theta1, theta2, theta3]` in rad
//! (`R = Rz(theta2) Ry(theta1) Rx(theta3)`), actuator positions `h` in m (a pull positive), tensions in
//! N, torques in N.m expressed in F, times in s.

pub mod closed_loop;
pub mod load_compensation;
pub mod open_loop;
pub mod tracker;
pub mod visual_servo;

pub use closed_loop::{run_visual_servo, LoopError, LoopSample};
pub use load_compensation::LoadCompensation;
pub use open_loop::{
    bounded_tensions, bounded_tensions_enumerated, Command, Distribution, OpenLoop,
};
pub use tracker::{Measurement, OpticalTracker, TrackerSpec};
pub use visual_servo::{ServoGains, VisualServo};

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
}

impl ControlError {
    /// The parameter or input the error is about, when there is one.
    pub fn parameter(&self) -> Option<String> {
        match self {
            ControlError::Parameter { name, .. }
            | ControlError::NotFinite { name, .. }
            | ControlError::WrongLength { name, .. } => Some(name.clone()),
            ControlError::UnstableLoadGain(_) => Some("Kg".into()),
            ControlError::Infeasible { .. } => Some("t_max".into()),
            ControlError::TooManyTendons { .. } => Some("N".into()),
            ControlError::Statics(StaticsError::BadMinTension(_)) => Some("t_min".into()),
            ControlError::Statics(StaticsError::NotFinite { name, .. }) => Some(name.clone()),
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
