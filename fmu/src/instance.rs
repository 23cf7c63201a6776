//! One FMU instance: [`Instance<M>`] runs the FMI state machine ([`crate::machine`]), checks the
//! arguments of every call, logs, and keeps the values; its model `M` ([`FmuModel`]) computes.
//! [`Fmu`] is what the FFI layer sees of an instance of any model.
//!
//! Every method returns an [`FmuError`] that names the reason (and the variable, for bad values);
//! the FFI layer logs it through the importer's logger and turns it into a status.

use crate::error::{FmuError, FmuResult, StateError};
use crate::log::{LogSink, Logger};
use crate::machine::{self, At, Call};
use crate::model::{Context, Experiment, FmuModel};
use crate::state_format::{self, SavedStates, Snapshot};
use crate::status::{FmiVersion, Interface, Mode};
use crate::values::Values;
use modeldescription::{Causality, Role, Table, VarType, Variable};
use std::ffi::{c_char, CString};

/// How an importer instantiated the FMU.
pub struct Instantiation {
    pub name: String,
    pub version: FmiVersion,
    pub interface: Interface,
    /// All log categories on (else errors and warnings only).
    pub logging_on: bool,
    pub log_sink: Option<LogSink>,
    /// FMI 3.0 co-simulation: the importer uses Event Mode.
    pub event_mode_used: bool,
}

/// An instance of a model, in mode Instantiated with the start values of its table.
pub struct Instance<M: FmuModel> {
    cx: Context<M::Role>,
    model: M,
    /// The strings handed out by the last getString (valid until the next call, as FMI says).
    string_out: Vec<CString>,
    /// A panic was caught in an earlier call: the instance may be inconsistent; only free is allowed.
    poisoned: bool,
    /// The FMU states handed out and not freed yet (freed with the instance).
    saved: SavedStates,
}

/// An FMU instance of any model, as the FFI layer calls it: one method per FMI function (both
/// standards), each checking the state machine and its arguments first.
pub trait Fmu {
    fn version(&self) -> FmiVersion;
    fn logger(&self) -> &Logger;
    /// A panic was caught in an earlier call.
    fn poisoned(&self) -> bool;
    fn poison(&mut self);
    /// The model's variable table.
    fn table(&self) -> &'static Table;
    /// The model's continuous states and event indicators (model exchange).
    fn n_states(&self) -> usize;
    fn n_event_indicators(&self) -> usize;

    /// fmi2SetDebugLogging / fmi3SetDebugLogging.
    fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> FmuResult;
    /// fmi2SetupExperiment (and the experiment part of fmi3EnterInitializationMode).
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> FmuResult;
    fn enter_initialization_mode(&mut self) -> FmuResult;
    /// Builds the model: a parameter the library refuses fails here, named.
    fn exit_initialization_mode(&mut self) -> FmuResult;
    /// fmi3EnterStepMode (co-simulation with event mode).
    fn enter_step_mode(&mut self) -> FmuResult;
    fn terminate(&mut self) -> FmuResult;
    /// Back to Instantiated with the start values.
    fn reset(&mut self) -> FmuResult;

