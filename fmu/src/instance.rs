//! The model core shared by the FMI 2.0 and FMI 3.0 wrappers: one [`Instance`] holds everything an
//! FMU instance needs (values, model, state, mode, logger), with no global state.
//!
//! Every method checks the FMI state machine, validates its arguments and returns a [`FmuError`]
//! that names the reason (and the variable, for bad values); the wrappers log it through the
//! importer's logger and turn it into a status.

use crate::controllers::Core;
use crate::rig::{self, Measured, ZenohMode};
use crate::state_format::{self, Snapshot};
use modeldescription::{
    table_of, Causality, ModelKind, Role, Start, Table, VarType, Variable, N_EVENT_INDICATORS,
    N_STATES,
};
use nalgebra::{Quaternion, UnitQuaternion};
use std::ffi::{c_char, CString};
use tendon_joint::{Inputs, Model, Params, State, Vec3};

/// Which standard the instance was created through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    V2,
    V3,
}

/// Co-simulation or model exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

/// The FMI state machine, as far as this FMU needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// After instantiate (and reset): parameters and inputs may be set.
    Instantiated,
    /// Between enter- and exitInitializationMode.
    Initialization,
    /// Co-simulation: ready for doStep (FMI 2.0 "slaveInitialized", FMI 3.0 Step Mode).
    Step,
    /// Model exchange (and FMI 3.0 co-simulation with event mode): Event Mode.
    Event,
    /// Model exchange: Continuous-Time Mode.
    ContinuousTime,
    /// After terminate.
    Terminated,
}

impl Mode {
    pub(crate) fn to_u8(self) -> u8 {
        match self {
            Mode::Instantiated => 0,
            Mode::Initialization => 1,
            Mode::Step => 2,
            Mode::Event => 3,
            Mode::ContinuousTime => 4,
            Mode::Terminated => 5,
        }
    }
    pub(crate) fn from_u8(b: u8) -> Option<Mode> {
        Some(match b {
            0 => Mode::Instantiated,
            1 => Mode::Initialization,
            2 => Mode::Step,
            3 => Mode::Event,
            4 => Mode::ContinuousTime,
            5 => Mode::Terminated,
            _ => return None,
        })
    }
    fn has_model(self) -> bool {
        matches!(
            self,
            Mode::Step | Mode::Event | Mode::ContinuousTime | Mode::Terminated
        )
    }
}

/// Status, mapped by the wrappers onto fmi2Status / fmi3Status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
}

/// An error with its status and a message naming the reason.
#[derive(Debug, Clone, PartialEq)]
pub struct FmuError {
    pub status: Status,
    pub message: String,
}

