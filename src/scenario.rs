//! Scenarios: the paper's open-loop experiments driven through the model, sampled at a fixed
//! communication step with the inputs held between samples (as an FMU importer does).

use crate::geometry::kinematics::{actuator_positions, rest_lengths};
use crate::geometry::rotation::{quaternion_wxyz, rotation_from_angles};
use crate::mechanics::stretch_for_tension;
use crate::statics::{min_pretension, StaticsError};
use crate::{Inputs, Model, State, StepError, Vec3};
use std::io::Write;

/// The reference orientation of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// `theta[axis] = amplitude sin(2 pi frequency t)` (rad, Hz), the other angles 0: the paper's Figs. 4-5.
    Sine {
        /// 0 = theta1, 1 = theta2, 2 = theta3.
        axis: usize,
        /// Amplitude (rad).
        amplitude: f64,
        /// Frequency (Hz).
        frequency: f64,
    },
    /// A step to `theta` (rad) at t = 0.
    Step {
        /// Target angles `[theta1, theta2, theta3]` (rad).
        theta: [f64; 3],
    },
}

impl Reference {
    /// The reference angles at time t (s).
    pub fn theta(&self, t: f64) -> [f64; 3] {
        match *self {
            Reference::Sine {
                axis,
                amplitude,
                frequency,
            } => {
                let mut th = [0.0; 3];
                th[axis] = amplitude * (2.0 * std::f64::consts::PI * frequency * t).sin();
                th
            }
            Reference::Step { theta } => theta,
        }
    }
}

/// A run: reference, duration, communication step and pretension.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// What the open-loop controller is asked to follow.
    pub reference: Reference,
    /// Simulated time (s).
    pub duration: f64,
    /// Communication step (s): the controller's sample period; inputs are held in between.
    pub dt: f64,
    /// Minimum pretension t_min (N) added by eqs. 9-10; 0 is the paper's "no pretension" (eqs. 1-2 only).
    pub t_min: f64,
}

impl Scenario {
    /// The benchmark scenario of the README: theta1 = 20 deg sin(2 pi 0.5 t) for 10 s, 1 ms
    /// communication step, 5 N minimum pretension so every tendon stays taut.
    pub fn paper_sine() -> Scenario {
        Scenario {
            reference: Reference::Sine {
                axis: 0,
                amplitude: 20f64.to_radians(),
                frequency: 0.5,
            },
            duration: 10.0,
            dt: 1e-3,
            t_min: 5.0,
        }
    }
}

/// Why a scenario could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The pretension could not be computed at a reference pose.
    #[error("at t = {time} s: {source}")]
    Statics {
        /// Time (s).
        time: f64,
        /// Cause.
        source: StaticsError,
    },
    /// The integrator refused a step.
    #[error("at t = {time} s: {source}")]
    Step {
        /// Time (s).
        time: f64,
        /// Cause.
        source: StepError,
    },
    /// Duration or step not positive and finite.
    #[error("{0}")]
    Bad(String),
}

/// The open-loop command for reference angles `theta` (rad): `h = h_kin(theta) + h_t` with
/// `h_kin = L0 - L(R)` (eqs. 1-2) and, when `t_min > 0`, the stretch `h_t = K^-1 t` (eq. 10) of the
/// minimum-pretension tensions `t` (eq. 9) with the model's length-dependent stiffness.
pub fn open_loop_command(
    model: &Model,
    theta: [f64; 3],
    t_min: f64,
) -> Result<Vec<f64>, StaticsError> {
    let rot = rotation_from_angles(theta);
    let layout = model.layout();
    let mut h = actuator_positions(layout, &rot);
    if t_min > 0.0 {
        let t = min_pretension(layout, &rot, t_min, &Vec3::zeros())?;
        let l0 = rest_lengths(layout);
        let p = model.params();
        for n in 0..h.len() {
            h[n] += stretch_for_tension(t[n], p.ea, p.l_route, l0[n], h[n]);
        }
    }
    Ok(h)
}

/// One sample of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Reference angles (rad).
    pub theta_ref: [f64; 3],
    /// Angles (rad).
    pub theta: [f64; 3],
    /// Angular velocity, F (rad/s).
    pub omega: [f64; 3],
    /// Quaternion `[w, x, y, z]`.
    pub q: [f64; 4],
    /// Tensions (N).
    pub tensions: Vec<f64>,
    /// Arc lengths (m).
    pub arc_lengths: Vec<f64>,
    /// Actuator positions applied over the following step (m).
    pub h: Vec<f64>,
}