    /// Set Real (Float64) variables. All values are checked before any is stored.
    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> FmuResult;
    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> FmuResult;
    /// Set String variables (the bridge's parameters). All values are checked before any is
    /// stored.
    fn set_string(&mut self, vrs: &[u32], values: &[String]) -> FmuResult;
    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> FmuResult;
    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> FmuResult;
    /// Pointers valid until the next getString call on this instance.
    fn get_string(&mut self, vrs: &[u32]) -> FmuResult<Vec<*const c_char>>;
    /// get/set of a type the model has no variables of (an empty request is fine).
    fn no_variables_of_type(&self, type_name: &'static str, vrs: &[u32]) -> FmuResult;

    /// fmi2DoStep / fmi3DoStep: advance by `dt` with the inputs held.
    fn do_step(&mut self, current: f64, dt: f64) -> FmuResult;
    /// The last time reached (doStep) or set (model exchange).
    fn time(&self) -> f64;

    fn set_time(&mut self, t: f64) -> FmuResult;
    fn set_continuous_states(&mut self, x: &[f64]) -> FmuResult;
    fn get_continuous_states(&mut self, out: &mut [f64]) -> FmuResult;
    fn get_derivatives(&mut self, out: &mut [f64]) -> FmuResult;
    fn get_event_indicators(&mut self, out: &mut [f64]) -> FmuResult;
    fn get_nominals(&mut self, out: &mut [f64]) -> FmuResult;
    fn enter_event_mode(&mut self) -> FmuResult;
    /// Nothing discrete changes at the events of this FMU's models (a tendon going slack or taut
    /// only changes the smoothness of the right-hand side).
    fn update_discrete_states(&mut self) -> FmuResult;
    fn enter_continuous_time_mode(&mut self) -> FmuResult;
    /// Never asks for an event.
    fn completed_integrator_step(&mut self) -> FmuResult;

    /// Refuses the FMU-state functions for models that declare canGetAndSetFMUstate = false.
    fn require_fmu_state(&self) -> FmuResult;
    /// Everything needed to continue later, in the portable format of [`state_format`].
    fn snapshot_bytes(&self) -> FmuResult<Vec<u8>>;
    /// Restore a state written by [`Fmu::snapshot_bytes`]; a corrupted, truncated or foreign
    /// buffer is refused and the instance is left untouched.
    fn restore_bytes(&mut self, bytes: &[u8]) -> FmuResult;
    /// Refuse a serialized state this instance could not restore.
    fn check_serialized(&self, bytes: &[u8]) -> FmuResult;
    /// The FMU states this instance handed out and the importer has not freed.
    fn saved_states(&mut self) -> &mut SavedStates;
}

/// The value-reference and value counts of a get/set call must agree.
fn same_length(vrs: usize, values: usize, room: bool) -> FmuResult {
    if vrs == values {
        return Ok(());
    }
    Err(FmuError::LengthMismatch { vrs, values, room })
}

fn check_value(v: &Variable, x: f64) -> FmuResult {
    if !x.is_finite() {
        return Err(FmuError::not_finite(v.name.clone(), x));
    }
    if let Some(min) = v.min.filter(|&min| x < min) {
        return Err(FmuError::BelowMinimum {
            name: v.name.clone(),
            value: x,
            min,
        });
    }
    if let Some(max) = v.max.filter(|&max| x > max) {
        return Err(FmuError::AboveMaximum {
            name: v.name.clone(),
            value: x,
            max,
        });
    }
    Ok(())
}

impl<M: FmuModel> Instance<M> {
    pub fn new(i: Instantiation) -> Instance<M> {
        let cx = Context {
            name: i.name,
            version: i.version,
            interface: i.interface,
            mode: Mode::Instantiated,
            event_mode_used: i.event_mode_used,
            log: Logger::new(i.log_sink, i.logging_on),
            values: Values::new(M::Role::roles()),
            experiment: Experiment::default(),
        };
        let model = M::new(&cx);
        Instance {
            cx,
            model,
            string_out: Vec::new(),
            poisoned: false,
            saved: SavedStates::default(),
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.cx.mode
    }

    fn allow(&self, call: Call) -> FmuResult {
        machine::allow(call, self.at(), None)
    }

    fn at(&self) -> At {
        At {
            version: self.cx.version,
            mode: self.cx.mode,
            interface: self.cx.interface,
            event_mode_used: self.cx.event_mode_used,
        }
    }

    fn set_mode(&mut self, mode: Mode) {
        if self.cx.mode != mode {
            let from = self.cx.mode;
            self.cx.log.event(|| format!("mode {from:?} -> {mode:?}"));
            self.cx.mode = mode;
        }
    }

    fn model_name(&self) -> &'static str {
        self.cx.values.model()
    }

    fn check_settable(&self, v: &Variable) -> FmuResult {
        let call = match v.causality {
            Causality::Parameter => Call::SetParameter,
            Causality::Input => Call::SetInput,
            c => {
                return Err(FmuError::NotSettable {
                    name: v.name.clone(),
                    causality: c.as_str(),
                })
            }
        };
        machine::allow(call, self.at(), Some(&v.name))
    }

    /// Store checked Real or Boolean values: (table index, value).
    fn store(&mut self, changes: &[(usize, f64)]) -> FmuResult {
        let vars = self.cx.values.table().variables();
        let is_parameter = |i: usize| vars[i].causality == Causality::Parameter;
        let parameters = changes.iter().any(|&(i, _)| is_parameter(i));
        let inputs = changes.iter().any(|&(i, _)| !is_parameter(i));
        if inputs && self.cx.mode.has_model() {
            self.model.check_inputs(&self.cx, changes)?;
        }
        for &(i, x) in changes {
            self.cx.values.set_real(i, x);
        }
        self.model.values_set(&self.cx, changes, parameters);
        Ok(())
    }