impl FmuError {
    pub fn error(message: impl Into<String>) -> FmuError {
        FmuError {
            status: Status::Error,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for FmuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

/// Result of the core methods.
pub type FmuResult<T = ()> = Result<T, FmuError>;

/// Log categories (bit flags); names as in modelDescription.xml.
pub mod category {
    pub const ERROR: u8 = 1;
    pub const WARNING: u8 = 2;
    pub const EVENTS: u8 = 4;
    pub const CALLS: u8 = 8;
    pub const ALL: u8 = ERROR | WARNING | EVENTS | CALLS;
    /// Bit of a category name.
    pub fn from_name(name: &str) -> Option<u8> {
        Some(match name {
            "logStatusError" => ERROR,
            "logStatusWarning" => WARNING,
            "logEvents" => EVENTS,
            "logCalls" => CALLS,
            _ => return None,
        })
    }
    /// Name of a single category bit.
    pub fn name(bit: u8) -> &'static str {
        match bit {
            ERROR => "logStatusError",
            WARNING => "logStatusWarning",
            EVENTS => "logEvents",
            _ => "logCalls",
        }
    }
}

/// Where log messages go: (status, category, message). Set by the wrapper at instantiation.
pub type LogSink = Box<dyn Fn(Status, &str, &str)>;

/// Tag in front of every instance, to catch pointers that are not ours (a cheap, partial check).
pub const INSTANCE_TAG: u64 = 0x5445_4e44_4f4e_4a54; // "TENDONJT"

/// One FMU instance.
pub struct Instance {
    tag: u64,
    pub name: String,
    pub version: FmiVersion,
    pub interface: Interface,
    pub(crate) mode: Mode,
    /// A panic was caught in an earlier call: the instance may be inconsistent; only free is allowed.
    pub(crate) poisoned: bool,
    log_sink: Option<LogSink>,
    categories: u8,
    /// FMI 3.0 co-simulation: the importer uses Event Mode.
    pub(crate) event_mode_used: bool,
    table: &'static Table,
    /// Values of parameters and inputs by table index (Booleans as 0.0 / 1.0); other entries unused.
    values: Vec<f64>,
    inputs: Inputs,
    model: Option<Model>,
    /// The controller or sensor model (all models but the plant), built like `model`.
    core: Option<Core>,
    /// Co-simulation state (also the initial state of model exchange).
    sim: State,
    /// Model-exchange continuous states [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z].
    y: [f64; N_STATES],
    /// Model-exchange time.
    me_time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    /// Tolerance given by the importer (setupExperiment / enterInitializationMode); replaces rtol.
    tolerance: Option<f64>,
    /// Values of String parameters by table index (empty for other variables).
    strings: Vec<String>,
    /// The strings handed out by the last getString (valid until the next call, as FMI says).
    string_out: Vec<CString>,
    /// The Zenoh rig bridge, open between exitInitializationMode and terminate / reset / free.
    rig: Option<rig::Link>,
    /// The rig's measurements at the end of the last doStep.
    measured: Measured,
}

/// The value-reference and value counts of a get/set call must agree.
fn same_length(vrs: usize, values: usize, what: &str) -> FmuResult {
    if vrs == values {
        return Ok(());
    }
    Err(FmuError::error(format!(
        "{vrs} value references but {what}{values} values"
    )))
}

fn start_strings(t: &Table) -> Vec<String> {
    t.variables()
        .iter()
        .map(|v| match v.start {
            Some(Start::String(s)) => s.to_string(),
            _ => String::new(),
        })
        .collect()
}

fn start_values(t: &Table) -> Vec<f64> {
    t.variables()
        .iter()
        .map(|v| v.start_f64().unwrap_or(0.0))
        .collect()
}

fn mode_list(modes: &[Mode]) -> String {
    modes
        .iter()
        .map(|m| format!("{m:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Instance {
    /// A new plant instance, in mode Instantiated, with the start values of the table.
    pub fn new(
        name: &str,
        version: FmiVersion,
        interface: Interface,
        logging_on: bool,
        log_sink: Option<LogSink>,
    ) -> Instance {
        Instance::new_for(
            ModelKind::Plant,
            name,
            version,
            interface,
            logging_on,
            log_sink,
        )
    }

    /// A new instance of any model, in mode Instantiated, with the start values of its table.
    pub fn new_for(
        kind: ModelKind,
        name: &str,
        version: FmiVersion,
        interface: Interface,
        logging_on: bool,
        log_sink: Option<LogSink>,
    ) -> Instance {
        let t = table_of(kind);
        let values = start_values(t);
        let mut inst = Instance {
            tag: INSTANCE_TAG,
            name: name.to_string(),
            version,
            interface,
            mode: Mode::Instantiated,
            poisoned: false,
            log_sink,
            categories: if logging_on {
                category::ALL
            } else {
                category::ERROR | category::WARNING
            },
            event_mode_used: false,
            table: t,
            values,
            inputs: Inputs::zeros(modeldescription::N_TENDONS),
            model: None,
            core: None,
            sim: State {
                q: UnitQuaternion::identity(),
                omega: Vec3::zeros(),
                time: 0.0,
                step_hint: 0.0,
            },
            y: [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            me_time: 0.0,
            start_time: 0.0,
            stop_time: None,
            tolerance: None,
            strings: start_strings(t),
            string_out: Vec::new(),
            rig: None,
            measured: Measured::default(),
        };
        inst.sync_inputs();
        inst
    }

    /// The variable table of this instance's model.
    pub fn table(&self) -> &'static Table {
        self.table
    }

    fn kind(&self) -> ModelKind {
        self.table.kind()
    }

    /// Refuses the FMU-state functions for models that declare canGetAndSetFMUstate = false.
    pub fn require_fmu_state(&self) -> FmuResult {
        if self.kind().fmu_state() {
            Ok(())
        } else {
            Err(FmuError::error(format!(
                "{} does not support FMU state (canGetAndSetFMUstate = false)",
                self.kind().identifier()
            )))
        }
    }

    /// The controller core, built on demand in Initialization mode (so that outputs can be read).
    fn ensure_core(&mut self) -> FmuResult<&mut Core> {
        if self.core.is_none() {
            self.core = Some(Core::build(self.table, &self.values, self.start_time)?);
        }
        Ok(self.core.as_mut().expect("just built"))
    }

    /// True if the tag matches (used by the wrappers on incoming pointers).
    pub fn tag_ok(&self) -> bool {
        self.tag == INSTANCE_TAG
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    // ------------------------------------------------------------------ logging

    /// True if messages of this category go to the logger.
    pub fn logs(&self, cat: u8) -> bool {
        self.categories & cat != 0 && self.log_sink.is_some()
    }

    /// Log a message of a category (dropped when the category is off).
    pub fn log(&self, status: Status, cat: u8, message: &str) {
        if self.logs(cat) {
            if let Some(sink) = &self.log_sink {
                sink(status, category::name(cat), message);
            }
        }
    }

    /// Log an error or warning in the category its status belongs to.
    pub fn log_status(&self, status: Status, message: &str) {
        let cat = if status >= Status::Discard {
            category::ERROR
        } else {
            category::WARNING
        };
        self.log(status, cat, message);
    }

    /// fmi2SetDebugLogging / fmi3SetDebugLogging. With no categories, `on` switches all categories
    /// on, and off switches the debug categories (logEvents, logCalls) off: errors and warnings still
    /// reach the logger unless they are switched off by name.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> FmuResult {
        if categories.is_empty() {
            if on {
                self.categories = category::ALL;
            } else {
                self.categories &= !(category::EVENTS | category::CALLS);
            }
            return Ok(());
        }
        let mut bits = 0;
        for c in categories {
            bits |= category::from_name(c).ok_or_else(|| {
                FmuError::error(format!(
                    "unknown log category \"{c}\" (known: logStatusError, logStatusWarning, logEvents, logCalls)"
                ))
            })?;
        }
        if on {
            self.categories |= bits;
        } else {
            self.categories &= !bits;
        }
        Ok(())
    }

    // ------------------------------------------------------------------ state machine

    fn require(&self, allowed: &[Mode], what: &str) -> FmuResult {
        if allowed.contains(&self.mode) {
            Ok(())
        } else {
            Err(FmuError::error(format!(
                "{what} is not allowed in mode {:?} (allowed in: {})",
                self.mode,
                mode_list(allowed)
            )))
        }
    }

    fn require_interface(&self, interface: Interface, what: &str) -> FmuResult {
        if self.interface == interface {
            Ok(())
        } else {
            Err(FmuError::error(format!(
                "{what} needs an instance of {interface:?}, but this one was instantiated for {:?}",
                self.interface
            )))
        }
    }

    fn set_mode(&mut self, mode: Mode) {
        if self.mode != mode {
            if self.logs(category::EVENTS) {
                self.log(
                    Status::Ok,
                    category::EVENTS,
                    &format!("mode {:?} -> {mode:?}", self.mode),
                );
            }
            self.mode = mode;
        }
    }

    /// fmi2SetupExperiment (and the experiment part of fmi3EnterInitializationMode).
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> FmuResult {
        self.require(&[Mode::Instantiated], "setupExperiment")?;
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0) {
                return Err(FmuError::error(format!(
                    "tolerance = {tol} is invalid: it must be finite and > 0"
                )));
            }
        }
        if !start_time.is_finite() {
            return Err(FmuError::error(format!(
                "startTime = {start_time} is not finite"
            )));
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return Err(FmuError::error(format!(
                    "stopTime = {stop} is invalid: it must be finite and >= startTime = {start_time}"
                )));
            }
        }
        self.tolerance = tolerance;
        self.start_time = start_time;
        self.stop_time = stop_time;
        self.sim.time = start_time;
        self.me_time = start_time;
        Ok(())
    }

    /// fmi2EnterInitializationMode / fmi3EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> FmuResult {
        self.require(&[Mode::Instantiated], "enterInitializationMode")?;
        self.set_mode(Mode::Initialization);
        Ok(())
    }

