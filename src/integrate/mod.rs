//! Advancing a [`State`] in time: [`Model::step`] (inputs held over the step, the FMU's case) and
//! [`Model::advance`] (inputs that vary within the step). This is the only code that writes a
//! `State`.
//!
//! The tendon modes are stiff (|lambda| ~ 2000-3000 1/s for the prototype) while the commanded
//! motion is slow. Two error-controlled methods, each in its own file, share one adaptive loop
//! (`adaptive`), one step-size controller (`controller`) and their coefficient tables
//! (`tableau`):
//!
//! * `rodas4`: the L-stable, stiffly accurate Rosenbrock method of order 4(3) of Hairer & Wanner
//!   (`rodas.f`), with the Jacobian of the right-hand side formed once per step (q columns by
//!   finite differences, omega columns analytically). Its step is limited by accuracy, not
//!   stability, and the error control shortens it where a tendon goes slack or taut (the tension's
//!   derivative jumps there).
//! * `dopri5`: the explicit Dormand-Prince 5(4) pair with a PI controller; stability-limited to
//!   steps of about 1 ms on the prototype, but its steps are cheaper.
//! * `exponential`: an exponential Runge-Kutta method of order 4, exact for the linearised
//!   tendon modes, with a Jacobian kept from call to call in [`State::linearisation`]: one step
//!   of a held 1 ms input where the others take several. [`Model::step_fixed`] takes it in equal
//!   steps without error control ([`FixedPlan`]), for the calibration's finite differences.
//!
//! With dry friction on, `stick_slip` integrates instead (stick and slip as events, each sliding
//! step by DOPRI5 or, where the friction makes it stiff, by RODAS4).
//!
//! With held inputs, the steps of `adaptive` and `stick_slip` end where a tendon goes slack or
//! taut (the kink of `t_n = k_n max(0, s_n)`, which a step's error estimate misjudges).
//!
//! Which one runs is decided in one place, [`choose`], from the model's
//! [`Tolerance::method`](crate::model::Tolerance): [`Method::Auto`] (the default) picks the
//! measured winner: for held inputs ([`Model::step`]) the exponential method at `rtol >= 1e-5`
//! when the call starts with every tendon taut, for smooth inputs ([`Model::advance`]) RODAS4 at
//! `rtol >= 1e-3`, and DOPRI5 otherwise (`cargo run --release --example integrator_study`). `q`
//! is projected back to unit norm at the end of each call. Every method is deterministic: the
//! result depends only on the state (including [`State::step_hint`]), the inputs and dt.

pub(crate) mod adaptive;
pub(crate) mod controller;
pub(crate) mod dopri5;
pub(crate) mod exponential;
pub(crate) mod lu;
pub(crate) mod phi;
pub(crate) mod report;
pub(crate) mod rodas4;
pub(crate) mod stick_slip;
pub(crate) mod system;
pub(crate) mod tableau;

#[cfg(test)]
mod tests;

use crate::dynamics::inputs::{Excite, Held, Signal};
use crate::dynamics::state::{check_state, pack, unit_orientation, StateVector};
use crate::dynamics::{InputSignal, Inputs, State, StepError};
use crate::model::{Method, Model, Params};
use crate::Vec3;
use system::Eq7;

pub use crate::model::MAX_INTERNAL_STEPS;
pub use exponential::FixedPlan;
pub use report::StepReport;
pub use stick_slip::{FRICTION_STIFF, STICK_SCAN};

/// [`Method::Auto`] uses RODAS4 in [`Model::advance`] from this relative tolerance up (measured
/// crossover on the README benchmark: DOPRI5 is faster at 1e-4, RODAS4 at 1e-3).
pub const AUTO_RODAS_RTOL: f64 = 1e-3;

/// [`Method::Auto`] uses the exponential method in [`Model::step`] from this relative tolerance
/// up (measured in instructions on the README benchmark's held 1 ms steps, `scripts/instructions.sh
/// --method M --rtol R --atol A`: 0.43x DOPRI5's at 1e-3 / 1e-5, 0.55x at 1e-4 / 1e-6, 0.53x at
/// 1e-5 / 1e-6, 0.91x at 1e-5 / 1e-7, 1.9x at 1e-6 / 1e-8).
pub const AUTO_EXPONENTIAL_RTOL: f64 = 1e-5;

/// The integrator of a call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    /// Friction on: `stick_slip`.
    StickSlip,
    /// `rodas4` in the adaptive loop.
    Rodas4,
    /// `dopri5` in the adaptive loop.
    Dopri5,
    /// `exponential`, in its own loop (equal steps, the linearisation kept in the state).
    Exponential,
}

/// Which integrator advances a call of a model with `params`, for inputs held over the call
/// (`varying = false`, [`Model::step`]) or varying within it ([`Model::advance`]). `taut`: whether
/// every tendon is taut where the call starts, asked only when the answer matters.
///
/// [`Method::Auto`] takes the exponential method for held inputs only when the call starts with
/// every tendon taut: a slack tendon is at or beyond its kink (`t_n = k_n max(0, s_n)`), and one
/// held at zero tension (the paper's Fig. 4 without pretension) crosses it over and over, where
/// the exponential method's linearisation is wrong on one side and its steps are refused and
/// its matrix functions formed afresh (measured on that case, 3 s at rtol 1e-5: 42x real time and
/// 1.0e-6 rad against DOPRI5's 102x and 2.1e-7 rad; DOPRI5's steps now end at each crossing,
/// `adaptive`, and it is 1.3e-8 rad there).
pub fn choose(params: &Params, varying: bool, taut: impl FnOnce() -> bool) -> Choice {
    if params.friction.is_on() {
        return Choice::StickSlip;
    }
    let tol = &params.tolerance;
    match tol.method {
        Method::Auto if !varying && tol.rtol >= AUTO_EXPONENTIAL_RTOL && taut() => {
            Choice::Exponential
        }
        Method::Auto if varying && tol.rtol >= AUTO_RODAS_RTOL => Choice::Rodas4,
        Method::Auto => Choice::Dopri5,
        Method::Rodas4 => Choice::Rodas4,
        Method::Dopri5 => Choice::Dopri5,
        Method::Exponential => Choice::Exponential,
    }
}