    /// The values a decoded state restores, on a copy of this instance's, after every check
    /// that does not need the model to run: the instance it was saved by (FMI version,
    /// interface, eventModeUsed), the number of values and strings, each value within its
    /// variable's min and max (a forged buffer with a fresh checksum would load anything), each
    /// string as set_string checks it, and the model's own fields.
    fn restored_values(&self, snap: &Snapshot) -> Result<Values<M::Role>, StateError> {
        if snap.version != self.cx.version || snap.interface != self.cx.interface {
            return Err(StateError::Instance {
                saved_version: snap.version,
                saved_interface: snap.interface,
                version: self.cx.version,
                interface: self.cx.interface,
            });
        }
        if snap.event_mode_used != self.cx.event_mode_used {
            return Err(StateError::EventModeUsed {
                saved: snap.event_mode_used,
                this: self.cx.event_mode_used,
            });
        }
        let mut values = self.cx.values.clone();
        let settable: Vec<usize> = values.settable().collect();
        if snap.values.len() != settable.len() {
            return Err(StateError::Values {
                saved: snap.values.len(),
                expected: settable.len(),
            });
        }
        self.model.check_saved(&snap.model)?;
        let vars = values.table().variables();
        for (&i, &x) in settable.iter().zip(&snap.values) {
            if vars[i].var_type == VarType::Real {
                check_value(&vars[i], x).map_err(|e| StateError::Model(Box::new(e)))?;
            }
            values.set_real(i, x);
        }
        // a state of format version 1 or 2 has no strings: the instance keeps its own
        if let Some(strings) = &snap.strings {
            let slots: Vec<usize> = values.settable_strings().collect();
            if strings.len() != slots.len() {
                return Err(StateError::Strings {
                    saved: strings.len(),
                    expected: slots.len(),
                });
            }
            for (&i, text) in slots.iter().zip(strings) {
                self.model
                    .check_string(values.roles().role(i), text)
                    .map_err(|e| StateError::Model(Box::new(e)))?;
                values.set_string(i, text.clone());
            }
        }
        Ok(values)
    }

    fn count(&self, n: usize, expected: usize, indicators: bool) -> FmuResult {
        if n == expected {
            return Ok(());
        }
        let model = self.model_name();
        Err(if indicators {
            FmuError::IndicatorCount { n, model, expected }
        } else {
            FmuError::StateCount { n, model, expected }
        })
    }
}

impl<M: FmuModel> Fmu for Instance<M> {
    fn version(&self) -> FmiVersion {
        self.cx.version
    }

    fn logger(&self) -> &Logger {
        &self.cx.log
    }

    fn poisoned(&self) -> bool {
        self.poisoned
    }

    fn poison(&mut self) {
        self.poisoned = true;
    }

    fn saved_states(&mut self) -> &mut SavedStates {
        &mut self.saved
    }

    fn table(&self) -> &'static Table {
        self.cx.values.table()
    }

    fn n_states(&self) -> usize {
        M::N_STATES
    }

    fn n_event_indicators(&self) -> usize {
        M::N_EVENT_INDICATORS
    }

    fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> FmuResult {
        self.cx.log.set_debug_logging(on, categories)
    }

    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> FmuResult {
        self.allow(Call::SetupExperiment)?;
        if let Some(tol) = tolerance.filter(|t| !(t.is_finite() && *t > 0.0)) {
            return Err(FmuError::BadTolerance(tol));
        }
        if !start_time.is_finite() {
            return Err(FmuError::not_finite("startTime", start_time));
        }
        if let Some(stop) = stop_time.filter(|s| !(s.is_finite() && *s >= start_time)) {
            return Err(FmuError::BadStopTime {
                stop,
                start: start_time,
            });
        }
        self.cx.experiment = Experiment {
            start_time,
            stop_time,
            tolerance,
        };
        self.model.start_at(start_time);
        Ok(())
    }

    fn enter_initialization_mode(&mut self) -> FmuResult {
        self.allow(Call::EnterInitializationMode)?;
        self.set_mode(Mode::Initialization);
        Ok(())
    }

    fn exit_initialization_mode(&mut self) -> FmuResult {
        self.allow(Call::ExitInitializationMode)?;
        self.model.exit_initialization_mode(&self.cx)?;
        let next = match (self.cx.interface, self.cx.version) {
            (Interface::ModelExchange, _) => Mode::Event,
            (Interface::CoSimulation, FmiVersion::V3) if self.cx.event_mode_used => Mode::Event,
            (Interface::CoSimulation, _) => Mode::Step,
        };
        self.set_mode(next);
        Ok(())
    }

