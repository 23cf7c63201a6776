//! The seam every model of the library implements ([`FmuModel`]), and what an instance hands it
//! ([`Context`]). The instance runs the FMI state machine, checks arguments and keeps the values;
//! a model computes.

use crate::error::{FmuError, FmuResult, StateError};
use crate::log::Logger;
use crate::state_format::{Fields, Layouts};
use crate::status::{FmiVersion, Interface, Mode};
use crate::values::{Lookup, Values};
use modeldescription::Role;

/// The experiment the importer set up.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Experiment {
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// The importer's tolerance (setupExperiment / enterInitializationMode).
    pub tolerance: Option<f64>,
}

/// What an instance knows besides its model: handed to every hook of [`FmuModel`].
pub struct Context<R: 'static> {
    pub name: String,
    pub version: FmiVersion,
    pub interface: Interface,
    pub mode: Mode,
    /// FMI 3.0 co-simulation: the importer uses Event Mode.
    pub event_mode_used: bool,
    pub log: Logger,
    pub values: Values<R>,
    pub experiment: Experiment,
}

/// A model of the library as an FMU: the plant, a controller, the servo, the tracker.
///
/// The instance calls a hook only in a mode where the FMI state machine allows the call; the
/// model-exchange hooks only on model-exchange instances, which exist only for models that offer
/// the interface.
pub trait FmuModel: Sized + 'static {
    /// What its variables mean to it (and so its variable table, [`Role::roles`]).
    type Role: Role;
    /// Its continuous states and event indicators (model exchange).
    const N_STATES: usize = 0;
    const N_EVENT_INDICATORS: usize = 0;
    /// Its part of an FMU state (models without FMU state: none).
    const SAVED: Fields = &[];
    /// Its part of an FMU state of format version 1 (the same unless it changed since).
    const SAVED_V1: Fields = Self::SAVED;
    /// Its fields in each format version read.
    const LAYOUTS: Layouts = [Self::SAVED_V1, Self::SAVED];

    /// A model in mode Instantiated, from the start values (at instantiation and reset).
    fn new(cx: &Context<Self::Role>) -> Self;

    /// setupExperiment: the time starts at `time`.
    fn start_at(&mut self, time: f64);

    /// The model's time: the last communication point (co-simulation) or the time set
    /// (model exchange).
    fn time(&self, cx: &Context<Self::Role>) -> f64;

    /// exitInitializationMode: build from the parameters (refusing them by name).
    fn exit_initialization_mode(&mut self, cx: &Context<Self::Role>) -> FmuResult;

    /// Before inputs are stored, in a mode past initialization: refuse those the model cannot
    /// take. `changes`: (table index, value).
    fn check_inputs(&self, cx: &Context<Self::Role>, changes: &[(usize, f64)]) -> FmuResult {
        let _ = (cx, changes);
        Ok(())
    }

    /// After Real or Boolean values are stored; `parameters`: a parameter was among them.
    fn values_set(&mut self, cx: &Context<Self::Role>, changes: &[(usize, f64)], parameters: bool);

    /// Before a String parameter is stored: refuse a value the model cannot take.
    fn check_string(&self, role: Self::Role, value: &str) -> FmuResult {
        let _ = (role, value);
        Ok(())
    }

    /// get Float64: `out[k]` for the k-th variable of `vars`; what the model does not compute
    /// (parameters, inputs) is `cx.values`'.
    fn get_float64(
        &mut self,
        cx: &Context<Self::Role>,
        vars: Lookup<'_, Self::Role>,
        out: &mut [f64],
    ) -> FmuResult;

    /// get Boolean: by default the stored values.
    fn get_boolean(
        &mut self,
        cx: &Context<Self::Role>,
        vars: Lookup<'_, Self::Role>,
        out: &mut [bool],
    ) -> FmuResult {
        for (k, found) in vars.enumerate() {
            out[k] = cx.values.real(found?.index) != 0.0;
        }
        Ok(())
    }

    /// doStep from `t` (the model's time) by `dt`, the inputs held.
    fn do_step(&mut self, cx: &Context<Self::Role>, t: f64, dt: f64) -> FmuResult;

    /// terminate, and before reset: release what the model holds open.
    fn terminate(&mut self, cx: &Context<Self::Role>) -> FmuResult {
        let _ = cx;
        Ok(())
    }

    /// Model exchange: the time.
    fn set_time(&mut self, time: f64) {
        let _ = time;
    }

    /// Model exchange: the continuous states (`x.len() == N_STATES`).
    fn set_continuous_states(&mut self, cx: &Context<Self::Role>, x: &[f64]) -> FmuResult {
        let _ = x;
        Err(no_model_exchange(cx))
    }

    /// Model exchange: the continuous states (`out.len() == N_STATES`).
    fn get_continuous_states(&mut self, cx: &Context<Self::Role>, out: &mut [f64]) -> FmuResult {
        let _ = out;
        Err(no_model_exchange(cx))
    }

    /// Model exchange: the state derivatives (`out.len() == N_STATES`).
    fn get_derivatives(&mut self, cx: &Context<Self::Role>, out: &mut [f64]) -> FmuResult {
        let _ = out;
        Err(no_model_exchange(cx))
    }

    /// Model exchange: the event indicators (`out.len() == N_EVENT_INDICATORS`).
    fn get_event_indicators(&mut self, cx: &Context<Self::Role>, out: &mut [f64]) -> FmuResult {
        let _ = out;
        Err(no_model_exchange(cx))
    }

    /// FMU state: the model's part, the fields of [`FmuModel::SAVED`] in order (`restore` may
    /// also be given those of [`FmuModel::SAVED_V1`], from a state of format version 1).
    fn save(&self, out: &mut Vec<f64>) {
        let _ = out;
    }

    /// FMU state: refuse a saved part the model cannot continue from, before anything changes.
    fn check_saved(&self, saved: &[f64]) -> Result<(), StateError> {
        let _ = saved;
        Ok(())
    }

    /// FMU state: continue from a saved part (`cx` holds the saved values and tolerance); `mode`
    /// is the saved mode.
    fn restore(&mut self, cx: &Context<Self::Role>, mode: Mode, saved: &[f64]) -> FmuResult {
        let _ = (cx, mode, saved);
        Ok(())
    }
}

fn no_model_exchange<R: Role>(cx: &Context<R>) -> FmuError {
    FmuError::NoModelExchange {
        model: cx.values.model(),
    }
}