    /// fmi2ExitInitializationMode / fmi3ExitInitializationMode: builds the model (a parameter the
    /// library refuses fails here, named) and the initial state.
    pub fn exit_initialization_mode(&mut self) -> FmuResult {
        self.require(&[Mode::Initialization], "exitInitializationMode")?;
        if self.kind() != ModelKind::Plant {
            self.core = Some(Core::build(self.table, &self.values, self.start_time)?);
            self.sim.time = self.start_time;
            let next = match self.version {
                FmiVersion::V3 if self.event_mode_used => Mode::Event,
                _ => Mode::Step,
            };
            self.set_mode(next);
            return Ok(());
        }
        let model = self.build_model()?;
        model
            .check_inputs(&self.inputs)
            .map_err(|e| FmuError::error(format!("the inputs are refused: {e}")))?;
        let bridge = self.rig_settings()?;
        self.initial_state(&model);
        self.model = Some(model);
        if bridge.mode != ZenohMode::Off {
            if self.interface == Interface::ModelExchange {
                return Err(FmuError::error(format!(
                    "zenoh_mode = {:?} needs co-simulation: the rig bridge runs at doStep, so model exchange takes zenoh_mode = off only",
                    self.string_of(Role::ZenohMode)
                )));
            }
            let mut link = rig::Link::open(&bridge, self.start_time)?;
            for note in link.take_notes() {
                self.log(Status::Ok, category::EVENTS, &note);
            }
            self.measured = link.measured();
            self.rig = Some(link);
        }
        let next = match (self.interface, self.version) {
            (Interface::ModelExchange, _) => Mode::Event,
            (Interface::CoSimulation, FmiVersion::V3) if self.event_mode_used => Mode::Event,
            (Interface::CoSimulation, _) => Mode::Step,
        };
        self.set_mode(next);
        Ok(())
    }

    /// fmi3EnterStepMode (co-simulation with event mode).
    pub fn enter_step_mode(&mut self) -> FmuResult {
        self.require_interface(Interface::CoSimulation, "enterStepMode")?;
        self.require(&[Mode::Event], "enterStepMode")?;
        self.set_mode(Mode::Step);
        Ok(())
    }

    /// fmi2Terminate / fmi3Terminate.
    pub fn terminate(&mut self) -> FmuResult {
        self.require(
            &[Mode::Step, Mode::Event, Mode::ContinuousTime],
            "terminate",
        )?;
        let closed = self.close_rig();
        self.set_mode(Mode::Terminated);
        closed
    }

    /// Close the rig bridge, if open (terminate, reset, free).
    pub fn close_rig(&mut self) -> FmuResult {
        match self.rig.take() {
            Some(link) => {
                let r = link.close();
                self.log(Status::Ok, category::EVENTS, "zenoh bridge closed");
                r
            }
            None => Ok(()),
        }
    }

    /// The bridge parameters, checked.
    fn rig_settings(&self) -> FmuResult<rig::Settings> {
        Ok(rig::Settings {
            mode: ZenohMode::parse(self.string_of(Role::ZenohMode))?,
            connect: self.string_of(Role::ZenohConnect).to_string(),
            config: self.string_of(Role::ZenohConfig).to_string(),
            rig_id: self.string_of(Role::RigId).to_string(),
            realtime: self.value_of(Role::Realtime) != 0.0,
            timeout: self.value_of(Role::RigTimeout),
        })
    }

    fn string_of(&self, role: Role) -> &str {
        let i = self
            .table
            .index_of(self.table.vr_of(role))
            .expect("roles of the table have an index");
        &self.strings[i]
    }

    fn shadowing(&self) -> bool {
        self.rig.is_some() && self.string_of(Role::ZenohMode) == "shadow"
    }

    /// fmi2Reset / fmi3Reset: back to Instantiated with the start values.
    pub fn reset(&mut self) -> FmuResult {
        let closed = self.close_rig();
        self.measured = Measured::default();
        self.strings = start_strings(self.table);
        self.values = start_values(self.table);
        self.sync_inputs();
        self.model = None;
        self.core = None;
        self.sim = State {
            q: UnitQuaternion::identity(),
            omega: Vec3::zeros(),
            time: 0.0,
            step_hint: 0.0,
        };
        self.y = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        self.me_time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.tolerance = None;
        self.set_mode(Mode::Instantiated);
        closed
    }

    // ------------------------------------------------------------------ parameters -> model

    fn value_of(&self, role: Role) -> f64 {
        let i = self
            .table
            .index_of(self.table.vr_of(role))
            .expect("roles of the table have an index");
        self.values[i]
    }

