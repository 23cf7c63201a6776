//! Closed-loop simulation of the visual servo (section II.E) around the plant: the plant is stepped
//! by [`Model::step`] with the command held over each step, the [`OpticalTracker`] captures frames at
//! its rate and delivers them after its latency, and the [`VisualServo`] is updated with each
//! delivered frame against the reference at that frame's capture time (eq. 12), as its
//! [`ServoClock`] finds it among the references of the steps so far (the servo FMU samples through
//! the same clock).
//!
//! The plant and the controller are separate [`Model`]s, so that a plant with a layout error, a
//! link mass or other differences can be driven by a controller that assumes the nominal joint.

use super::error::ControlError;
use super::servo_clock::ServoClock;
use super::tracker::OpticalTracker;
use super::visual_servo::VisualServo;
use crate::geometry::rotation::angle_between;
use crate::geometry::rotation::quaternion_from_angles;
use crate::{Inputs, Model, StepError, Vec3};

/// Why a closed-loop run stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LoopError {
    /// The controller or tracker refused.
    #[error("at t = {time} s: {source}")]
    Control {
        /// Time (s).
        time: f64,
        /// Cause.
        source: ControlError,
    },
    /// The plant refused a step.
    #[error("at t = {time} s: {source}")]
    Plant {
        /// Time (s).
        time: f64,
        /// Cause.
        source: StepError,
    },
    /// `dt` or `duration` not finite and > 0.
    #[error("parameter {name} = {value} is invalid: it must be finite and > 0 s")]
    Parameter {
        /// `dt` or `duration`.
        name: &'static str,
        /// Its value.
        value: f64,
    },
}

/// One sample of a closed-loop run, taken at the start of each step.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSample {
    /// Time (s).
    pub t: f64,
    /// Reference angles (rad).
    pub theta_ref: [f64; 3],
    /// True angles of the plant (rad).
    pub theta: [f64; 3],
    /// The latest measured angles delivered by the tracker (rad), if any yet.
    pub theta_meas: Option<[f64; 3]>,
    /// Rotation angle between the true and the reference orientation (rad).
    pub error: f64,
    /// Actuator positions applied over the following step (m).
    pub h: Vec<f64>,
    /// Tendon tensions at the start of the step (N).
    pub tensions: Vec<f64>,
}

/// Runs the visual-servo loop for `duration` (s) with plant steps of `dt` (s), from rest at the
/// reference's initial pose. With `servo_on = false` the servo is never updated: the open-loop
/// controller alone (the tracker still measures, for comparison).
#[allow(clippy::too_many_arguments)]
pub fn run_visual_servo(
    plant: &Model,
    controller: &Model,
    reference: &dyn Fn(f64) -> [f64; 3],
    servo: &mut VisualServo,
    tracker: &mut OpticalTracker,
    servo_on: bool,
    dt: f64,
    duration: f64,
) -> Result<Vec<LoopSample>, LoopError> {
    for (name, value) in [("dt", dt), ("duration", duration)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(LoopError::Parameter { name, value });
        }
    }
    let steps = (duration / dt).round() as usize;
    let mut state = plant.initial_state(reference(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(plant.n_tendons());
    let mut out = Vec::with_capacity(steps);
    let mut theta_meas = None;
    let mut clock = ServoClock::new(servo.gains().sample_period, 0.0);
    for k in 0..steps {
        let t = k as f64 * dt;
        let control = |source| LoopError::Control { time: t, source };
        let theta_ref = reference(t);
        clock.record(t, theta_ref);
        tracker.capture(t, &state.q).map_err(control)?;
        for m in tracker.deliver(t) {
            theta_meas = Some(m.theta);
            let reference_then = clock.frame(m.t_capture).map_err(control)?;
            if let (true, Some(r)) = (servo_on, reference_then) {
                servo.update(controller, r, &m.q).map_err(control)?;
            }
        }
        inputs.h = servo.command(controller, theta_ref).map_err(control)?;
        let o = plant.outputs(&state, &inputs);
        out.push(LoopSample {
            t,
            theta_ref,
            theta: o.theta,
            theta_meas,
            error: angle_between(&state.q, &quaternion_from_angles(theta_ref)),
            h: inputs.h.clone(),
            tensions: o.tensions,
        });
        plant
            .step(&mut state, dt, &inputs)
            .map_err(|source| LoopError::Plant { time: t, source })?;
    }
    Ok(out)
}