/// Runs a scenario from rest at the reference's initial pose, holding the command over each step.
/// Calls `progress(fraction)` now and then.
pub fn run(
    model: &Model,
    sc: &Scenario,
    mut progress: impl FnMut(f64),
) -> Result<Vec<Sample>, ScenarioError> {
    if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.dt.is_finite() && sc.dt > 0.0) {
        return Err(ScenarioError::Bad(format!(
            "duration ({} s) and dt ({} s) must be finite and > 0",
            sc.duration, sc.dt
        )));
    }
    let steps = (sc.duration / sc.dt).round() as usize;
    let mut state: State = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(model.n_tendons());
    let mut out = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * sc.dt;
        let theta_ref = sc.reference.theta(t);
        inputs.h = open_loop_command(model, theta_ref, sc.t_min)
            .map_err(|source| ScenarioError::Statics { time: t, source })?;
        let o = model.outputs(&state, &inputs);
        out.push(Sample {
            t,
            theta_ref,
            theta: o.theta,
            omega: [o.omega.x, o.omega.y, o.omega.z],
            q: quaternion_wxyz(&state.q),
            tensions: o.tensions,
            arc_lengths: o.arc_lengths,
            h: inputs.h.clone(),
        });
        if k == steps {
            break;
        }
        model
            .step(&mut state, sc.dt, &inputs)
            .map_err(|source| ScenarioError::Step { time: t, source })?;
        if k % 256 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    Ok(out)
}

/// The commands of a scenario, precomputed (so that a benchmark times the integrator alone).
pub fn commands(model: &Model, sc: &Scenario) -> Result<Vec<Vec<f64>>, ScenarioError> {
    let steps = (sc.duration / sc.dt).round() as usize;
    (0..steps)
        .map(|k| {
            let t = k as f64 * sc.dt;
            open_loop_command(model, sc.reference.theta(t), sc.t_min)
                .map_err(|source| ScenarioError::Statics { time: t, source })
        })
        .collect()
}

/// Steps a model through precomputed commands and returns the orientation after each step.
pub fn replay(
    model: &Model,
    sc: &Scenario,
    commands: &[Vec<f64>],
) -> Result<Vec<nalgebra::UnitQuaternion<f64>>, ScenarioError> {
    let mut state = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(model.n_tendons());
    let mut out = Vec::with_capacity(commands.len());
    for (k, h) in commands.iter().enumerate() {
        inputs.h.copy_from_slice(h);
        model
            .step(&mut state, sc.dt, &inputs)
            .map_err(|source| ScenarioError::Step {
                time: k as f64 * sc.dt,
                source,
            })?;
        out.push(state.q);
    }
    Ok(out)
}

/// Writes samples as CSV: `t, theta_ref1..3, theta1..3, omega_x..z, q_w..q_z, t1..tN, L1..LN, h1..hN` (SI).
pub fn write_csv(w: &mut impl Write, samples: &[Sample]) -> std::io::Result<()> {
    let n = samples.first().map_or(0, |s| s.h.len());
    let mut head = vec![
        "t".to_string(),
        "theta_ref1".into(),
        "theta_ref2".into(),
        "theta_ref3".into(),
        "theta1".into(),
        "theta2".into(),
        "theta3".into(),
        "omega_x".into(),
        "omega_y".into(),
        "omega_z".into(),
        "q_w".into(),
        "q_x".into(),
        "q_y".into(),
        "q_z".into(),
    ];
    for prefix in ["t", "L", "h"] {
        head.extend((1..=n).map(|i| format!("{prefix}{i}")));
    }
    writeln!(w, "{}", head.join(","))?;
    for s in samples {
        let mut row: Vec<f64> = vec![s.t];
        row.extend(s.theta_ref);
        row.extend(s.theta);
        row.extend(s.omega);
        row.extend(s.q);
        row.extend(&s.tensions);
        row.extend(&s.arc_lengths);
        row.extend(&s.h);
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.9e}")).collect();
        writeln!(w, "{}", cells.join(","))?;
    }
    Ok(())
}

/// The scenario's command as a smooth (C1) signal: cubic Hermite through the command sampled every
/// `sc.dt`, which is the exact command to within about `dt^4 |h''''|` (far below 1e-12 m here).
pub fn smooth_command(model: &Model, sc: &Scenario) -> Result<crate::HermiteInput, ScenarioError> {
    let steps = (sc.duration / sc.dt).round() as usize;
    let samples = (0..=steps)
        .map(|k| {
            let t = k as f64 * sc.dt;
            open_loop_command(model, sc.reference.theta(t), sc.t_min)
                .map_err(|source| ScenarioError::Statics { time: t, source })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(crate::HermiteInput::new(0.0, sc.dt, samples))
}

/// Integrates a scenario under a smooth command, recording the orientation every `sample` seconds.
pub fn replay_smooth(
    model: &Model,
    sc: &Scenario,
    command: &crate::HermiteInput,
    sample: f64,
) -> Result<Vec<nalgebra::UnitQuaternion<f64>>, ScenarioError> {
    let mut state = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let n = (sc.duration / sample).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        model
            .advance(&mut state, sample, command)
            .map_err(|source| ScenarioError::Step {
                time: k as f64 * sample,
                source,
            })?;
        out.push(state.q);
    }
    Ok(out)
}
