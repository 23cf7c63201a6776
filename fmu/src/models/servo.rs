//! `TendonJointServo`: the library's visual servo (eq. 12).
//!
//! It updates its integral either once per new frame (frame-triggered: `t_meas` wired from the
//! tracker's `t_capture`; the update compares the frame with the servo's `theta_ref` input at the
//! frame's capture time, as `control::closed_loop` does) or, while `t_meas` keeps its start value
//! [`T_MEAS_UNWIRED`] (not wired), once per `sample_period` against the current reference (the
//! same as the library for latency 0). When to update, and against which reference, is
//! [`SampleClock`]'s.

use super::sampled::{input_refused, nominal_model, open_loop, refused, three, Control};
use crate::error::{FmuError, FmuResult, ReferenceError};
use crate::values::Values;
use modeldescription::servo::{Role, T_MEAS_UNWIRED};
use modeldescription::N_TENDONS;
use std::collections::VecDeque;
use tendon_joint::control::{ServoGains, VisualServo};
use tendon_joint::rotation::quaternion_from_angles;
use tendon_joint::Model;

/// The servo, built from its parameters.
#[derive(Debug)]
pub struct Servo {
    model: Model,
    servo: Box<VisualServo>,
    clock: SampleClock,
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
            clock: SampleClock::new(gains.sample_period, start_time),
        })
    }

    fn sample(&mut self, v: &Values<Role>, time: f64) -> FmuResult {
        let theta_ref = three(v, Role::ThetaRef);
        let Some(theta_ref) = self.clock.due(time, v.of(Role::TMeas), theta_ref)? else {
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

/// How many `theta_ref` samples a frame-triggered servo keeps at most: the reference at a frame's
/// capture time must still be among them when the frame arrives, i.e. the tracker's latency must be
/// below this many communication steps (65 s at 1 ms). Older samples are dropped as soon as
/// `t_meas` passes them.
pub const REFERENCE_HISTORY: usize = 1 << 16;

/// The servo's sample clock and its reference history: when the servo updates, and against which
/// reference.
#[derive(Debug)]
pub struct SampleClock {
    period: f64,
    start: f64,
    /// Index of the next sample (at start + k * period) on the servo's own clock.
    next: u64,
    /// Frame-triggered: the `theta_ref` inputs at the servo's sample times, oldest first, from the
    /// one at or before the latest `t_meas` on (at most [`REFERENCE_HISTORY`]).
    history: VecDeque<(f64, [f64; 3])>,
    /// Frame-triggered: the time of the last sample taken (-inf: none yet).
    last_sample: f64,
    /// Frame-triggered: the capture time of the last frame updated with (-inf: none yet).
    last_frame: f64,
}

impl SampleClock {
    pub fn new(period: f64, start: f64) -> SampleClock {
        SampleClock {
            period,
            start,
            next: 0,
            history: VecDeque::new(),
            last_sample: f64::NEG_INFINITY,
            last_frame: f64::NEG_INFINITY,
        }
    }

    /// At `time`, with the inputs `t_meas` and `theta_ref`: the reference to update against, if
    /// an update is due.
    pub fn due(
        &mut self,
        time: f64,
        t_meas: f64,
        theta_ref: [f64; 3],
    ) -> FmuResult<Option<[f64; 3]>> {
        let tol = 1e-9 * self.period;
        if t_meas == T_MEAS_UNWIRED {
            let due = self.start + self.next as f64 * self.period;
            if time < due - tol {
                return Ok(None);
            }
            let k_now = ((time - self.start) / self.period + 1e-9).floor().max(0.0) as u64;
            self.next = k_now.max(self.next) + 1;
            return Ok(Some(theta_ref));
        }
        // frame-triggered: one sample per instant, the first call at `time`
        if time <= self.last_sample {
            return Ok(None);
        }
        self.last_sample = time;
        if self.history.len() == REFERENCE_HISTORY {
            self.history.pop_front();
        }
        self.history.push_back((time, theta_ref));
        // a new frame: captured after the last one, and not before the start (the tracker shows
        // a capture time before its start time until its first frame)
        let new_frame = t_meas > self.last_frame && t_meas >= self.start - tol;
        let reference =
            if new_frame {
                Some(
                    reference_at(&self.history, t_meas, tol)
                        .map_err(|why| FmuError::TMeasRefused { time, t_meas, why })?,
                )
            } else {
                None
            };
        // keep the sample at or before t_meas and the later ones (t_meas only grows)
        while self.history.len() > 1 && self.history[1].0 <= t_meas + tol {
            self.history.pop_front();
        }
        if reference.is_some() {
            self.last_frame = t_meas;
        }
        Ok(reference)
    }
}

/// The reference at `t` from `history` (times increasing): the sample at `t` (within `tol`), else
/// the linear interpolation between the samples around `t`.
fn reference_at(
    history: &VecDeque<(f64, [f64; 3])>,
    t: f64,
    tol: f64,
) -> Result<[f64; 3], ReferenceError> {
    let i = history.partition_point(|(ti, _)| *ti < t - tol);
    let Some(&(t1, r1)) = history.get(i) else {
        return Err(ReferenceError::AfterLatest {
            latest: history.back().map_or(f64::NAN, |h| h.0),
        });
    };
    if (t1 - t).abs() <= tol {
        return Ok(r1);
    }
    if i == 0 {
        return Err(ReferenceError::BeforeOldest {
            oldest: t1,
            kept: REFERENCE_HISTORY,
        });
    }
    let (t0, r0) = history[i - 1];
    let a = (t - t0) / (t1 - t0);
    Ok([0, 1, 2].map(|j| r0[j] + a * (r1[j] - r0[j])))
}
