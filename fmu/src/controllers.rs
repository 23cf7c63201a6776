//! The controller and sensor models (`TendonJointController`, `TendonJointServo`,
//! `OpticalTracker`): thin adapters from a variable table's values to [`tendon_joint::control`].
//! The FMI state machine, argument checks, logging and the FFI wrappers are the plant's
//! ([`crate::instance::Instance`]); this module only maps values to the library and back.
//!
//! The controllers use the nominal joint, [`Params::prototype`] (no geometry parameters are
//! exported for them).
//!
//! Sampling: the tracker captures a frame once per `1 / rate` and shows the last delivered frame
//! with its capture time `t_capture`. The servo updates its integral either once per new frame
//! (frame-triggered: `t_meas` wired from the tracker's `t_capture`; the update compares the frame
//! with the servo's `theta_ref` input at the frame's capture time, as `control::closed_loop` does)
//! or, while `t_meas` keeps its start value [`T_MEAS_UNWIRED`] (not wired), once per
//! `sample_period` against the current reference (the same as the library for latency 0). The
//! sample at time t is taken from the inputs at t the first time an output is read at t, or at
//! doStep from t, whichever comes first: a master that sets the inputs, reads the outputs and then
//! steps (the library's own loop, `control::closed_loop`) reproduces the library.

use crate::instance::{FmuError, FmuResult};
use modeldescription::controllers::{T_CAPTURE_ROLE, T_MEAS_ROLE, T_MEAS_UNWIRED};
use modeldescription::{ModelKind, Role, Table, N_TENDONS};
use nalgebra::{Quaternion, UnitQuaternion};
use std::collections::VecDeque;
use tendon_joint::control::{
    ControlError, Distribution, LoadCompensation, OpenLoop, OpticalTracker, ServoGains,
    TrackerSpec, VisualServo,
};
use tendon_joint::rotation::quaternion_from_angles;
use tendon_joint::{Model, Params, Vec3};

/// A controller or sensor model, built from the parameter values at exitInitializationMode.
#[derive(Debug)]
pub enum Core {
    /// Open loop (eqs. 9-10), with load compensation (eq. 11) when Kg > 0.
    Controller {
        model: Model,
        open_loop: OpenLoop,
        compensation: Option<LoadCompensation>,
    },
    /// Visual servo (eq. 12).
    Servo {
        model: Model,
        servo: Box<VisualServo>,
        period: f64,
        start: f64,
        /// Index of the next sample (at start + k * period) on the servo's own clock.
        next: u64,
        /// Frame-triggered: the `theta_ref` inputs at the servo's sample times, oldest first,
        /// from the one at or before the latest `t_meas` on (at most [`REFERENCE_HISTORY`]).
        history: VecDeque<(f64, [f64; 3])>,
        /// Frame-triggered: the time of the last sample taken (-inf: none yet).
        last_sample: f64,
        /// Frame-triggered: the capture time of the last frame updated with (-inf: none yet).
        last_frame: f64,
    },
    /// Optical tracker.
    Tracker {
        tracker: Box<OpticalTracker>,
        /// The last delivered angles (zero before the first frame).
        last: [f64; 3],
        /// The capture time of the last delivered frame (one frame period before the start time
        /// before the first frame).
        t_capture: f64,
    },
}

/// How many `theta_ref` samples a frame-triggered servo keeps at most: the reference at a frame's
/// capture time must still be among them when the frame arrives, i.e. the tracker's latency must be
/// below this many communication steps (65 s at 1 ms). Older samples are dropped as soon as
/// `t_meas` passes them.
pub const REFERENCE_HISTORY: usize = 1 << 16;

/// The reference at `t` from `history` (times increasing): the sample at `t` (within `tol`), else
/// the linear interpolation between the samples around `t`. Err: why not (`t` outside the history).
fn reference_at(history: &VecDeque<(f64, [f64; 3])>, t: f64, tol: f64) -> Result<[f64; 3], String> {
    let i = history.partition_point(|(ti, _)| *ti < t - tol);
    let Some(&(t1, r1)) = history.get(i) else {
        return Err(format!(
            "it is after the servo's latest sample ({} s)",
            history.back().map_or(f64::NAN, |h| h.0)
        ));
    };
    if (t1 - t).abs() <= tol {
        return Ok(r1);
    }
    if i == 0 {
        return Err(format!(
            "it is before the oldest reference the servo keeps ({t1} s; it keeps the last \
{REFERENCE_HISTORY} samples)"
        ));
    }
    let (t0, r0) = history[i - 1];
    let a = (t - t0) / (t1 - t0);
    Ok([0, 1, 2].map(|j| r0[j] + a * (r1[j] - r0[j])))
}

