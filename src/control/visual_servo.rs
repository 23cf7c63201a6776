//! Visual servoing (paper section II.E and III.B, eq. 12): a PI loop in tendon space.
//!
//! For each tracker frame, the measured rotation `R_vis` is mapped to tendon space with eqs. 1-2,
//! `h_vis = L0 - L(R_vis)`, and compared with the kinematic command of the reference,
//! `h = L0 - L(R_ref)`. The correction (m) is
//!
//! ```text
//! h_t = Kp (h - h_vis) + Ki(sign I) I,    I = integral of (h - h_vis) dt  (m s)        (eq. 12)
//! ```
//!
//! per tendon, with the paper's two modifications (section II.E):
//! * the integrator saturates: `I` is held in `[integral_min, integral_max]` (paper: a minimum of
//!   -0.25 mm s, no maximum), which limits the slack the loop can feed;
//! * the integral gain is scheduled on the sign of `I`: `ki_pos` for `I >= 0` (the tendon needs
//!   more pull, i.e. tension) and `ki_neg` for `I < 0` (it needs slack).
//!
//! The command is the open-loop command plus the correction: `h_cmd = h_kin + K^-1 t + h_t`, with
//! the [`OpenLoop`] controller's pretension (the paper's experiments used none: `t_min = 0`).
//! The integrator is advanced by `sample_period` per [`VisualServo::update`]: call it once per
//! tracker frame, i.e. at the tracker's rate; the tracker's latency is modelled by
//! [`crate::control::OpticalTracker`]. Between frames the correction is held.
//!
//! # Measured behaviour (frictionless model, `tests/control.rs`)
//! Weightless prototype, a layout error in the plant (origin 1 turned 4 deg about x, insertion 2
//! moved 3 deg in polar angle), reference `[10, -5, 4] deg`, 2 N pretension, 20 Hz frames:
//! open loop leaves 0.554 deg; the servo with an exact tracker and no latency brings it to
//! 0.005 deg after 30 s (at most 0.032 deg over the last 5 s). The paper's Kp = 0.95 puts a
//! closed-loop pole near -0.95 per frame, so the loop tolerates little extra lag: with 5 ms latency
//! the last-5-s maximum is 0.12 deg, with 10 ms 0.59 deg, and from 20 ms it limit-cycles (several
//! deg) because the lightly damped joint has not settled when the next frame is taken. With the
//! paper's tracker noise (0.12 deg / 0.53 deg standard deviation) the frictionless joint wanders by
//! several degrees (mean error over the last 5 s about 4.6 deg): the real joint's friction and motor
//! loops, absent here, damp what this model does not.

use super::error::{check_finite, ControlError};
use super::open_loop::OpenLoop;
use crate::geometry::kinematics::actuator_positions;
use crate::geometry::rotation::rotation_from_angles;
use crate::{Model, Vec3};
use nalgebra::UnitQuaternion;

/// Gains and limits of eq. 12.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoGains {
    /// Proportional gain Kp_vis (dimensionless), >= 0.
    pub kp: f64,
    /// Integral gain for a negative integral (1/s), >= 0.
    pub ki_neg: f64,
    /// Integral gain for a non-negative integral (1/s), >= 0.
    pub ki_pos: f64,
    /// Lower saturation of the integral (m s), <= 0 (may be -infinity: none).
    pub integral_min: f64,
    /// Upper saturation of the integral (m s), >= 0 (may be +infinity: none).
    pub integral_max: f64,
    /// Time between updates (s): the tracker's frame period, finite and > 0.
    pub sample_period: f64,
}

impl ServoGains {
    /// The paper's values (section III.B): Kp = 0.95, Ki = 0.131/s (negative integral) and 1.01/s
    /// (positive), the integral saturated at a minimum of -0.25 mm s and unbounded above; updates
    /// at the default tracker rate ([`crate::control::TrackerSpec::paper`]).
    pub fn paper() -> ServoGains {
        ServoGains {
            kp: 0.95,
            ki_neg: 0.131,
            ki_pos: 1.01,
            integral_min: -0.25e-3,
            integral_max: f64::INFINITY,
            sample_period: 1.0 / super::tracker::TrackerSpec::paper().rate,
        }
    }