    /// The library parameters from the current values, with the given (validated) layout. Fields
    /// the FMU has no variables for keep the prototype's values.
    fn params_with(&self, layout: tendon_joint::Layout) -> Params {
        let v = |r: Role| self.value_of(r);
        let mut inertia = nalgebra::Matrix3::zeros();
        for (i, j, _) in modeldescription::J_ENTRIES {
            inertia[(i, j)] = v(Role::Inertia(i, j));
            inertia[(j, i)] = v(Role::Inertia(i, j));
        }
        let mut p = Params::prototype();
        p.layout = layout;
        p.ea = v(Role::Ea);
        p.l_route = v(Role::LRoute);
        p.inertia = inertia;
        p.damping = Vec3::new(
            v(Role::Damping(0)),
            v(Role::Damping(1)),
            v(Role::Damping(2)),
        );
        p.link_mass = v(Role::LinkMass);
        p.com = Vec3::new(v(Role::Com(0)), v(Role::Com(1)), v(Role::Com(2)));
        p.gravity = Vec3::new(
            v(Role::Gravity(0)),
            v(Role::Gravity(1)),
            v(Role::Gravity(2)),
        );
        p.gyroscopic = v(Role::Gyroscopic) != 0.0;
        // the importer's tolerance (setupExperiment / enterInitializationMode) replaces rtol
        p.tolerance.rtol = self.tolerance.unwrap_or(v(Role::Rtol));
        p.tolerance.atol = v(Role::Atol);
        p.friction = tendon_joint::Friction {
            mu_static: v(Role::FrictionStatic),
            mu_kinetic: v(Role::FrictionKinetic),
        };
        p
    }

    /// Build (validate) the model from the current parameter values. Errors name the parameter.
    fn build_model(&self) -> FmuResult<Model> {
        let n = modeldescription::N_TENDONS;
        let v = |r: Role| self.value_of(r);
        let point =
            |f: fn(usize, usize) -> Role, k: usize| Vec3::new(v(f(k, 0)), v(f(k, 1)), v(f(k, 2)));
        let origins: Vec<Vec3> = (0..n).map(|k| point(Role::Origin, k)).collect();
        let insertions: Vec<Vec3> = (0..n).map(|k| point(Role::Insertion, k)).collect();
        let layout = tendon_joint::Layout::new(v(Role::Radius), origins, insertions)
            .map_err(|e| FmuError::error(format!("parameter {} is refused: {e}", e.parameter())))?;
        let params = self.params_with(layout);
        Model::new(params).map_err(|e| {
            let name = e.parameter();
            let name = if name == "rtol" && self.tolerance.is_some() {
                "rtol (the importer's tolerance)".to_string()
            } else {
                name
            };
            FmuError::error(format!("parameter {name} is refused: {e}"))
        })
    }

    fn initial_state(&mut self, model: &Model) {
        let theta = [
            self.value_of(Role::Theta0(0)),
            self.value_of(Role::Theta0(1)),
            self.value_of(Role::Theta0(2)),
        ];
        let omega = Vec3::new(
            self.value_of(Role::Omega0(0)),
            self.value_of(Role::Omega0(1)),
            self.value_of(Role::Omega0(2)),
        );
        let mut s = model.initial_state(theta, omega);
        s.time = self.start_time;
        self.y = pack(&s);
        self.me_time = self.start_time;
        self.sim = s;
    }

    /// The model, built on demand in Initialization mode (so that initial unknowns can be read).
    fn ensure_model(&mut self) -> FmuResult<&Model> {
        if self.model.is_none() {
            let m = self.build_model()?;
            self.initial_state(&m);
            self.model = Some(m);
        }
        Ok(self.model.as_ref().expect("just built"))
    }

    fn sync_inputs(&mut self) {
        if self.kind() != ModelKind::Plant {
            return;
        }
        for k in 0..modeldescription::N_TENDONS {
            self.inputs.h[k] = self.value_of(Role::H(k));
        }
        for a in 0..3 {
            self.inputs.tau_ext[a] = self.value_of(Role::TauExt(a));
        }
    }

    // ------------------------------------------------------------------ get / set

    fn variable(&self, vr: u32, ty: VarType) -> FmuResult<(usize, &'static Variable)> {
        let t: &'static Table = self.table;
        let i = t.index_of(vr).ok_or_else(|| {
            FmuError::error(format!(
                "value reference {vr} is not a variable of {}",
                t.kind().identifier()
            ))
        })?;
        let v = &t.variables()[i];
        if v.var_type != ty {
            return Err(FmuError::error(format!(
                "{} (value reference {vr}) is a {:?} variable, not {ty:?}",
                v.name, v.var_type
            )));
        }
        Ok((i, v))
    }

    fn check_settable(&self, v: &Variable) -> FmuResult {
        match v.causality {
            Causality::Parameter => self.require(
                &[Mode::Instantiated, Mode::Initialization],
                &format!("setting the fixed parameter {}", v.name),
            ),
            Causality::Input => self.require(
                &[
                    Mode::Instantiated,
                    Mode::Initialization,
                    Mode::Step,
                    Mode::Event,
                    Mode::ContinuousTime,
                ],
                &format!("setting the input {}", v.name),
            ),
            c => Err(FmuError::error(format!(
                "{} cannot be set: its causality is {}",
                v.name,
                c.as_str()
            ))),
        }
    }

    fn check_value(v: &Variable, x: f64) -> FmuResult {
        if !x.is_finite() {
            return Err(FmuError::error(format!("{} = {x} is not finite", v.name)));
        }
        if let Some(min) = v.min {
            if x < min {
                return Err(FmuError::error(format!(
                    "{} = {x} is below its minimum {min}",
                    v.name
                )));
            }
        }
        if let Some(max) = v.max {
            if x > max {
                return Err(FmuError::error(format!(
                    "{} = {x} is above its maximum {max}",
                    v.name
                )));
            }
        }
        Ok(())
    }

