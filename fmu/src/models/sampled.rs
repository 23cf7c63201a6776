//! What the controller and sensor models share: each is a [`Control`] of the library, built from
//! its parameters at exitInitializationMode, sampled at communication points, its outputs computed
//! from its inputs; [`Sampled`] makes any of them an [`FmuModel`] (co-simulation only, without FMU
//! state).
//!
//! The controllers use the nominal joint, [`Params::prototype`] (no geometry parameters are
//! exported for them).
//!
//! The sample at time t is taken from the inputs at t the first time an output is read at t, or at
//! doStep from t, whichever comes first: a master that sets the inputs, reads the outputs and then
//! steps (the library's own loop, `control::closed_loop`) reproduces the library.

use crate::error::{FmuError, FmuResult, Refusal};
use crate::model::{Context, FmuModel};
use crate::values::{Lookup, Values};
use modeldescription::{Causality, Role};
use tendon_joint::control::{ControlError, Distribution, OpenLoop};
use tendon_joint::{Model, Params};

/// A controller or sensor of the library, as the FMU runs it.
pub trait Control: Sized + 'static {
    type Role: Role;

    /// Built from the parameter values; errors name the parameter.
    fn build(v: &Values<Self::Role>, start_time: f64) -> FmuResult<Self>;

    /// Take the sample at `time` if one is due, from the current inputs.
    fn sample(&mut self, v: &Values<Self::Role>, time: f64) -> FmuResult {
        let _ = (v, time);
        Ok(())
    }

    /// The outputs at `time`, after [`Control::sample`], in the order of
    /// [`Control::output_index`].
    fn outputs(&mut self, v: &Values<Self::Role>, time: f64) -> FmuResult<Vec<f64>>;

    /// The position of an output role in [`Control::outputs`].
    fn output_index(role: Self::Role) -> Option<usize>;
}

/// A [`Control`] as an FMU model: its clock and the control, built on demand.
pub struct Sampled<C> {
    /// The last communication point.
    time: f64,
    /// Built at exitInitializationMode, or in Initialization mode when an output is read.
    control: Option<C>,
}

impl<C: Control> Sampled<C> {
    fn control(&mut self, cx: &Context<C::Role>) -> FmuResult<&mut C> {
        if self.control.is_none() {
            self.control = Some(C::build(&cx.values, cx.experiment.start_time)?);
        }
        Ok(self.control.as_mut().expect("just built"))
    }
}

impl<C: Control> FmuModel for Sampled<C> {
    type Role = C::Role;

    fn new(_cx: &Context<C::Role>) -> Self {
        Sampled {
            time: 0.0,
            control: None,
        }
    }

    fn start_at(&mut self, time: f64) {
        self.time = time;
    }

    fn time(&self, _cx: &Context<C::Role>) -> f64 {
        self.time
    }

    fn exit_initialization_mode(&mut self, cx: &Context<C::Role>) -> FmuResult {
        self.control = Some(C::build(&cx.values, cx.experiment.start_time)?);
        self.time = cx.experiment.start_time;
        Ok(())
    }

    fn values_set(&mut self, _cx: &Context<C::Role>, _changes: &[(usize, f64)], parameters: bool) {
        if parameters {
            // Initialization mode: rebuild on demand with the new values.
            self.control = None;
        }
    }

    fn get_float64(
        &mut self,
        cx: &Context<C::Role>,
        vars: Lookup<'_, C::Role>,
        out: &mut [f64],
    ) -> FmuResult {
        let mut outputs: Option<Vec<f64>> = None;
        for (k, found) in vars.enumerate() {
            let found = found?;
            out[k] = match (found.var.causality, C::output_index(found.role)) {
                (Causality::Independent, _) => self.time,
                (Causality::Output, Some(j)) => {
                    if outputs.is_none() {
                        let time = self.time;
                        let c = self.control(cx)?;
                        c.sample(&cx.values, time)?;
                        outputs = Some(c.outputs(&cx.values, time)?);
                    }
                    outputs.as_ref().expect("computed")[j]
                }
                _ => cx.values.real(found.index),
            };
        }
        Ok(())
    }

    /// Takes the sample at the step's start if no output read took it.
    fn do_step(&mut self, cx: &Context<C::Role>, t: f64, dt: f64) -> FmuResult {
        let c = self.control.as_mut().expect("Step mode has a control");
        c.sample(&cx.values, t)?;
        self.time = t + dt;
        Ok(())
    }
}

/// A parameter the library refused, named when the library names it.
pub(crate) fn refused(e: ControlError) -> FmuError {
    match e.parameter() {
        Some(name) => FmuError::ParameterRefused {
            name,
            source: Refusal::Control(e),
        },
        None => FmuError::ParametersRefused(e),
    }
}

/// An input the library refused, naming the input (the library names it as the FMU does:
/// `theta_ref1`, `t_obs3`, ...).
pub(crate) fn input_refused(time: f64, e: ControlError) -> FmuError {
    match e.parameter() {
        Some(name) => FmuError::InputRefusedAt {
            time,
            name,
            source: e,
        },
        None => FmuError::InputsRefusedAt(e, time),
    }
}

/// The open-loop command with minimum pretension `t_min` (eqs. 9-10), the controller's and the
/// servo's.
pub(crate) fn open_loop(t_min: f64) -> FmuResult<OpenLoop> {
    OpenLoop::new(t_min, Distribution::MinPretension).map_err(refused)
}

/// The nominal joint the controllers command: [`Params::prototype`].
pub(crate) fn nominal_model() -> FmuResult<Model> {
    Model::new(Params::prototype()).map_err(FmuError::NominalJoint)
}

/// Three values by role, `f(0)`, `f(1)`, `f(2)`.
pub(crate) fn three<R: Role>(v: &Values<R>, f: fn(usize) -> R) -> [f64; 3] {
    [v.of(f(0)), v.of(f(1)), v.of(f(2))]
}