    /// Checks every value, naming the one at fault.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (name, v) in [
            ("Kp", self.kp),
            ("Ki_neg", self.ki_neg),
            ("Ki_pos", self.ki_pos),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ControlError::bad(name, v, "must be finite and >= 0"));
            }
        }
        if self.integral_min.is_nan()
            || self.integral_min > 0.0
            || self.integral_min == f64::INFINITY
        {
            return Err(ControlError::bad(
                "integral_min",
                self.integral_min,
                "must be <= 0 m s (or -infinity)",
            ));
        }
        if self.integral_max.is_nan()
            || self.integral_max < 0.0
            || self.integral_max == f64::NEG_INFINITY
        {
            return Err(ControlError::bad(
                "integral_max",
                self.integral_max,
                "must be >= 0 m s (or +infinity)",
            ));
        }
        if !(self.sample_period.is_finite() && self.sample_period > 0.0) {
            return Err(ControlError::bad(
                "sample_period",
                self.sample_period,
                "must be finite and > 0 s",
            ));
        }
        Ok(())
    }
}

/// The visual servo: eq. 12 around an open-loop controller.
#[derive(Debug, Clone, PartialEq)]
pub struct VisualServo {
    gains: ServoGains,
    open_loop: OpenLoop,
    integral: Vec<f64>,
    correction: Vec<f64>,
    saturated: Vec<bool>,
}

impl VisualServo {
    /// A servo for `n` tendons with `gains` around `open_loop`, integrator at zero.
    pub fn new(
        gains: ServoGains,
        open_loop: OpenLoop,
        n: usize,
    ) -> Result<VisualServo, ControlError> {
        gains.validate()?;
        if n < 4 {
            return Err(ControlError::bad(
                "N",
                n as f64,
                "a joint has at least 4 tendons",
            ));
        }
        Ok(VisualServo {
            gains,
            open_loop,
            integral: vec![0.0; n],
            correction: vec![0.0; n],
            saturated: vec![false; n],
        })
    }

    /// The gains.
    pub fn gains(&self) -> &ServoGains {
        &self.gains
    }
    /// The integral `I` per tendon (m s).
    pub fn integral(&self) -> &[f64] {
        &self.integral
    }
    /// The current correction `h_t` (m).
    pub fn correction(&self) -> &[f64] {
        &self.correction
    }
    /// Which integrators sat at a limit in the last update.
    pub fn saturated(&self) -> &[bool] {
        &self.saturated
    }
    /// Sets the integrator and the correction back to zero.
    pub fn reset(&mut self) {
        self.integral.iter_mut().for_each(|v| *v = 0.0);
        self.correction.iter_mut().for_each(|v| *v = 0.0);
        self.saturated.iter_mut().for_each(|v| *v = false);
    }

    /// One update of eq. 12 from a frame: reference angles `theta_ref` (rad; use the reference at the
    /// frame's capture time) and the measured orientation `q_vis` (M to F). Returns the new
    /// correction `h_t` (m).
    pub fn update(
        &mut self,
        model: &Model,
        theta_ref: [f64; 3],
        q_vis: &UnitQuaternion<f64>,
    ) -> Result<&[f64], ControlError> {
        check_finite("theta_ref", &theta_ref)?;
        let qv = q_vis.as_ref().coords;
        check_finite("q_vis", qv.as_slice())?;
        let layout = model.layout();
        if layout.len() != self.integral.len() {
            return Err(ControlError::WrongLength {
                name: "h".into(),
                expected: self.integral.len(),
                got: layout.len(),
            });
        }
        let h_ref = actuator_positions(layout, &rotation_from_angles(theta_ref));
        let h_vis = actuator_positions(layout, &q_vis.to_rotation_matrix());
        let g = &self.gains;
        for n in 0..h_ref.len() {
            let e = h_ref[n] - h_vis[n];
            let raw = self.integral[n] + e * g.sample_period;
            let i = raw.clamp(g.integral_min, g.integral_max);
            self.saturated[n] = i != raw;
            self.integral[n] = i;
            let ki = if i < 0.0 { g.ki_neg } else { g.ki_pos };
            self.correction[n] = g.kp * e + ki * i;
        }
        Ok(&self.correction)
    }

    /// The command for `theta_ref` (rad) now: the open-loop command (no load) plus the held
    /// correction, `h_cmd = h_kin + K^-1 t + h_t` (m).
    pub fn command(&self, model: &Model, theta_ref: [f64; 3]) -> Result<Vec<f64>, ControlError> {
        if model.n_tendons() != self.correction.len() {
            return Err(ControlError::WrongLength {
                name: "h".into(),
                expected: self.correction.len(),
                got: model.n_tendons(),
            });
        }
        let c = self.open_loop.command(model, theta_ref, &Vec3::zeros())?;
        Ok(c.h
            .iter()
            .zip(&self.correction)
            .map(|(h, d)| h + d)
            .collect())
    }
}