    fn store(&mut self, changes: &[(usize, f64)]) -> FmuResult {
        let mut params_changed = false;
        let mut inputs_changed = false;
        for &(i, _) in changes {
            match self.table.variables()[i].causality {
                Causality::Parameter => params_changed = true,
                _ => inputs_changed = true,
            }
        }
        if inputs_changed && self.mode.has_model() {
            // refuse inputs the model cannot take (e.g. no free tendon length), naming the input
            let mut trial = self.inputs.clone();
            for &(i, x) in changes {
                match self.table.variables()[i].role {
                    Role::H(k) => trial.h[k] = x,
                    Role::TauExt(a) => trial.tau_ext[a] = x,
                    _ => {}
                }
            }
            if let Some(m) = &self.model {
                m.check_inputs(&trial)
                    .map_err(|e| FmuError::error(e.to_string()))?;
            }
        }
        let shadowing = self.shadowing();
        for &(i, x) in changes {
            self.values[i] = x;
            match self.table.variables()[i].role {
                // shadow mode: the model follows the rig's measured/tendon, not the inputs
                Role::H(k) if !shadowing => self.inputs.h[k] = x,
                Role::TauExt(a) => self.inputs.tau_ext[a] = x,
                _ => {}
            }
        }
        if params_changed {
            // Initialization mode: rebuild on demand with the new values.
            self.model = None;
            self.core = None;
        }
        Ok(())
    }

