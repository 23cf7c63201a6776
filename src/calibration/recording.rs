//! A [`Recording`] of a rig: the actuator commands it held and the tracker frames it measured; its
//! CSV layout; and the rig simulated through the dynamics the FMU runs ([`predict`]), with a
//! seeded tracker for a virtual rig ([`record_virtual`]).
//!
//! # The CSV layout
//! One header line naming the columns, then one row per sample; lines starting with `#` are
//! comments. The columns, in any order:
//! * `t`: time (s), non-decreasing down the file;
//! * `h1` .. `hN` (N >= 4): the actuator positions commanded at t (m, a pull positive);
//! * `theta1`, `theta2`, `theta3` (optional): the joint's angles measured at t (rad, contract
//!   convention `R = Rz(theta2) Ry(theta1) Rx(theta3)`).
//!
//! A row may fill the h columns, the theta columns or both; a group left empty on a row means no
//! such sample then. A command is held by the rig until the next one. A sample with a non-finite
//! value (`nan`, `inf`) is skipped and counted ([`Recording::skipped`]); a group filled in part, a
//! cell that is not a number, or time running backwards is an error naming the file and line.

use super::error::CalibrationError;
use crate::control::tracker::{OpticalTracker, TrackerSpec};
use crate::equilibrium::{static_forward_kinematics, FkOptions};
use crate::geometry::rotation::angles_from_quaternion;
use crate::{FixedPlan, Inputs, Model, State, Vec3};
use nalgebra::UnitQuaternion;
use std::path::Path;

use super::rig::RigParams;

/// One actuator command: positions h_n (m) from time `t` (s) on.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandSample {
    /// Time (s).
    pub t: f64,
    /// Commanded actuator positions (m), one per tendon.
    pub h: Vec<f64>,
}

/// One tracker frame: the joint's measured angles at time `t` (the pose the frame shows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    /// `[theta1, theta2, theta3]` (rad).
    pub theta: [f64; 3],
}

/// A rig's recording: what it was commanded and what its tracker saw.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Recording {
    /// Commands, strictly increasing in t.
    pub commands: Vec<CommandSample>,
    /// Tracker frames, strictly increasing in t.
    pub frames: Vec<Frame>,
    /// Samples skipped because a value was not finite, or (from a stream) because one did not
    /// come after the last.
    pub skipped: usize,
}

impl Recording {
    /// Appends a command of a stream (measured/tendon); one not after the last (a replay) is
    /// counted as skipped. Returns whether it was taken.
    pub fn push_command(&mut self, t: f64, h: &[f64]) -> bool {
        let after = self.commands.last().is_none_or(|c| c.t < t);
        if after {
            self.commands.push(CommandSample { t, h: h.to_vec() });
        } else {
            self.skipped += 1;
        }
        after
    }

    /// Appends a tracker frame of a stream (measured/joint); one not after the last (a replay) is
    /// counted as skipped. Returns whether it was taken.
    pub fn push_frame(&mut self, t: f64, theta: [f64; 3]) -> bool {
        let after = self.frames.last().is_none_or(|f| f.t < t);
        if after {
            self.frames.push(Frame { t, theta });
        } else {
            self.skipped += 1;
        }
        after
    }

    /// The number of tendons (of the first command; 0 when there is none).
    pub fn n_tendons(&self) -> usize {
        self.commands.first().map_or(0, |c| c.h.len())
    }

    /// Drops an idle start: when the first two or more commands are the same, they go, so that
    /// the recording starts at the first command that moved the rig (a rig recorded before its
    /// driver started holds one position, often all zero with every tendon slack, where no static
    /// equilibrium starts the simulation). Returns how many commands were dropped.
    pub fn trim_idle_start(&mut self) -> usize {
        let Some(first) = self.commands.first() else {
            return 0;
        };
        let same = self.commands.iter().take_while(|c| c.h == first.h).count();
        if same < 2 || same == self.commands.len() {
            return 0;
        }
        self.commands.drain(..same);
        same
    }

    /// The frames within the commands' span (the ones a simulation of the commands can predict).
    pub fn usable_frames(&self) -> &[Frame] {
        let (Some(first), Some(last)) = (self.commands.first(), self.commands.last()) else {
            return &[];
        };
        let lo = self.frames.partition_point(|f| f.t < first.t);
        let hi = self.frames.partition_point(|f| f.t <= last.t);
        &self.frames[lo..hi.max(lo)]
    }

