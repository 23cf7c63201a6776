//! Scenarios: the paper's open-loop experiments driven through the model, sampled at a fixed
//! communication step with the inputs held between samples (as an FMU importer does).

use crate::dynamics::InputSignal;
use crate::geometry::rotation::{quaternion_wxyz, rotation_from_angles};
use crate::mechanics::stretch_for_tension;
use crate::statics::{min_pretension, StaticsError};
use crate::{Inputs, Model, State, StepError, Vec3};
use std::io::Write;
use std::ops::ControlFlow;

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

    /// The paper's Fig. 4 conditions, 3 s of them: the same sine open loop without pretension
    /// (`t_min = 0`, eqs. 1-2 only), so that tendons go slack; the run of the friction bench and
    /// of the friction tests.
    pub fn paper_fig4() -> Scenario {
        Scenario {
            duration: 3.0,
            t_min: 0.0,
            ..Scenario::paper_sine()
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
    /// The caller's callback asked the run to stop.
    #[error("at t = {time} s: the run was stopped by its caller")]
    Cancelled {
        /// Time reached (s).
        time: f64,
    },
}

/// The most steps a run may take (its samples are kept in memory).
pub const MAX_STEPS: usize = 10_000_000;

/// The number of steps of `duration` (s) in steps of `dt` (s), both finite and > 0, at least 1 and
/// at most [`MAX_STEPS`].
fn step_count(duration: f64, dt: f64) -> Result<usize, ScenarioError> {
    if !(duration.is_finite() && duration > 0.0 && dt.is_finite() && dt > 0.0) {
        return Err(ScenarioError::Bad(format!(
            "duration ({duration} s) and dt ({dt} s) must be finite and > 0"
        )));
    }
    let steps = (duration / dt).round();
    if !(1.0..=MAX_STEPS as f64).contains(&steps) {
        return Err(ScenarioError::Bad(format!(
            "duration / dt = {duration} s / {dt} s must round to 1..={MAX_STEPS} steps"
        )));
    }
    Ok(steps as usize)
}

/// The open-loop command for reference angles `theta` (rad): `h = h_kin(theta) + h_t` with
/// `h_kin = L0 - h0 - L(R)` (eqs. 1-2, with the model's actuator offsets h0) and, when `t_min > 0`,
/// the stretch `h_t = K^-1 t` (eq. 10) of the minimum-pretension tensions `t` (eq. 9) with the
/// model's length-dependent stiffness.
pub fn open_loop_command(
    model: &Model,
    theta: [f64; 3],
    t_min: f64,
) -> Result<Vec<f64>, StaticsError> {
    let rot = rotation_from_angles(theta);
    let layout = model.layout();
    let mut h = model.actuator_positions(&rot);
    if t_min > 0.0 {
        let t = min_pretension(layout, &rot, t_min, &Vec3::zeros())?;
        let l0 = model.rest_lengths();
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
    run_until(model, sc, |f| {
        progress(f);
        ControlFlow::Continue(())
    })
}

/// [`run`], with a progress callback that can stop the run (`ControlFlow::Break`: the run returns
/// [`ScenarioError::Cancelled`]). It is called every 256 steps and at the end.
pub fn run_until(
    model: &Model,
    sc: &Scenario,
    keep_going: impl FnMut(f64) -> ControlFlow<()>,
) -> Result<Vec<Sample>, ScenarioError> {
    let steps = step_count(sc.duration, sc.dt)?;
    let start = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    held_run(
        model,
        start,
        sc.dt,
        steps,
        |_, t, inputs| {
            let theta_ref = sc.reference.theta(t);
            inputs.h = open_loop_command(model, theta_ref, sc.t_min)
                .map_err(|source| ScenarioError::Statics { time: t, source })?;
            Ok(theta_ref)
        },
        keep_going,
    )
}

/// Runs `model` from `start` (time 0) under given inputs: `inputs[k]` is held over
/// `[k dt, (k + 1) dt)`, and the last one is the input at the end (it gives the last sample's
/// tensions). One sample per input, as [`run`] samples: a scenario's samples, fed back as inputs,
/// give the same run. A run without a reference: `theta_ref` is NaN in every sample.
pub fn run_inputs(
    model: &Model,
    start: State,
    dt: f64,
    inputs: &[Inputs],
    keep_going: impl FnMut(f64) -> ControlFlow<()>,
) -> Result<Vec<Sample>, ScenarioError> {
    let steps = inputs.len().saturating_sub(1);
    step_count(steps.max(1) as f64 * dt, dt)?;
    if steps == 0 {
        return Err(ScenarioError::Bad(
            "a run needs at least 2 inputs (the first held over the first step, the last at its end)"
                .into(),
        ));
    }
    held_run(
        model,
        start,
        dt,
        steps,
        |k, _, held| {
            held.clone_from(&inputs[k]);
            Ok([f64::NAN; 3])
        },
        keep_going,
    )
}

/// The loop of [`run_until`] and [`run_inputs`]: at each `t_k = k dt`, `command(k, t_k, inputs)` sets the inputs held
/// over the next step and returns the reference; the sample shows the state with those inputs.
fn held_run(
    model: &Model,
    mut state: State,
    dt: f64,
    steps: usize,
    mut command: impl FnMut(usize, f64, &mut Inputs) -> Result<[f64; 3], ScenarioError>,
    mut keep_going: impl FnMut(f64) -> ControlFlow<()>,
) -> Result<Vec<Sample>, ScenarioError> {
    let mut inputs = Inputs::zeros(model.n_tendons());
    let mut out = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * dt;
        let theta_ref = command(k, t, &mut inputs)?;
        model
            .check_inputs(&inputs)
            .map_err(|source| ScenarioError::Step { time: t, source })?;
        out.push(sample(model, &state, t, theta_ref, &inputs));
        if k == steps {
            break;
        }
        model
            .step(&mut state, dt, &inputs)
            .map_err(|source| ScenarioError::Step { time: t, source })?;
        if k % 256 == 0 && keep_going(k as f64 / steps as f64).is_break() {
            return Err(ScenarioError::Cancelled { time: t + dt });
        }
    }
    // the run is complete: the last report cannot stop it
    let _ = keep_going(1.0);
    Ok(out)
}

/// The sample of `state` at time `t` with `inputs` (and the reference `theta_ref`).
fn sample(model: &Model, state: &State, t: f64, theta_ref: [f64; 3], inputs: &Inputs) -> Sample {
    let o = model.outputs(state, inputs);
    Sample {
        t,
        theta_ref,
        theta: o.theta,
        omega: [o.omega.x, o.omega.y, o.omega.z],
        q: quaternion_wxyz(&state.q),
        tensions: o.tensions,
        arc_lengths: o.arc_lengths,
        h: inputs.h.clone(),
    }
}

/// A scenario under its smooth command ([`smooth_command`], the `tendon-joint bench` case): the
/// integrator advances over each `sample` period (s) with the command evaluated at every stage
/// ([`Model::advance`]); one sample at t = 0 and after each period, its `h` the command then.
/// `keep_going` is called every 16 periods and at the end.
pub fn run_smooth_until(
    model: &Model,
    sc: &Scenario,
    sample_period: f64,
    keep_going: impl FnMut(f64) -> ControlFlow<()>,
) -> Result<Vec<Sample>, ScenarioError> {
    step_count(sc.duration, sc.dt)?;
    step_count(sc.duration, sample_period)?;
    let command = smooth_command(model, sc)?;
    run_smooth_command_until(model, sc, &command, sample_period, keep_going)
}

/// [`run_smooth_until`] under a command computed before ([`smooth_command`] of `sc`, for this
/// model or another with as many tendons): one command serves many runs, as in
/// `tendon-joint bench`, which times this part alone.
pub fn run_smooth_command_until(
    model: &Model,
    sc: &Scenario,
    command: &crate::HermiteInput,
    sample_period: f64,
    mut keep_going: impl FnMut(f64) -> ControlFlow<()>,
) -> Result<Vec<Sample>, ScenarioError> {
    let periods = step_count(sc.duration, sample_period)?;
    if command.width() != model.n_tendons() {
        return Err(ScenarioError::Bad(format!(
            "the command drives {} actuators; the model has {} tendons",
            command.width(),
            model.n_tendons()
        )));
    }
    let mut state = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(model.n_tendons());
    let mut out = Vec::with_capacity(periods + 1);
    for k in 0..=periods {
        let t = k as f64 * sample_period;
        command.h(t, &mut inputs.h);
        out.push(sample(model, &state, t, sc.reference.theta(t), &inputs));
        if k == periods {
            break;
        }
        model
            .advance(&mut state, sample_period, command)
            .map_err(|source| ScenarioError::Step { time: t, source })?;
        if k % 16 == 0 && keep_going(k as f64 / periods as f64).is_break() {
            return Err(ScenarioError::Cancelled {
                time: t + sample_period,
            });
        }
    }
    let _ = keep_going(1.0);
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
    // at least one step, so that the command has the two samples a HermiteInput needs
    let steps = step_count(sc.duration, sc.dt)?;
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

/// The integrators' hard case: what a new user tries once the paper's sine works. A heavier link
/// (10 g at 2 cm, the base axis horizontal so that gravity loads the joint), a full inertia
/// tensor, the gyroscopic term, and a wandering command in all three angles (two sines each,
/// 1.1-3.7 Hz) with little pretension (1 N) and a 1.9-3.9 Hz wobble of 0.25 mm on each tendon on
/// top, held over 1 ms steps: tendons go slack and taut again over and over.
pub struct HardCase;

impl HardCase {
    /// The communication step (s): inputs held between samples.
    pub const DT: f64 = 1e-3;
    /// Minimum pretension of the command (N).
    pub const T_MIN: f64 = 1.0;

    /// The prototype with the hard case's link, inertia and gravity.
    pub fn params() -> crate::Params {
        let mut p = crate::Params::prototype();
        p.link_mass = 0.01;
        p.com = Vec3::new(0.02, 0.0, 0.0);
        p.gravity = Vec3::new(0.0, 0.0, -9.81);
        // ball (1.38e-6 kg m^2) plus the 10 g at 2 cm, with products of inertia
        p.inertia = crate::Mat3::new(
            1.6e-6, 0.4e-6, -0.3e-6, //
            0.4e-6, 5.6e-6, 0.5e-6, //
            -0.3e-6, 0.5e-6, 5.2e-6,
        );
        p
    }

    /// The reference angles (rad) at time `t` (s).
    pub fn theta(t: f64) -> [f64; 3] {
        let w = 2.0 * std::f64::consts::PI * t;
        let deg = std::f64::consts::PI / 180.0;
        [
            deg * (9.0 * (1.3 * w).sin() + 4.0 * (2.9 * w + 0.4).sin()),
            deg * (6.0 * (2.1 * w + 1.0).sin() + 3.0 * (1.7 * w + 2.0).sin()),
            deg * (5.0 * (3.7 * w + 0.3).sin() + 2.0 * (1.1 * w + 1.5).sin()),
        ]
    }

    /// The held commands (m), one per [`HardCase::DT`], over `duration` (s).
    pub fn commands(model: &Model, duration: f64) -> Result<Vec<Vec<f64>>, ScenarioError> {
        let steps = step_count(duration, Self::DT)?;
        (0..steps)
            .map(|k| {
                let t = k as f64 * Self::DT;
                let mut h = open_loop_command(model, Self::theta(t), Self::T_MIN)
                    .map_err(|source| ScenarioError::Statics { time: t, source })?;
                let w = 2.0 * std::f64::consts::PI * t;
                for (n, (hn, f)) in h.iter_mut().zip([1.9, 2.6, 3.3, 3.9]).enumerate() {
                    *hn += 2.5e-4 * (f * w + n as f64).sin();
                }
                Ok(h)
            })
            .collect()
    }

    /// Steps `model` through `commands` from rest at the first reference pose: the orientation
    /// after each step.
    pub fn replay(
        model: &Model,
        commands: &[Vec<f64>],
    ) -> Result<Vec<nalgebra::UnitQuaternion<f64>>, ScenarioError> {
        let sc = Scenario {
            reference: Reference::Step {
                theta: Self::theta(0.0),
            },
            duration: commands.len() as f64 * Self::DT,
            dt: Self::DT,
            t_min: Self::T_MIN,
        };
        replay(model, &sc, commands)
    }
}