    /// Set Real (Float64) variables. All values are checked before any is stored.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> FmuResult {
        same_length(vrs.len(), values.len(), "")?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, &x) in vrs.iter().zip(values) {
            let (i, v) = self.variable(vr, VarType::Real)?;
            self.check_settable(v)?;
            Self::check_value(v, x)?;
            changes.push((i, x));
        }
        self.store(&changes)
    }

    /// Set Boolean variables.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> FmuResult {
        same_length(vrs.len(), values.len(), "")?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, &b) in vrs.iter().zip(values) {
            let (i, v) = self.variable(vr, VarType::Boolean)?;
            self.check_settable(v)?;
            changes.push((i, if b { 1.0 } else { 0.0 }));
        }
        self.store(&changes)
    }

    /// Set String variables (the bridge's parameters). All values are checked before any is
    /// stored.
    pub fn set_string(&mut self, vrs: &[u32], values: &[String]) -> FmuResult {
        same_length(vrs.len(), values.len(), "")?;
        let mut changes = Vec::with_capacity(vrs.len());
        for (&vr, x) in vrs.iter().zip(values) {
            let (i, v) = self.variable(vr, VarType::String)?;
            self.check_settable(v)?;
            if v.role == Role::ZenohMode {
                ZenohMode::parse(x)?;
            }
            changes.push((i, x.clone()));
        }
        for (i, x) in changes {
            self.strings[i] = x;
        }
        Ok(())
    }

    /// Get String variables: pointers valid until the next getString call on this instance.
    pub fn get_string(&mut self, vrs: &[u32]) -> FmuResult<Vec<*const c_char>> {
        self.require_readable()?;
        let mut out = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            let (i, v) = self.variable(vr, VarType::String)?;
            let c = CString::new(self.strings[i].as_str())
                .map_err(|_| FmuError::error(format!("{} contains a NUL character", v.name)))?;
            out.push(c);
        }
        self.string_out = out;
        Ok(self.string_out.iter().map(|c| c.as_ptr()).collect())
    }

    fn require_readable(&self) -> FmuResult {
        self.require(
            &[
                Mode::Initialization,
                Mode::Step,
                Mode::Event,
                Mode::ContinuousTime,
                Mode::Terminated,
            ],
            "getting values",
        )
    }

    /// The state the outputs are computed from: CS: the integrator state; ME: the continuous states
    /// (quaternion normalised).
    fn current_state(&self) -> FmuResult<State> {
        match self.interface {
            Interface::CoSimulation => Ok(self.sim),
            Interface::ModelExchange => {
                let q = Quaternion::new(self.y[0], self.y[1], self.y[2], self.y[3]);
                let norm = q.norm();
                if !(norm.is_finite() && norm > 0.0) {
                    return Err(FmuError::error(
                        "the quaternion states x_q_w..x_q_z have zero or non-finite norm",
                    ));
                }
                Ok(State {
                    q: UnitQuaternion::new_normalize(q),
                    omega: Vec3::new(self.y[4], self.y[5], self.y[6]),
                    time: self.me_time,
                    step_hint: self.sim.step_hint,
                })
            }
        }
    }

    fn state_vector(&self) -> [f64; N_STATES] {
        match self.interface {
            Interface::CoSimulation => pack(&self.sim),
            Interface::ModelExchange => self.y,
        }
    }

    /// Get Real (Float64) variables.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> FmuResult {
        same_length(vrs.len(), out.len(), "room for ")?;
        self.require_readable()?;
        if self.kind() != ModelKind::Plant {
            return self.get_real_core(vrs, out);
        }
        let mut outputs = None;
        let mut derivatives: Option<[f64; N_STATES]> = None;
        let mut stretches: Option<Vec<f64>> = None;
        for (k, &vr) in vrs.iter().enumerate() {
            let (i, v) = self.variable(vr, VarType::Real)?;
            let x = match v.role {
                Role::Time => match self.interface {
                    Interface::CoSimulation => self.sim.time,
                    Interface::ModelExchange => self.me_time,
                },
                Role::StateQ(c) => {
                    self.ensure_model()?;
                    self.state_vector()[c]
                }
                Role::Theta(_)
                | Role::Omega(_)
                | Role::Q(_)
                | Role::Tension(_)
                | Role::ArcLength(_)
                | Role::SingularityMargin => {
                    if outputs.is_none() {
                        self.ensure_model()?;
                        let s = self.current_state()?;
                        let m = self.model.as_ref().expect("ensured");
                        outputs = Some(m.outputs(&s, &self.inputs));
                    }
                    let o = outputs.as_ref().expect("computed");
                    match v.role {
                        Role::Theta(j) => o.theta[j],
                        Role::Omega(a) => match self.interface {
                            // the state itself (exactly what setContinuousStates gave)
                            Interface::ModelExchange => self.y[4 + a],
                            Interface::CoSimulation => o.omega[a],
                        },
                        Role::Q(j) => o.q[j],
                        Role::Tension(n) => o.tensions[n],
                        Role::ArcLength(n) => o.arc_lengths[n],
                        _ => o.singularity_margin,
                    }
                }
                Role::Derivative(j) => {
                    if derivatives.is_none() {
                        derivatives = Some(self.derivatives()?);
                    }
                    derivatives.expect("computed")[j]
                }
                Role::Stretch(n) => {
                    if stretches.is_none() {
                        stretches = Some(self.event_indicators_vec()?);
                    }
                    stretches.as_ref().expect("computed")[n]
                }
                Role::MeasTheta(j) => self.measured.theta[j],
                Role::MeasH(n) => self.measured.h[n],
                Role::MeasAge => self.measured.age,
                _ => self.values[i],
            };
            out[k] = x;
        }
        Ok(())
    }

    /// get_real of the controller and sensor models.
    fn get_real_core(&mut self, vrs: &[u32], out: &mut [f64]) -> FmuResult {
        let mut outputs: Option<Vec<f64>> = None;
        for (k, &vr) in vrs.iter().enumerate() {
            let (i, v) = self.variable(vr, VarType::Real)?;
            out[k] = match (v.causality, Core::output_index(v.role)) {
                (Causality::Independent, _) => self.sim.time,
                (Causality::Output, Some(j)) => {
                    if outputs.is_none() {
                        let (table, time) = (self.table, self.sim.time);
                        let values = std::mem::take(&mut self.values);
                        let r = self
                            .ensure_core()
                            .and_then(|c| c.outputs(table, &values, time));
                        self.values = values;
                        outputs = Some(r?);
                    }
                    outputs.as_ref().expect("computed")[j]
                }
                _ => self.values[i],
            };
        }
        Ok(())
    }

    /// Get Boolean variables.
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> FmuResult {
        same_length(vrs.len(), out.len(), "room for ")?;
        self.require_readable()?;
        for (k, &vr) in vrs.iter().enumerate() {
            let (i, v) = self.variable(vr, VarType::Boolean)?;
            out[k] = match v.role {
                Role::RigAlive => self.measured.alive,
                _ => self.values[i] != 0.0,
            };
        }
        Ok(())
    }

    /// An error for get/set of a type this FMU has no variables of (an empty request is fine).
    pub fn no_variables_of_type(&self, type_name: &str, vrs: &[u32]) -> FmuResult {
        match vrs.first() {
            None => Ok(()),
            Some(vr) => Err(FmuError::error(format!(
                "value reference {vr} is not a {type_name} variable: {} has no {type_name} variables",
                self.kind().identifier()
            ))),
        }
    }

    // ------------------------------------------------------------------ co-simulation

    /// fmi2DoStep / fmi3DoStep: advance by `dt` with the inputs held.
    pub fn do_step(&mut self, current: f64, dt: f64) -> FmuResult {
        self.require_interface(Interface::CoSimulation, "doStep")?;
        self.require(&[Mode::Step], "doStep")?;
        if !current.is_finite() {
            return Err(FmuError::error(format!(
                "currentCommunicationPoint = {current} is not finite"
            )));
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(FmuError::error(format!(
                "communicationStepSize = {dt} is invalid: it must be finite and > 0"
            )));
        }
        let t = self.sim.time;
        if (current - t).abs() > 1e-9 * t.abs().max(1.0) {
            return Err(FmuError::error(format!(
                "currentCommunicationPoint = {current} s does not match the FMU's time {t} s"
            )));
        }
        if let Some(stop) = self.stop_time {
            if current + dt > stop + 1e-9 * stop.abs().max(1.0) {
                return Err(FmuError::error(format!(
                    "a step from {current} s by {dt} s would pass the stopTime {stop} s given at setup"
                )));
            }
        }
        if self.kind() != ModelKind::Plant {
            // take the sample at the step's start if no output read took it
            let (table, values) = (self.table, &self.values);
            let core = self.core.as_mut().expect("Step mode has a core");
            core.sample(table, values, t)?;
            self.sim.time = t + dt;
            return Ok(());
        }
        let model = self.model.as_ref().expect("Step mode has a model");
        if let Some(link) = self.rig.as_mut() {
            let stepped = link.step(model, &mut self.sim, &mut self.inputs, t, dt);
            self.measured = link.measured();
            let notes = link.take_notes();
            for note in notes {
                self.log(Status::Warning, category::WARNING, &note);
            }
            return stepped;
        }
        model.step(&mut self.sim, dt, &self.inputs).map_err(|e| {
            FmuError::error(format!("the step from t = {t} s by {dt} s failed: {e}"))
        })?;
        Ok(())
    }

    /// Last time reached by doStep (for fmi2GetRealStatus).
    pub fn time(&self) -> f64 {
        match self.interface {
            Interface::CoSimulation => self.sim.time,
            Interface::ModelExchange => self.me_time,
        }
    }

    // ------------------------------------------------------------------ model exchange

    fn require_me(&self, what: &str) -> FmuResult {
        self.require_interface(Interface::ModelExchange, what)
    }

    /// fmi2SetTime / fmi3SetTime.
    pub fn set_time(&mut self, t: f64) -> FmuResult {
        self.require_me("setTime")?;
        self.require(&[Mode::Event, Mode::ContinuousTime], "setTime")?;
        if !t.is_finite() {
            return Err(FmuError::error(format!("time = {t} is not finite")));
        }
        self.me_time = t;
        Ok(())
    }

    /// fmi2SetContinuousStates / fmi3SetContinuousStates.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> FmuResult {
        self.require_me("setContinuousStates")?;
        self.require(&[Mode::Event, Mode::ContinuousTime], "setContinuousStates")?;
        if x.len() != N_STATES {
            return Err(FmuError::error(format!(
                "nx = {} but TendonJoint has {N_STATES} continuous states",
                x.len()
            )));
        }
        let names = self.table.state_vrs();
        for (k, &v) in x.iter().enumerate() {
            if !v.is_finite() {
                let name = &self.table.by_vr(names[k]).expect("state vr").name;
                return Err(FmuError::error(format!(
                    "continuous state {name} = {v} is not finite"
                )));
            }
        }
        let norm = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2] + x[3] * x[3]).sqrt();
        if norm == 0.0 {
            return Err(FmuError::error(
                "the quaternion states x_q_w..x_q_z are all zero: no orientation",
            ));
        }
        self.y.copy_from_slice(x);
        Ok(())
    }

    fn me_readable(&mut self, what: &str) -> FmuResult {
        self.require(
            &[
                Mode::Initialization,
                Mode::Event,
                Mode::ContinuousTime,
                Mode::Terminated,
                Mode::Step,
            ],
            what,
        )?;
        self.ensure_model()?;
        Ok(())
    }

    fn derivatives(&mut self) -> FmuResult<[f64; N_STATES]> {
        self.ensure_model()?;
        let y = self.state_vector();
        let m = self.model.as_ref().expect("ensured");
        m.derivatives(&y, &self.inputs)
            .map_err(|e| FmuError::error(e.to_string()))
    }

    /// fmi2GetDerivatives / fmi3GetContinuousStateDerivatives.
    pub fn get_derivatives(&mut self, out: &mut [f64]) -> FmuResult {
        self.require_me("getDerivatives")?;
        self.me_readable("getDerivatives")?;
        if out.len() != N_STATES {
            return Err(FmuError::error(format!(
                "nx = {} but TendonJoint has {N_STATES} continuous states",
                out.len()
            )));
        }
        out.copy_from_slice(&self.derivatives()?);
        Ok(())
    }

    fn event_indicators_vec(&mut self) -> FmuResult<Vec<f64>> {
        self.ensure_model()?;
        let s = self.current_state()?;
        let m = self.model.as_ref().expect("ensured");
        Ok(m.stretches(&s.q, &self.inputs))
    }

    /// fmi2GetEventIndicators / fmi3GetEventIndicators: the stretches s_n.
    pub fn get_event_indicators(&mut self, out: &mut [f64]) -> FmuResult {
        self.require_me("getEventIndicators")?;
        self.me_readable("getEventIndicators")?;
        if out.len() != N_EVENT_INDICATORS {
            return Err(FmuError::error(format!(
                "ni = {} but TendonJoint has {N_EVENT_INDICATORS} event indicators",
                out.len()
            )));
        }
        out.copy_from_slice(&self.event_indicators_vec()?);
        Ok(())
    }

    /// fmi2GetContinuousStates / fmi3GetContinuousStates.
    pub fn get_continuous_states(&mut self, out: &mut [f64]) -> FmuResult {
        self.require_me("getContinuousStates")?;
        self.me_readable("getContinuousStates")?;
        if out.len() != N_STATES {
            return Err(FmuError::error(format!(
                "nx = {} but TendonJoint has {N_STATES} continuous states",
                out.len()
            )));
        }
        out.copy_from_slice(&self.y);
        Ok(())
    }

    /// fmi2GetNominalsOfContinuousStates / fmi3GetNominalsOfContinuousStates.
    pub fn get_nominals(&mut self, out: &mut [f64]) -> FmuResult {
        self.require_me("getNominalsOfContinuousStates")?;
        if out.len() != N_STATES {
            return Err(FmuError::error(format!(
                "nx = {} but TendonJoint has {N_STATES} continuous states",
                out.len()
            )));
        }
        out.fill(1.0);
        Ok(())
    }

    /// fmi2EnterEventMode / fmi3EnterEventMode.
    pub fn enter_event_mode(&mut self) -> FmuResult {
        if !(self.interface == Interface::CoSimulation && self.event_mode_used) {
            self.require_me("enterEventMode")?;
        }
        self.require(
            &[Mode::ContinuousTime, Mode::Event, Mode::Step],
            "enterEventMode",
        )?;
        if self.mode == Mode::Step && self.interface == Interface::ModelExchange {
            return Err(FmuError::error(
                "enterEventMode is not allowed in mode Step",
            ));
        }
        self.set_mode(Mode::Event);
        Ok(())
    }

    /// fmi2NewDiscreteStates / fmi3UpdateDiscreteStates: nothing discrete changes at the events of
    /// this model (a tendon going slack or taut only changes the smoothness of the right-hand side).
    pub fn update_discrete_states(&mut self) -> FmuResult {
        self.require(&[Mode::Event], "newDiscreteStates / updateDiscreteStates")?;
        if self.logs(category::EVENTS) {
            self.log(
                Status::Ok,
                category::EVENTS,
                &format!("event at t = {} s: no discrete state changes", self.time()),
            );
        }
        Ok(())
    }

    /// fmi2EnterContinuousTimeMode / fmi3EnterContinuousTimeMode.
    pub fn enter_continuous_time_mode(&mut self) -> FmuResult {
        self.require_me("enterContinuousTimeMode")?;
        self.require(&[Mode::Event], "enterContinuousTimeMode")?;
        self.set_mode(Mode::ContinuousTime);
        Ok(())
    }

    /// fmi2CompletedIntegratorStep / fmi3CompletedIntegratorStep: never asks for an event.
    pub fn completed_integrator_step(&mut self) -> FmuResult {
        self.require_me("completedIntegratorStep")?;
        self.require(&[Mode::ContinuousTime], "completedIntegratorStep")?;
        Ok(())
    }

    // ------------------------------------------------------------------ FMU state

    /// Everything needed to continue later, in the portable format of [`state_format`].
    pub fn snapshot_bytes(&self) -> FmuResult<Vec<u8>> {
        self.require(
            &[
                Mode::Instantiated,
                Mode::Initialization,
                Mode::Step,
                Mode::Event,
                Mode::ContinuousTime,
                Mode::Terminated,
            ],
            "getFMUstate",
        )?;
        let settable: Vec<f64> = self
            .table
            .variables()
            .iter()
            .enumerate()
            .filter(|(_, v)| matches!(v.causality, Causality::Parameter | Causality::Input))
            .map(|(i, _)| self.values[i])
            .collect();
        let snap = Snapshot {
            version: self.version,
            interface: self.interface,
            mode: self.mode,
            event_mode_used: self.event_mode_used,
            values: settable,
            q: [self.sim.q.w, self.sim.q.i, self.sim.q.j, self.sim.q.k],
            omega: [self.sim.omega.x, self.sim.omega.y, self.sim.omega.z],
            time: self.sim.time,
            step_hint: self.sim.step_hint,
            y: self.y,
            me_time: self.me_time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            tolerance: self.tolerance,
        };
        Ok(state_format::encode(&snap, self.table.token()))
    }

    /// Restore a state written by [`Instance::snapshot_bytes`]; a corrupted, truncated or foreign
    /// buffer is refused and the instance is left untouched.
    pub fn restore_bytes(&mut self, bytes: &[u8]) -> FmuResult {
        let snap = state_format::decode(bytes, self.table.token())
            .map_err(|e| FmuError::error(format!("the FMU state is refused: {e}")))?;
        if snap.version != self.version || snap.interface != self.interface {
            return Err(FmuError::error(format!(
                "the FMU state is refused: it belongs to an FMI {:?} {:?} instance, this is FMI {:?} {:?}",
                snap.version, snap.interface, self.version, self.interface
            )));
        }
        let settable: Vec<usize> = self
            .table
            .variables()
            .iter()
            .enumerate()
            .filter(|(_, v)| matches!(v.causality, Causality::Parameter | Causality::Input))
            .map(|(i, _)| i)
            .collect();
        if snap.values.len() != settable.len() {
            return Err(FmuError::error(format!(
                "the FMU state is refused: it holds {} values, TendonJoint has {}",
                snap.values.len(),
                settable.len()
            )));
        }
        let qn = (snap.q.iter().map(|x| x * x).sum::<f64>()).sqrt();
        if (qn - 1.0).abs() > 1e-9 {
            return Err(FmuError::error(format!(
                "the FMU state is refused: its quaternion has norm {qn}, not 1"
            )));
        }
        // Build on a copy, commit only when everything checks out.
        let mut values = self.values.clone();
        for (&i, &x) in settable.iter().zip(&snap.values) {
            values[i] = x;
        }
        let old_values = std::mem::replace(&mut self.values, values);
        let old_tol = std::mem::replace(&mut self.tolerance, snap.tolerance);
        let model = if snap.mode.has_model() {
            match self.build_model() {
                Ok(m) => Some(m),
                Err(e) => {
                    self.values = old_values;
                    self.tolerance = old_tol;
                    return Err(FmuError::error(format!("the FMU state is refused: {e}")));
                }
            }
        } else {
            None
        };
        self.model = model;
        self.sync_inputs();
        self.sim = State {
            // exactly the saved bits: no renormalisation, for bit-exact continuation
            q: UnitQuaternion::new_unchecked(Quaternion::new(
                snap.q[0], snap.q[1], snap.q[2], snap.q[3],
            )),
            omega: Vec3::new(snap.omega[0], snap.omega[1], snap.omega[2]),
            time: snap.time,
            step_hint: snap.step_hint,
        };
        self.y = snap.y;
        self.me_time = snap.me_time;
        self.start_time = snap.start_time;
        self.stop_time = snap.stop_time;
        self.event_mode_used = snap.event_mode_used;
        self.set_mode(snap.mode);
        if self.logs(category::EVENTS) {
            self.log(
                Status::Ok,
                category::EVENTS,
                &format!(
                    "FMU state restored (t = {} s, mode {:?})",
                    self.time(),
                    self.mode
                ),
            );
        }
        Ok(())
    }
}