    fn enter_step_mode(&mut self) -> FmuResult {
        self.allow(Call::EnterStepMode)?;
        self.set_mode(Mode::Step);
        Ok(())
    }

    fn terminate(&mut self) -> FmuResult {
        self.allow(Call::Terminate)?;
        let released = self.model.terminate(&self.cx);
        self.set_mode(Mode::Terminated);
        released
    }

    fn reset(&mut self) -> FmuResult {
        let released = self.model.terminate(&self.cx);
        self.cx.values = Values::new(M::Role::roles());
        self.cx.experiment = Experiment::default();
        self.model = M::new(&self.cx);
        self.set_mode(Mode::Instantiated);
        released
    }

    fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> FmuResult {
        same_length(vrs.len(), values.len(), false)?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, &x) in vrs.iter().zip(values) {
            let found = self.cx.values.lookup(vr, VarType::Real)?;
            self.check_settable(found.var)?;
            check_value(found.var, x)?;
            changes.push((found.index, x));
        }
        self.store(&changes)
    }

    fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> FmuResult {
        same_length(vrs.len(), values.len(), false)?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, &b) in vrs.iter().zip(values) {
            let found = self.cx.values.lookup(vr, VarType::Boolean)?;
            self.check_settable(found.var)?;
            changes.push((found.index, if b { 1.0 } else { 0.0 }));
        }
        self.store(&changes)
    }

    fn set_string(&mut self, vrs: &[u32], values: &[String]) -> FmuResult {
        same_length(vrs.len(), values.len(), false)?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, x) in vrs.iter().zip(values) {
            let found = self.cx.values.lookup(vr, VarType::String)?;
            self.check_settable(found.var)?;
            self.model.check_string(found.role, x)?;
            changes.push((found.index, x.clone()));
        }
        for (i, x) in changes {
            self.cx.values.set_string(i, x);
        }
        Ok(())
    }

    fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> FmuResult {
        same_length(vrs.len(), out.len(), true)?;
        self.allow(Call::GetValues)?;
        let vars = self.cx.values.found(vrs, VarType::Real);
        self.model.get_float64(&self.cx, vars, out)
    }

    fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> FmuResult {
        same_length(vrs.len(), out.len(), true)?;
        self.allow(Call::GetValues)?;
        let vars = self.cx.values.found(vrs, VarType::Boolean);
        self.model.get_boolean(&self.cx, vars, out)
    }

    fn get_string(&mut self, vrs: &[u32]) -> FmuResult<Vec<*const c_char>> {
        self.allow(Call::GetValues)?;
        let mut out = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            let found = self.cx.values.lookup(vr, VarType::String)?;
            let c = CString::new(self.cx.values.string(found.index))
                .map_err(|_| FmuError::ContainsNul(found.var.name.clone()))?;
            out.push(c);
        }
        self.string_out = out;
        Ok(self.string_out.iter().map(|c| c.as_ptr()).collect())
    }

    fn no_variables_of_type(&self, type_name: &'static str, vrs: &[u32]) -> FmuResult {
        match vrs.first() {
            None => Ok(()),
            Some(&vr) => Err(FmuError::NoVariablesOfType {
                vr,
                type_name,
                model: self.model_name(),
            }),
        }
    }

    fn do_step(&mut self, current: f64, dt: f64) -> FmuResult {
        self.allow(Call::DoStep)?;
        if !current.is_finite() {
            return Err(FmuError::not_finite("currentCommunicationPoint", current));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FmuError::BadStepSize(dt));
        }
        let t = self.model.time(&self.cx);
        if (current - t).abs() > 1e-9 * t.abs().max(1.0) {
            return Err(FmuError::TimeMismatch { current, time: t });
        }
        if let Some(stop) = self.cx.experiment.stop_time {
            if current + dt > stop + 1e-9 * stop.abs().max(1.0) {
                return Err(FmuError::PastStopTime { current, dt, stop });
            }
        }
        self.model.do_step(&self.cx, t, dt)
    }

    fn time(&self) -> f64 {
        self.model.time(&self.cx)
    }

    fn set_time(&mut self, t: f64) -> FmuResult {
        self.allow(Call::SetTime)?;
        if !t.is_finite() {
            return Err(FmuError::not_finite("time", t));
        }
        self.model.set_time(t);
        Ok(())
    }

    fn set_continuous_states(&mut self, x: &[f64]) -> FmuResult {
        self.allow(Call::SetContinuousStates)?;
        self.count(x.len(), M::N_STATES, false)?;
        self.model.set_continuous_states(&self.cx, x)
    }

    fn get_continuous_states(&mut self, out: &mut [f64]) -> FmuResult {
        self.allow(Call::GetContinuousStates)?;
        self.count(out.len(), M::N_STATES, false)?;
        self.model.get_continuous_states(&self.cx, out)
    }

    fn get_derivatives(&mut self, out: &mut [f64]) -> FmuResult {
        self.allow(Call::GetDerivatives)?;
        self.count(out.len(), M::N_STATES, false)?;
        self.model.get_derivatives(&self.cx, out)
    }

    fn get_event_indicators(&mut self, out: &mut [f64]) -> FmuResult {
        self.allow(Call::GetEventIndicators)?;
        self.count(out.len(), M::N_EVENT_INDICATORS, true)?;
        self.model.get_event_indicators(&self.cx, out)
    }

    /// The nominals the table declares for the states (1 where it declares none).
    fn get_nominals(&mut self, out: &mut [f64]) -> FmuResult {
        self.allow(Call::GetNominals)?;
        self.count(out.len(), M::N_STATES, false)?;
        let t = self.table();
        for (o, vr) in out.iter_mut().zip(t.state_vrs()) {
            *o = t.by_vr(vr).and_then(|v| v.nominal()).unwrap_or(1.0);
        }
        Ok(())
    }

    fn enter_event_mode(&mut self) -> FmuResult {
        self.allow(Call::EnterEventMode)?;
        self.set_mode(Mode::Event);
        Ok(())
    }

    fn update_discrete_states(&mut self) -> FmuResult {
        self.allow(Call::UpdateDiscreteStates)?;
        let t = self.time();
        self.cx
            .log
            .event(|| format!("event at t = {t} s: no discrete state changes"));
        Ok(())
    }

    fn enter_continuous_time_mode(&mut self) -> FmuResult {
        self.allow(Call::EnterContinuousTimeMode)?;
        self.set_mode(Mode::ContinuousTime);
        Ok(())
    }

    fn completed_integrator_step(&mut self) -> FmuResult {
        self.allow(Call::CompletedIntegratorStep)
    }

    fn require_fmu_state(&self) -> FmuResult {
        if self.table().kind().fmu_state() {
            Ok(())
        } else {
            Err(FmuError::NoFmuState {
                model: self.model_name(),
            })
        }
    }

    fn snapshot_bytes(&self) -> FmuResult<Vec<u8>> {
        self.allow(Call::GetFmuState)?;
        let values = &self.cx.values;
        let mut model = Vec::new();
        self.model.save(&mut model);
        let snap = Snapshot {
            format: state_format::FORMAT_VERSION,
            version: self.cx.version,
            interface: self.cx.interface,
            mode: self.cx.mode,
            event_mode_used: self.cx.event_mode_used,
            values: values.settable().map(|i| values.real(i)).collect(),
            model,
            start_time: self.cx.experiment.start_time,
            stop_time: self.cx.experiment.stop_time,
            tolerance: self.cx.experiment.tolerance,
            strings: Some(
                values
                    .settable_strings()
                    .map(|i| values.string(i).to_string())
                    .collect(),
            ),
        };
        Ok(state_format::encode(&snap, self.table().token()))
    }

    fn restore_bytes(&mut self, bytes: &[u8]) -> FmuResult {
        let snap = state_format::decode(bytes, self.table().token(), M::LAYOUTS)
            .map_err(FmuError::StateRefused)?;
        // Restore on a copy of the values, commit only when the model takes them.
        let values = self
            .restored_values(&snap)
            .map_err(FmuError::StateRefused)?;
        let old_values = std::mem::replace(&mut self.cx.values, values);
        let old_tolerance = std::mem::replace(&mut self.cx.experiment.tolerance, snap.tolerance);
        if let Err(e) = self.model.restore(&self.cx, snap.mode, &snap.model) {
            self.cx.values = old_values;
            self.cx.experiment.tolerance = old_tolerance;
            return Err(FmuError::StateRefused(StateError::Model(Box::new(e))));
        }
        self.cx.experiment.start_time = snap.start_time;
        self.cx.experiment.stop_time = snap.stop_time;
        self.set_mode(snap.mode);
        let (t, mode) = (self.time(), self.cx.mode);
        self.cx
            .log
            .event(|| format!("FMU state restored (t = {t} s, mode {mode:?})"));
        Ok(())
    }

    fn check_serialized(&self, bytes: &[u8]) -> FmuResult {
        let snap = state_format::decode(bytes, self.table().token(), M::LAYOUTS)
            .map_err(FmuError::SerializedStateRefused)?;
        self.restored_values(&snap)
            .map_err(FmuError::SerializedStateRefused)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Plant;
    use crate::state_format::tests::unhex;
    use modeldescription::vr;

    fn plant(version: FmiVersion, interface: Interface) -> Instance<Plant> {
        Instance::new(Instantiation {
            name: "t".into(),
            version,
            interface,
            logging_on: false,
            log_sink: None,
            event_mode_used: false,
        })
    }

    fn cs() -> Instance<Plant> {
        plant(FmiVersion::V2, Interface::CoSimulation)
    }

    fn initialized() -> Instance<Plant> {
        let mut i = cs();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    }

    #[test]
    fn do_step_before_initialization_is_refused() {
        let mut i = cs();
        let e = i.do_step(0.0, 1e-3).unwrap_err().to_string();
        assert!(e.contains("not allowed in mode Instantiated"), "{e}");
    }

    #[test]
    fn nan_input_is_refused_by_name_and_not_stored() {
        let mut i = initialized();
        let e = i
            .set_real(&[vr::H + 1], &[f64::NAN])
            .unwrap_err()
            .to_string();
        assert!(e.contains("h2"), "{e}");
        let mut out = [1.0];
        i.get_real(&[vr::H + 1], &mut out).unwrap();
        assert_eq!(out[0], 0.0);
    }

    #[test]
    fn refused_parameter_fails_at_exit_initialization_naming_it() {
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr::EA], &[0.0]).unwrap();
        let e = i.exit_initialization_mode().unwrap_err().to_string();
        assert!(e.contains("EA"), "{e}");
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr::ORIGIN + 1], &[0.02]).unwrap(); // O1_y off the sphere
        let e = i.exit_initialization_mode().unwrap_err().to_string();
        assert!(e.contains("O1"), "{e}");
    }

    #[test]
    fn stepping_past_the_stop_time_is_refused() {
        let mut i = cs();
        i.setup_experiment(None, 0.0, Some(0.002)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        i.do_step(1e-3, 1e-3).unwrap();
        let e = i.do_step(2e-3, 1e-3).unwrap_err().to_string();
        assert!(e.contains("stopTime"), "{e}");
    }

    #[test]
    fn a_step_beyond_the_work_budget_is_refused_naming_max_steps_and_loses_nothing() {
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr::MAX_STEPS], &[40.0]).unwrap();
        i.exit_initialization_mode().unwrap();
        i.set_real(&[vr::H], &[1e-3]).unwrap();
        let before = i.snapshot_bytes().unwrap();
        // 0.1 s of a 1 mm pull takes about 360 internal steps in one call, and at most 26 in
        // each of 1 ms (the default tolerance; measured)
        let e = i.do_step(0.0, 0.1).unwrap_err().to_string();
        assert!(e.contains("max_steps = 40"), "{e}");
        // with the state it started from and the inputs, to the last bit, to repeat it offline
        assert!(
            e.contains("it started from q = [1.0, 0.0, 0.0, 0.0], omega = [0.0, 0.0, 0.0] rad/s")
                && e.contains(
                    "with h = [0.001, 0.0, 0.0, 0.0] m and tau_ext = [0.0, 0.0, 0.0] N.m"
                ),
            "{e}"
        );
        assert_eq!(i.snapshot_bytes().unwrap(), before);
        assert_eq!(i.time(), 0.0);
        // the same 0.1 s in steps within the budget
        for _ in 0..100 {
            let t = i.time();
            i.do_step(t, 1e-3).unwrap();
        }
        assert!((i.time() - 0.1).abs() < 1e-12);
    }

    #[test]
    fn max_steps_must_be_a_whole_number_of_steps() {
        for bad in [1.5, 0.0, -3.0, 5e9, f64::INFINITY] {
            let mut i = cs();
            i.enter_initialization_mode().unwrap();
            let e = match i.set_real(&[vr::MAX_STEPS], &[bad]) {
                Err(e) => e.to_string(),
                Ok(()) => i.exit_initialization_mode().unwrap_err().to_string(),
            };
            assert!(e.contains("max_steps"), "{bad}: {e}");
        }
    }

    #[test]
    fn parameters_are_fixed_after_initialization() {
        let mut i = initialized();
        let e = i.set_real(&[vr::EA], &[5000.0]).unwrap_err().to_string();
        assert!(e.contains("EA"), "{e}");
    }

    #[test]
    fn state_round_trip_is_bit_exact() {
        let mut i = initialized();
        i.set_real(&[vr::H, vr::H + 1], &[1e-3, -1e-3]).unwrap();
        for _ in 0..10 {
            let t = i.time();
            i.do_step(t, 1e-3).unwrap();
        }
        let saved = i.snapshot_bytes().unwrap();
        let mut a = [0.0; 3];
        let mut b = [0.0; 3];
        let vrs = [vr::THETA, vr::THETA + 1, vr::THETA + 2];
        for _ in 0..5 {
            let t = i.time();
            i.do_step(t, 1e-3).unwrap();
        }
        i.get_real(&vrs, &mut a).unwrap();
        i.restore_bytes(&saved).unwrap();
        for _ in 0..5 {
            let t = i.time();
            i.do_step(t, 1e-3).unwrap();
        }
        i.get_real(&vrs, &mut b).unwrap();
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
        assert_ne!(a, [0.0; 3]);
    }

    #[test]
    fn corrupted_state_is_refused_and_the_instance_untouched() {
        let mut i = initialized();
        let mut saved = i.snapshot_bytes().unwrap();
        let before = i.snapshot_bytes().unwrap();
        let k = saved.len() / 2;
        saved[k] ^= 0x40;
        assert!(i.restore_bytes(&saved).is_err());
        assert!(i.restore_bytes(&saved[..saved.len() - 3]).is_err());
        assert!(i.restore_bytes(b"not a state").is_err());
        assert_eq!(i.snapshot_bytes().unwrap(), before);
    }

    fn hex(b: &[u8]) -> String {
        b.iter().map(|x| format!("{x:02x}")).collect()
    }

    /// The two states of the golden files: one of model exchange in continuous-time mode, one
    /// of co-simulation right after initialization.
    fn golden_states() -> (Instance<Plant>, Instance<Plant>) {
        let mut me = plant(FmiVersion::V3, Interface::ModelExchange);
        me.setup_experiment(Some(1e-6), 0.5, Some(3.0)).unwrap();
        me.set_real(&[vr::H + 1, vr::EA, vr::THETA0], &[1e-3, 4000.0, 0.0])
            .unwrap();
        me.enter_initialization_mode().unwrap();
        me.exit_initialization_mode().unwrap();
        me.update_discrete_states().unwrap();
        me.enter_continuous_time_mode().unwrap();
        me.set_time(0.75).unwrap();
        me.set_continuous_states(&[0.9, 0.1, 0.2, 0.3, 0.4, -0.5, 0.6])
            .unwrap();
        let mut cs = cs();
        cs.setup_experiment(None, 0.0, None).unwrap();
        cs.set_real(&[vr::TAU_EXT], &[0.01]).unwrap();
        cs.enter_initialization_mode().unwrap();
        cs.exit_initialization_mode().unwrap();
        (me, cs)
    }

    #[test]
    fn the_plant_writes_format_version_3_states() {
        // the bytes the FMUs of format version 3 write for the two golden states: those of
        // version 2 with the String parameters after them
        let (me, cs) = golden_states();
        let bytes = me.snapshot_bytes().unwrap();

        assert_eq!(
            hex(&bytes),
            include_str!("../tests/data/state_v3_plant_me.hex").trim()
        );
        let mut again = plant(FmiVersion::V3, Interface::ModelExchange);
        again.restore_bytes(&bytes).unwrap();
        assert_eq!(again.snapshot_bytes().unwrap(), bytes);
        assert_eq!(
            hex(&cs.snapshot_bytes().unwrap()),
            include_str!("../tests/data/state_v3_plant_cs.hex").trim()
        );
    }

    #[test]
    fn string_parameters_are_saved_and_restored() {
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        let rig_id = vr::RIG_ID;
        i.set_string(&[rig_id], &["rigA".to_string()]).unwrap();
        let saved = i.snapshot_bytes().unwrap();
        i.set_string(&[rig_id], &["rigB".to_string()]).unwrap();
        i.restore_bytes(&saved).unwrap();
        assert_eq!(
            i.cx.values.string_of(modeldescription::plant::Role::RigId),
            "rigA"
        );
        // a state of format version 2 has none: the instance keeps its own
        i.set_string(&[rig_id], &["rigB".to_string()]).unwrap();
        let v2 = unhex(include_str!("../tests/data/state_v2_plant_cs.hex"));
        i.restore_bytes(&v2).unwrap();
        assert_eq!(
            i.cx.values.string_of(modeldescription::plant::Role::RigId),
            "rigB"
        );
    }

    #[test]
    fn states_of_format_versions_1_and_2_are_read_and_continue() {
        // the same two states as written by the FMUs of format versions 1 (no linearisation)
        // and 2 (no strings): restored, each is the state of version 3 (the golden states have
        // no linearisation yet, and their strings are the start values), byte for byte
        for (old, new, interface) in [
            (
                include_str!("../tests/data/state_v1_plant_me.hex"),
                include_str!("../tests/data/state_v3_plant_me.hex"),
                Interface::ModelExchange,
            ),
            (
                include_str!("../tests/data/state_v1_plant_cs.hex"),
                include_str!("../tests/data/state_v3_plant_cs.hex"),
                Interface::CoSimulation,
            ),
            (
                include_str!("../tests/data/state_v2_plant_me.hex"),
                include_str!("../tests/data/state_v3_plant_me.hex"),
                Interface::ModelExchange,
            ),
            (
                include_str!("../tests/data/state_v2_plant_cs.hex"),
                include_str!("../tests/data/state_v3_plant_cs.hex"),
                Interface::CoSimulation,
            ),
        ] {
            // the golden ME state is of FMI 3.0, the CS one of FMI 2.0 (`cs()`)
            let mut i = match interface {
                Interface::ModelExchange => plant(FmiVersion::V3, interface),
                Interface::CoSimulation => cs(),
            };
            i.restore_bytes(&unhex(old)).unwrap();
            assert_eq!(hex(&i.snapshot_bytes().unwrap()), new.trim());
        }
    }

    #[test]
    fn a_state_with_a_linearisation_continues_bit_for_bit() {
        // co-simulation at rtol 1e-3, where Auto takes the exponential method for held inputs
        let mut i = cs();
        i.setup_experiment(Some(1e-3), 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.set_real(&[vr::H, vr::H + 2], &[2e-4, -1e-4]).unwrap();
        for _ in 0..20 {
            let t = i.time();
            i.do_step(t, 1e-3).unwrap();
        }
        let saved = i.snapshot_bytes().unwrap();
        let vrs = [vr::THETA, vr::THETA + 1, vr::THETA + 2];
        let run = |i: &mut Instance<Plant>| {
            for _ in 0..20 {
                let t = i.time();
                i.do_step(t, 1e-3).unwrap();
            }
            let mut out = [0.0; 3];
            i.get_real(&vrs, &mut out).unwrap();
            out.map(f64::to_bits)
        };
        let a = run(&mut i);
        let mut other = cs();
        other.restore_bytes(&saved).unwrap();
        assert_eq!(run(&mut other), a);
        // the saved linearisation is there: flag 1 and the step size it was last used with, a
        // whole fraction of the 1 ms call (the exponential method's steps are on such a grid)
        let snap =
            state_format::decode(&saved, i.table().token(), <Plant as FmuModel>::LAYOUTS).unwrap();
        let at = 9 + 7 + 1;
        assert_eq!(snap.model[at], 1.0);
        let parts = 1e-3 / snap.model[at + 1];
        assert!(
            (parts - parts.round()).abs() < 1e-9 && parts >= 1.0,
            "{parts}"
        );
    }

    #[test]
    fn states_of_the_plant_before_max_steps_are_refused_as_another_model() {
        // format version 1 as well, but written by the plant before it had max_steps: another
        // model (its token differs), so refused whole and the instance untouched
        for (old, interface) in [
            (
                include_str!("../tests/data/state_v1_plant_me_before_max_steps.hex"),
                Interface::ModelExchange,
            ),
            (
                include_str!("../tests/data/state_v1_plant_cs_before_max_steps.hex"),
                Interface::CoSimulation,
            ),
        ] {
            let mut i = plant(FmiVersion::V3, interface);
            let before = i.snapshot_bytes().unwrap();
            let e = i.restore_bytes(&unhex(old)).unwrap_err().to_string();
            assert!(e.contains("token mismatch"), "{e}");
            assert_eq!(i.snapshot_bytes().unwrap(), before);
        }
    }
}