/// Values by role from the table and the instance's value vector.
struct Values<'a> {
    table: &'a Table,
    values: &'a [f64],
}

impl Values<'_> {
    fn get(&self, role: Role) -> f64 {
        let i = self
            .table
            .index_of(self.table.vr_of(role))
            .expect("roles of the table have an index");
        self.values[i]
    }
    fn setting(&self, name: &'static str) -> f64 {
        self.get(Role::Setting(name))
    }
    fn theta(&self, f: fn(usize) -> Role) -> [f64; 3] {
        [self.get(f(0)), self.get(f(1)), self.get(f(2))]
    }
}

fn refused(e: ControlError) -> FmuError {
    match e.parameter() {
        Some(name) => FmuError::error(format!("parameter {name} is refused: {e}")),
        None => FmuError::error(format!("the parameters are refused: {e}")),
    }
}

/// An input the library refused, naming the input (the library names it as the FMU does:
/// `theta_ref1`, `t_obs3`, ...).
fn input_refused(time: f64, e: ControlError) -> FmuError {
    match e.parameter() {
        Some(name) => FmuError::error(format!("at t = {time} s: input {name} is refused: {e}")),
        None => FmuError::error(format!("at t = {time} s: the inputs are refused: {e}")),
    }
}

fn nominal_model() -> FmuResult<Model> {
    // Params::prototype() (fields the FMU does not set keep the prototype's values)
    Model::new(Params::prototype())
        .map_err(|e| FmuError::error(format!("the nominal joint is refused: {e}")))
}

impl Core {
    /// Build the model from the current parameter values; errors name the parameter.
    pub fn build(table: &Table, values: &[f64], start_time: f64) -> FmuResult<Core> {
        let v = Values { table, values };
        match table.kind() {
            ModelKind::Plant => Err(FmuError::error("the plant has no controller core")),
            ModelKind::Controller => {
                let open_loop = OpenLoop::new(v.setting("t_min"), Distribution::MinPretension)
                    .map_err(refused)?;
                let kg = v.setting("Kg");
                let compensation = if kg == 0.0 {
                    None
                } else {
                    Some(LoadCompensation::new(open_loop, kg).map_err(refused)?)
                };
                Ok(Core::Controller {
                    model: nominal_model()?,
                    open_loop,
                    compensation,
                })
            }
            ModelKind::Servo => {
                let open_loop = OpenLoop::new(v.setting("t_min"), Distribution::MinPretension)
                    .map_err(refused)?;
                let imax = v.setting("integral_max");
                let gains = ServoGains {
                    kp: v.setting("Kp"),
                    ki_neg: v.setting("Ki_neg"),
                    ki_pos: v.setting("Ki_pos"),
                    integral_min: v.setting("integral_min"),
                    integral_max: if imax == f64::MAX {
                        f64::INFINITY
                    } else {
                        imax
                    },
                    sample_period: v.setting("sample_period"),
                };
                let servo = VisualServo::new(gains, open_loop, N_TENDONS).map_err(refused)?;
                Ok(Core::Servo {
                    model: nominal_model()?,
                    servo: Box::new(servo),
                    period: gains.sample_period,
                    start: start_time,
                    next: 0,
                    history: VecDeque::new(),
                    last_sample: f64::NEG_INFINITY,
                    last_frame: f64::NEG_INFINITY,
                })
            }
            ModelKind::Tracker => {
                let seed = v.setting("seed");
                if !(seed.fract() == 0.0 && (0.0..=9_007_199_254_740_992.0).contains(&seed)) {
                    return Err(FmuError::error(format!(
                        "parameter seed = {seed} is refused: it must be an integer in 0 ..= 2^53"
                    )));
                }
                let spec = TrackerSpec {
                    rate: v.setting("rate"),
                    latency: v.setting("latency"),
                    position_error: v.setting("position_error"),
                    roll_lever_arm: v.setting("roll_lever_arm"),
                    tilt_lever_arm: v.setting("tilt_lever_arm"),
                    coverage: v.setting("coverage"),
                };
                let tracker = OpticalTracker::new(spec, seed as u64).map_err(refused)?;
                Ok(Core::Tracker {
                    tracker: Box::new(tracker),
                    last: [0.0; 3],
                    t_capture: start_time - 1.0 / spec.rate,
                })
            }
        }
    }

