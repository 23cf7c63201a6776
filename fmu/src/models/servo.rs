//! `TendonJointServo`: the library's visual servo (eq. 12).
//!
//! It updates its integral either once per new frame (frame-triggered: `t_meas` wired from the
//! tracker's `t_capture`; the update compares the frame with the servo's `theta_ref` input at the
//! frame's capture time, as `control::closed_loop` does) or, while `t_meas` keeps its start value
//! [`T_MEAS_UNWIRED`] (not wired), once per `sample_period` against the current reference (the
//! same as the library for latency 0). When to update, and against which reference, is the
//! library's [`ServoClock`], the same code the library's closed loop runs.

use super::sampled::{input_refused, nominal_model, open_loop, refused, three, Control};
use crate::error::{FmuError, FmuResult};
use crate::values::Values;
use modeldescription::servo::{Role, T_MEAS_UNWIRED};
use modeldescription::N_TENDONS;
use tendon_joint::control::{ServoClock, ServoGains, VisualServo};
use tendon_joint::geometry::rotation::quaternion_from_angles;
use tendon_joint::Model;

/// The servo, built from its parameters.
#[derive(Debug)]
pub struct Servo {
    model: Model,
    servo: Box<VisualServo>,
    clock: ServoClock,
}

impl Control for Servo {
    type Role = Role;

    fn build(v: &Values<Role>, start_time: f64) -> FmuResult<Self> {
        let open_loop = open_loop(v.of(Role::TMin))?;
        let imax = v.of(Role::IntegralMax);
        let gains = ServoGains {
            kp: v.of(Role::Kp),
            ki_neg: v.of(Role::KiNeg),
            ki_pos: v.of(Role::KiPos),
            integral_min: v.of(Role::IntegralMin),
            // the largest double stands for the library's +infinity
            integral_max: if imax == f64::MAX {
                f64::INFINITY
            } else {
                imax
            },
            sample_period: v.of(Role::SamplePeriod),
        };
        let servo = VisualServo::new(gains, open_loop, N_TENDONS).map_err(refused)?;
        Ok(Servo {
            model: nominal_model()?,
            servo: Box::new(servo),
            clock: ServoClock::new(gains.sample_period, start_time),
        })
    }

    fn sample(&mut self, v: &Values<Role>, time: f64) -> FmuResult {
        let theta_ref = three(v, Role::ThetaRef);
        let t_meas = v.of(Role::TMeas);
        let due = if t_meas == T_MEAS_UNWIRED {
            // on the servo's own clock
            self.clock
                .tick(time, theta_ref)
                .map_err(|e| input_refused(time, e))?
        } else if self.clock.record(time, theta_ref) {
            // frame-triggered, once per instant: the reference at the frame's capture time
            self.clock
                .frame(t_meas)
                .map_err(|e| input_refused(time, e))?
        } else {
            None
        };
        let Some(theta_ref) = due else {
            return Ok(());
        };
        let meas = three(v, Role::ThetaMeas);
        if let Some(j) = meas.iter().position(|x| !x.is_finite()) {
            return Err(FmuError::not_finite(
                format!("input theta_meas{}", j + 1),
                meas[j],
            ));
        }
        self.servo
            .update(&self.model, theta_ref, &quaternion_from_angles(meas))
            .map_err(|e| input_refused(time, e))?;
        Ok(())
    }

    /// h1..h4.
    fn outputs(&mut self, v: &Values<Role>, time: f64) -> FmuResult<Vec<f64>> {
        self.servo
            .command(&self.model, three(v, Role::ThetaRef))
            .map_err(|e| input_refused(time, e))
    }

    fn output_index(role: Role) -> Option<usize> {
        match role {
            Role::Command(k) => Some(k),
            _ => None,
        }
    }
}