/// [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z] of a library state.
pub fn pack(s: &State) -> [f64; N_STATES] {
    [s.q.w, s.q.i, s.q.j, s.q.k, s.omega.x, s.omega.y, s.omega.z]
}

#[cfg(test)]
mod tests {
    use super::*;
    use modeldescription::vr;

    fn cs() -> Instance {
        Instance::new("t", FmiVersion::V2, Interface::CoSimulation, false, None)
    }

    fn initialized() -> Instance {
        let mut i = cs();
        i.setup_experiment(None, 0.0, None).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i
    }

    #[test]
    fn do_step_before_initialization_is_refused() {
        let mut i = cs();
        let e = i.do_step(0.0, 1e-3).unwrap_err();
        assert!(
            e.message.contains("not allowed in mode Instantiated"),
            "{}",
            e.message
        );
    }

    #[test]
    fn nan_input_is_refused_by_name_and_not_stored() {
        let mut i = initialized();
        let e = i.set_real(&[vr::H + 1], &[f64::NAN]).unwrap_err();
        assert!(e.message.contains("h2"), "{}", e.message);
        let mut out = [1.0];
        i.get_real(&[vr::H + 1], &mut out).unwrap();
        assert_eq!(out[0], 0.0);
    }

    #[test]
    fn refused_parameter_fails_at_exit_initialization_naming_it() {
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr::EA], &[0.0]).unwrap();
        let e = i.exit_initialization_mode().unwrap_err();
        assert!(e.message.contains("EA"), "{}", e.message);
        let mut i = cs();
        i.enter_initialization_mode().unwrap();
        i.set_real(&[vr::ORIGIN + 1], &[0.02]).unwrap(); // O1_y off the sphere
        let e = i.exit_initialization_mode().unwrap_err();
        assert!(e.message.contains("O1"), "{}", e.message);
    }

    #[test]
    fn stepping_past_the_stop_time_is_refused() {
        let mut i = cs();
        i.setup_experiment(None, 0.0, Some(0.002)).unwrap();
        i.enter_initialization_mode().unwrap();
        i.exit_initialization_mode().unwrap();
        i.do_step(0.0, 1e-3).unwrap();
        i.do_step(1e-3, 1e-3).unwrap();
        let e = i.do_step(2e-3, 1e-3).unwrap_err();
        assert!(e.message.contains("stopTime"), "{}", e.message);
    }

    #[test]
    fn parameters_are_fixed_after_initialization() {
        let mut i = initialized();
        let e = i.set_real(&[vr::EA], &[5000.0]).unwrap_err();
        assert!(e.message.contains("EA"), "{}", e.message);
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
}