impl Model {
    /// Advances `state` by `dt` (s) with `inputs` held (zero-order hold), to the integrator's
    /// tolerance. Accurate for any dt (tested from 1e-5 s to 0.1 s): the internal steps adapt, and
    /// how a run is cut into calls changes the result only within the tolerance. On error the state
    /// is left unchanged.
    pub fn step(
        &self,
        state: &mut State,
        dt: f64,
        inputs: &Inputs,
    ) -> Result<StepReport, StepError> {
        let mut eq = self.held(dt, inputs)?;
        self.run_integrator(state, dt, &mut eq)
    }

    /// Eq. 7 with `inputs` held over a call of `dt`, both checked.
    fn held(&self, dt: f64, inputs: &Inputs) -> Result<Eq7<'_, Held>, StepError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StepError::BadStep(dt));
        }
        Ok(Eq7 {
            model: self,
            excite: &Held,
            drives: self.drives(inputs)?,
            tau: inputs.tau_ext,
        })
    }

    /// Advances `state` by `dt` (s) with actuator positions and external torque that vary within
    /// the step, as given by `signal` (evaluated at every stage of the integrator; times are
    /// absolute, from `state.time`). Use it for smooth commands: the error control then takes long
    /// steps where a held input would excite the tendon modes at every hold. On error the state is
    /// unchanged.
    pub fn advance<S: InputSignal>(
        &self,
        state: &mut State,
        dt: f64,
        signal: &S,
    ) -> Result<StepReport, StepError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StepError::BadStep(dt));
        }
        let n = self.n_tendons();
        let mut inputs = Inputs::zeros(n);
        for t in [state.time, state.time + 0.5 * dt, state.time + dt] {
            signal.h(t, &mut inputs.h);
            inputs.tau_ext = signal.tau_ext(t);
            self.check_inputs(&inputs)?;
        }
        let drives = self.drives(&inputs)?;
        let mut eq = Eq7 {
            model: self,
            excite: &Signal(signal),
            drives,
            tau: inputs.tau_ext,
        };
        self.run_integrator(state, dt, &mut eq)
    }

    /// Advances `state` by `dt` (s) with `inputs` held, in equal steps of the exponential method
    /// without error control, their length and when the linearisation is formed again as `plan`
    /// says ([`FixedPlan`]). Not to a tolerance: nothing is chosen by an error estimate, so a run's
    /// result is a smooth function of the parameters, as the calibration's finite differences
    /// need (`tendon_joint::calibration`, which checks it against the model's own integrator).
    /// With dry friction on it is [`Model::step`]: stick and slip are events, which steps of a
    /// fixed length cannot follow. On error the state is unchanged.
    pub fn step_fixed(
        &self,
        state: &mut State,
        dt: f64,
        inputs: &Inputs,
        plan: &mut FixedPlan,
    ) -> Result<StepReport, StepError> {
        if self.params.friction.is_on() {
            return self.step(state, dt, inputs);
        }
        let mut eq = self.held(dt, inputs)?;
        let y0 = pack(state);
        check_state(&y0)?;
        // on error, exponential::fixed leaves the linearisation and the plan as they were
        let lin = &mut state.linearisation;
        let (y, report) = exponential::fixed(&mut eq, y0, state.time, dt, lin, plan)?;
        let hint = state.step_hint;
        finish(state, &y, dt, hint);
        Ok(report)
    }

    fn run_integrator<E: Excite>(
        &self,
        state: &mut State,
        dt: f64,
        eq: &mut Eq7<'_, E>,
    ) -> Result<StepReport, StepError> {
        let y0 = pack(state);
        check_state(&y0)?;
        let (t0, hint, tol) = (state.time, state.step_hint, &self.params.tolerance);
        // the taut check is the call's first evaluation, which the exponential method then starts
        // from (asked only for held inputs, whose drives are those of the call's start)
        let mut first = None;
        let end = state.linearisation.as_ref().map(|l| &l.end);
        let choice = choose(&self.params, E::VARYING, || {
            let (f, taut) = eq.start(&y0, end);
            first = Some(f);
            taut
        });
        let (y, hint, report) = match choice {
            Choice::StickSlip => stick_slip::integrate(eq, y0, t0, dt, hint, tol),
            Choice::Rodas4 => adaptive::integrate::<rodas4::Rodas4, E>(eq, y0, t0, dt, hint, tol),
            Choice::Dopri5 => adaptive::integrate::<dopri5::Dopri5, E>(eq, y0, t0, dt, hint, tol),
            Choice::Exponential => {
                let lin = &mut state.linearisation;
                exponential::integrate(eq, y0, first, t0, dt, hint, tol, lin)
            }
        }?;
        finish(state, &y, dt, hint);
        Ok(report)
    }
}

/// `state` at the end of a call of `dt` that ended at `y`, with `hint` the next call's step.
fn finish(state: &mut State, y: &StateVector, dt: f64, hint: f64) {
    state.q = unit_orientation(y);
    state.omega = Vec3::new(y[4], y[5], y[6]);
    state.time += dt;
    state.step_hint = hint;
}