    /// Parses the CSV layout of this module; `name` names the source in errors.
    pub fn from_csv_str(text: &str, name: &str) -> Result<Recording, CalibrationError> {
        let err = |line: usize, message: String| CalibrationError::Parse {
            path: name.to_string(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hline, header) = lines.next().ok_or_else(|| {
            err(
                0,
                "no header line (t,h1,..,hN[,theta1,theta2,theta3])".into(),
            )
        })?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        let find = |c: &str| cols.iter().position(|x| *x == c);
        let t_col = find("t").ok_or_else(|| err(hline, "no column `t`".into()))?;
        let mut h_cols = Vec::new();
        while let Some(c) = find(&format!("h{}", h_cols.len() + 1)) {
            h_cols.push(c);
        }
        if h_cols.len() < 4 {
            return Err(err(
                hline,
                format!(
                    "columns h1..hN with N >= 4 expected, found {} (header: {header})",
                    h_cols.len()
                ),
            ));
        }
        let th_cols: Vec<Option<usize>> = ["theta1", "theta2", "theta3"]
            .iter()
            .map(|c| find(c))
            .collect();
        let th_cols: Option<Vec<usize>> = match th_cols.iter().filter(|c| c.is_some()).count() {
            0 => None,
            3 => Some(th_cols.into_iter().flatten().collect()),
            _ => return Err(err(hline, "theta1, theta2 and theta3 go together".into())),
        };
        for (i, c) in cols.iter().enumerate() {
            if i != t_col
                && !h_cols.contains(&i)
                && !th_cols.as_ref().is_some_and(|t| t.contains(&i))
            {
                return Err(err(hline, format!("unknown column `{c}`")));
            }
        }
        let mut rec = Recording::default();
        let mut last_t = f64::NEG_INFINITY;
        for (ln, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != cols.len() {
                return Err(err(
                    ln,
                    format!("{} cells, the header has {}", cells.len(), cols.len()),
                ));
            }
            let num = |i: usize| -> Result<Option<f64>, CalibrationError> {
                let c = cells[i];
                if c.is_empty() {
                    return Ok(None);
                }
                c.parse::<f64>()
                    .map(Some)
                    .map_err(|_| err(ln, format!("`{}` = `{c}` is not a number", cols[i])))
            };
            let t = num(t_col)?.ok_or_else(|| err(ln, "empty `t`".into()))?;
            if !t.is_finite() {
                rec.skipped += 1;
                continue;
            }
            if t < last_t {
                return Err(err(
                    ln,
                    format!("t = {t} s runs backwards (after {last_t} s)"),
                ));
            }
            last_t = t;
            let group = |idx: &[usize]| -> Result<Option<Vec<f64>>, CalibrationError> {
                let v: Vec<Option<f64>> = idx.iter().map(|&i| num(i)).collect::<Result<_, _>>()?;
                match v.iter().filter(|x| x.is_some()).count() {
                    0 => Ok(None),
                    n if n == v.len() => Ok(Some(v.into_iter().flatten().collect())),
                    _ => Err(err(
                        ln,
                        format!(
                            "{} filled in part",
                            idx.iter().map(|&i| cols[i]).collect::<Vec<_>>().join(",")
                        ),
                    )),
                }
            };
            if let Some(h) = group(&h_cols)? {
                if h.iter().all(|v| v.is_finite()) {
                    if rec.commands.last().is_some_and(|c| c.t >= t) {
                        return Err(err(ln, format!("two commands at t = {t} s")));
                    }
                    rec.commands.push(CommandSample { t, h });
                } else {
                    rec.skipped += 1;
                }
            }
            if let Some(cols) = &th_cols {
                if let Some(th) = group(cols)? {
                    if th.iter().all(|v| v.is_finite()) {
                        if rec.frames.last().is_some_and(|f| f.t >= t) {
                            return Err(err(ln, format!("two frames at t = {t} s")));
                        }
                        rec.frames.push(Frame {
                            t,
                            theta: [th[0], th[1], th[2]],
                        });
                    } else {
                        rec.skipped += 1;
                    }
                }
            }
        }
        Ok(rec)
    }

    /// Reads a recording in the CSV layout of this module.
    pub fn load_csv(path: &Path) -> Result<Recording, CalibrationError> {
        let p = path.display().to_string();
        let text = super::error::read_text(path)?;
        Recording::from_csv_str(&text, &p)
    }

    /// The recording in the CSV layout (full precision; commands and frames at one t share a row).
    pub fn to_csv_string(&self) -> String {
        let n = self.n_tendons();
        let mut s = String::from("t");
        for i in 1..=n {
            s += &format!(",h{i}");
        }
        if !self.frames.is_empty() {
            s += ",theta1,theta2,theta3";
        }
        s.push('\n');
        let (mut i, mut j) = (0, 0);
        while i < self.commands.len() || j < self.frames.len() {
            let tc = self.commands.get(i).map_or(f64::INFINITY, |c| c.t);
            let tf = self.frames.get(j).map_or(f64::INFINITY, |f| f.t);
            let t = tc.min(tf);
            s += &format!("{t}");
            if tc == t {
                for v in &self.commands[i].h {
                    s += &format!(",{v}");
                }
                i += 1;
            } else {
                s += &",".repeat(n);
            }
            if !self.frames.is_empty() {
                if tf == t {
                    let th = self.frames[j].theta;
                    s += &format!(",{},{},{}", th[0], th[1], th[2]);
                    j += 1;
                } else {
                    s += ",,,";
                }
            }
            s.push('\n');
        }
        s
    }

    /// Writes the recording as CSV.
    pub fn save_csv(&self, path: &Path) -> Result<(), CalibrationError> {
        std::fs::write(path, self.to_csv_string()).map_err(|source| CalibrationError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

/// How [`predict_with`] integrates eq. 7 between commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integration {
    /// The model's own integrator, to its tolerance ([`Model::step`]).
    Model,
    /// Equal steps of the exponential method without error control, as the plan says
    /// ([`Model::step_fixed`], [`FixedPlan`]; each prediction starts from a copy of it). Nothing
    /// is chosen by an error estimate, so the prediction is a smooth function of the
    /// parameters, as finite differences need. With dry friction on, the model's own integrator
    /// (stick and slip are events).
    Fixed(FixedPlan),
}

/// The joint's orientation at each of `frame_times` (s, non-decreasing, within the commands'
/// span) when the rig holds each of `commands` until the next (the model's actuator offsets
/// apply): eq. 7 through [`Model::step`], from rest at the static equilibrium of the first command
/// (the rig at rest when the recording starts).
pub fn predict(
    model: &Model,
    commands: &[CommandSample],
    frame_times: &[f64],
) -> Result<Vec<UnitQuaternion<f64>>, CalibrationError> {
    predict_with(model, commands, frame_times, Integration::Model)
}

/// [`predict`], integrated as `how` says.
pub fn predict_with(
    model: &Model,
    commands: &[CommandSample],
    frame_times: &[f64],
    how: Integration,
) -> Result<Vec<UnitQuaternion<f64>>, CalibrationError> {
    let n = model.n_tendons();
    let first = commands
        .first()
        .ok_or_else(|| CalibrationError::option("commands", "the recording has no command"))?;
    let mut inputs = Inputs::zeros(n);
    let set = |inputs: &mut Inputs, c: &CommandSample| -> Result<(), CalibrationError> {
        if c.h.len() != n {
            return Err(CalibrationError::option(
                "commands",
                format!("{} positions at t = {} s for {n} tendons", c.h.len(), c.t),
            ));
        }
        inputs.h.copy_from_slice(&c.h);
        Ok(())
    };
    set(&mut inputs, first)?;
    let eq = static_forward_kinematics(model, &inputs.h, &Vec3::zeros(), &FkOptions::default())
        .map_err(|e| CalibrationError::Statics {
            time: first.t,
            message: format!("the starting equilibrium: {e}"),
        })?;
    let mut state: State = model.initial_state(eq.theta, Vec3::zeros());
    state.time = first.t;
    let mut plan = match how {
        Integration::Model => None,
        Integration::Fixed(plan) => Some(plan),
    };
    let mut advance = |state: &mut State, inputs: &Inputs, to: f64| {
        let dt = to - state.time;
        if dt > 1e-12 {
            let time = state.time;
            match plan.as_mut() {
                None => model.step(state, dt, inputs),
                Some(plan) => model.step_fixed(state, dt, inputs, plan),
            }
            .map_err(|source| CalibrationError::Step { time, source })?;
            state.time = to;
        }
        Ok::<(), CalibrationError>(())
    };
    let mut k = 0;
    let mut out = Vec::with_capacity(frame_times.len());
    for &tf in frame_times {
        if tf < first.t || !tf.is_finite() {
            return Err(CalibrationError::option(
                "frames",
                format!(
                    "a frame at t = {tf} s, before the first command ({} s)",
                    first.t
                ),
            ));
        }
        while let Some(next) = commands.get(k + 1).filter(|c| c.t <= tf) {
            advance(&mut state, &inputs, next.t)?;
            k += 1;
            set(&mut inputs, next)?;
        }
        advance(&mut state, &inputs, tf)?;
        out.push(state.q);
    }
    Ok(out)
}

/// What `rig`'s tracker reports over `commands` at `frame_times`: [`predict`] through the rig's
/// tracker registration ([`Registration::seen`](crate::geometry::Registration::seen)).
pub fn predict_seen(
    rig: &RigParams,
    commands: &[CommandSample],
    frame_times: &[f64],
) -> Result<Vec<UnitQuaternion<f64>>, CalibrationError> {
    predict_seen_with(rig, commands, frame_times, Integration::Model)
}

/// [`predict_seen`], integrated as `how` says.
pub fn predict_seen_with(
    rig: &RigParams,
    commands: &[CommandSample],
    frame_times: &[f64],
    how: Integration,
) -> Result<Vec<UnitQuaternion<f64>>, CalibrationError> {
    let reg = rig.params.registration;
    Ok(predict_with(&rig.model()?, commands, frame_times, how)?
        .iter()
        .map(|q| reg.seen(q))
        .collect())
}

/// Measured minus predicted angles (rad, each wrapped to (-pi, pi]), frame by frame: `frames`
/// against `seen`, the tracker's view of the prediction at their times ([`predict_seen`]).
pub(crate) fn angle_errors(frames: &[Frame], seen: &[UnitQuaternion<f64>]) -> Vec<[f64; 3]> {
    frames
        .iter()
        .zip(seen)
        .map(|(f, q)| {
            let th = angles_from_quaternion(q);
            std::array::from_fn(|i| {
                let e = f.theta[i] - th[i];
                e.sin().atan2(e.cos())
            })
        })
        .collect()
}

/// `rig`'s residual on `rec`, whitened: per angle, the RMS over the usable frames of the
/// measured minus predicted angle over the tracker's noise `sigma` (rad), so that 1 is the
/// noise. The residual of the truth is the floor a fit can reach.
pub fn whitened_rms(
    rec: &Recording,
    rig: &RigParams,
    sigma: [f64; 3],
) -> Result<[f64; 3], CalibrationError> {
    check_sigmas(&sigma)?;
    let frames = rec.usable_frames();
    let times: Vec<f64> = frames.iter().map(|f| f.t).collect();
    let errors = angle_errors(frames, &predict_seen(rig, &rec.commands, &times)?);
    Ok(std::array::from_fn(|i| {
        let s: f64 = errors.iter().map(|e| (e[i] / sigma[i]).powi(2)).sum();
        (s / errors.len().max(1) as f64).sqrt()
    }))
}

/// Each of the tracker's three standard deviations must be finite and > 0 rad.
pub(crate) fn check_sigmas(sigma: &[f64; 3]) -> Result<(), CalibrationError> {
    for (i, s) in sigma.iter().enumerate() {
        if !(s.is_finite() && *s > 0.0) {
            return Err(CalibrationError::option(
                &format!("sigma[{}]", i + 1),
                format!("{s}: must be finite and > 0 rad"),
            ));
        }
    }
    Ok(())
}

/// A virtual rig's recording: `truth` driven by `commands`, seen through its registration by a seeded tracker with `spec`
/// (frames at `k / rate` within the commands' span, stamped with the instant they show).
pub fn record_virtual(
    truth: &RigParams,
    commands: &[CommandSample],
    spec: &TrackerSpec,
    seed: u64,
) -> Result<Recording, CalibrationError> {
    let mut tracker = OpticalTracker::new(*spec, seed)
        .map_err(|e| CalibrationError::option("tracker", e.to_string()))?;
    let (Some(first), Some(last)) = (commands.first(), commands.last()) else {
        return Err(CalibrationError::option("commands", "no command"));
    };
    let k0 = (first.t * spec.rate).ceil() as i64;
    let k1 = (last.t * spec.rate + 1e-9).floor() as i64;
    let times: Vec<f64> = (k0..=k1).map(|k| k as f64 / spec.rate).collect();
    let poses = predict_seen(truth, commands, &times)?;
    let frames = times
        .iter()
        .zip(&poses)
        .map(|(&t, q)| Frame {
            t,
            theta: tracker.measure(q).0,
        })
        .collect();
    Ok(Recording {
        commands: commands.to_vec(),
        frames,
        skipped: 0,
    })
}