    /// Take the sample at `time` if one is due (servo, tracker), from the current inputs.
    pub fn sample(&mut self, table: &Table, values: &[f64], time: f64) -> FmuResult {
        let v = Values { table, values };
        match self {
            Core::Controller { .. } => Ok(()),
            Core::Servo {
                model,
                servo,
                period,
                start,
                next,
                history,
                last_sample,
                last_frame,
            } => {
                let tol = 1e-9 * *period;
                let t_meas = v.get(T_MEAS_ROLE);
                let frame_triggered = t_meas != T_MEAS_UNWIRED;
                let theta_ref = if frame_triggered {
                    // one sample per instant: the first call at `time`
                    if time <= *last_sample {
                        return Ok(());
                    }
                    *last_sample = time;
                    if history.len() == REFERENCE_HISTORY {
                        history.pop_front();
                    }
                    history.push_back((time, v.theta(Role::ThetaRef)));
                    // a new frame: captured after the last one, and not before the start (the
                    // tracker shows a capture time before its start time until its first frame)
                    let new_frame = t_meas > *last_frame && t_meas >= *start - tol;
                    let theta_ref = if new_frame {
                        Some(reference_at(history, t_meas, tol).map_err(|why| {
                            FmuError::error(format!(
                                "at t = {time} s: input t_meas = {t_meas} s is refused: {why}"
                            ))
                        })?)
                    } else {
                        None
                    };
                    // keep the sample at or before t_meas and the later ones (t_meas only grows)
                    while history.len() > 1 && history[1].0 <= t_meas + tol {
                        history.pop_front();
                    }
                    match theta_ref {
                        Some(r) => {
                            *last_frame = t_meas;
                            r
                        }
                        None => return Ok(()),
                    }
                } else {
                    let due = *start + *next as f64 * *period;
                    if time < due - tol {
                        return Ok(());
                    }
                    let k_now = ((time - *start) / *period + 1e-9).floor().max(0.0) as u64;
                    *next = k_now.max(*next) + 1;
                    v.theta(Role::ThetaRef)
                };
                let meas = v.theta(Role::ThetaMeas);
                if let Some(j) = meas.iter().position(|x| !x.is_finite()) {
                    return Err(FmuError::error(format!(
                        "input theta_meas{} = {} is not finite",
                        j + 1,
                        meas[j]
                    )));
                }
                servo
                    .update(model, theta_ref, &quaternion_from_angles(meas))
                    .map_err(|e| input_refused(time, e))?;
                Ok(())
            }
            Core::Tracker {
                tracker,
                last,
                t_capture,
            } => {
                let c = [
                    v.get(Role::QIn(0)),
                    v.get(Role::QIn(1)),
                    v.get(Role::QIn(2)),
                    v.get(Role::QIn(3)),
                ];
                let q = Quaternion::new(c[0], c[1], c[2], c[3]);
                let norm = q.norm();
                if !(norm.is_finite() && norm > 0.0) {
                    return Err(FmuError::error(format!(
                        "at t = {time} s: the inputs q_w, q_x, q_y, q_z = {c:?} are refused: zero or non-finite norm"
                    )));
                }
                tracker
                    .capture(time, &UnitQuaternion::new_normalize(q))
                    .map_err(|e| input_refused(time, e))?;
                if let Some(m) = tracker.deliver(time).last() {
                    *last = m.theta;
                    *t_capture = m.t_capture;
                }
                Ok(())
            }
        }
    }

    /// The outputs at `time` (after [`Core::sample`]): h1..h4, or theta_meas1..3 and t_capture
    /// for the tracker.
    pub fn outputs(&mut self, table: &Table, values: &[f64], time: f64) -> FmuResult<Vec<f64>> {
        self.sample(table, values, time)?;
        let v = Values { table, values };
        match self {
            Core::Controller {
                model,
                open_loop,
                compensation,
            } => {
                let theta_ref = v.theta(Role::ThetaRef);
                let c = match compensation {
                    None => open_loop.command(model, theta_ref, &Vec3::zeros()),
                    Some(lc) => {
                        let t_obs: Vec<f64> =
                            (0..N_TENDONS).map(|k| v.get(Role::TObs(k))).collect();
                        lc.command(model, theta_ref, &t_obs)
                    }
                }
                .map_err(|e| input_refused(time, e))?;
                Ok(c.h)
            }
            Core::Servo { model, servo, .. } => servo
                .command(model, v.theta(Role::ThetaRef))
                .map_err(|e| input_refused(time, e)),
            Core::Tracker {
                last, t_capture, ..
            } => Ok(vec![last[0], last[1], last[2], *t_capture]),
        }
    }

    /// Index of an output role in [`Core::outputs`].
    pub fn output_index(role: Role) -> Option<usize> {
        match role {
            Role::Command(k) => Some(k),
            Role::ThetaMeas(j) => Some(j),
            r if r == T_CAPTURE_ROLE => Some(3),
            _ => None,
        }
    }
}
