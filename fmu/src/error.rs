//! Why a call failed: every error of the crate, each naming what it is about (the function's
//! argument, the variable, the parameter). The FFI layer logs the message through the importer's
//! logger and returns the error's status.

use crate::status::{FmiVersion, Interface, Mode, Status};
use modeldescription::VarType;
use tendon_joint::control::ControlError;
use tendon_joint::{Inputs, LayoutError, ModelError, State, StepError};

/// Result of the crate's calls.
pub type FmuResult<T = ()> = Result<T, FmuError>;

/// What the library refused.
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    #[error(transparent)]
    Layout(#[from] LayoutError),
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// Where a step of the model failed: the state it started from and the inputs it held, printed
/// to the last bit (Rust's shortest round-trip form), so that the failure can be repeated offline
/// with the library's `Model::step` (the exponential method's linearisation, which its steps also
/// reuse, is in the FMU state, `fmi2GetFMUstate`). Found the 2026-12-24 soak's failure.
#[derive(Debug)]
pub struct StepSite {
    q: [f64; 4],
    omega: [f64; 3],
    step_hint: f64,
    h: Vec<f64>,
    tau_ext: [f64; 3],
}

impl StepSite {
    /// The site of a step from `sim` with `inputs` (the library leaves the state of a failed step
    /// as it was).
    pub fn new(sim: &State, inputs: &Inputs) -> Box<StepSite> {
        let (q, w, t) = (&sim.q, &sim.omega, &inputs.tau_ext);
        Box::new(StepSite {
            q: [q.w, q.i, q.j, q.k],
            omega: [w.x, w.y, w.z],
            step_hint: sim.step_hint,
            h: inputs.h.clone(),
            tau_ext: [t.x, t.y, t.z],
        })
    }
}

impl FmuError {
    /// What a failed [`Model::step`](tendon_joint::Model::step) of `dt` from FMU time `t`
    /// becomes, with the state `sim` and `inputs` it started from (for `map_err`, after the step:
    /// the library leaves a failed step's state as it was).
    pub fn step_failed<'a>(
        t: f64,
        dt: f64,
        sim: &'a State,
        inputs: &'a Inputs,
    ) -> impl FnOnce(StepError) -> FmuError + 'a {
        move |source| FmuError::StepFailed {
            t,
            dt,
            source,
            site: StepSite::new(sim, inputs),
        }
    }
}

impl std::fmt::Display for StepSite {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "q = {:?}, omega = {:?} rad/s, step hint {:?} s, with h = {:?} m and tau_ext = {:?} N.m",
            self.q, self.omega, self.step_hint, self.h, self.tau_ext
        )
    }
}

/// A call that failed, and why.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    // ---- the state machine
    #[error(
        "{call} is not allowed in mode {mode:?} (allowed in: {})",
        mode_list(allowed)
    )]
    NotAllowed {
        call: String,
        mode: Mode,
        allowed: &'static [Mode],
    },
    #[error("{call} needs an instance of {needs:?}, but this one was instantiated for {actual:?}")]
    WrongInterface {
        call: &'static str,
        needs: Interface,
        actual: Interface,
    },
    #[error("this instance was created through FMI {0:?}")]
    WrongVersion(FmiVersion),
    #[error("{model} does not support FMU state (canGetAndSetFMUstate = false)")]
    NoFmuState { model: &'static str },
    /// A function of a capability the FMU does not declare; the message says which.
    #[error("{0}")]
    Unsupported(&'static str),
    #[error("nothing to cancel: fmi2DoStep never returns fmi2Pending")]
    NothingToCancel,
    #[error("status kind {0} is not provided: fmi2DoStep never returns fmi2Pending")]
    NoStatus(u32),
    #[error("status kind {0} is not a Real status (only fmi2LastSuccessfulTime is)")]
    NotARealStatus(u32),
    #[error("status kind {0} is not an Integer status")]
    NotAnIntegerStatus(u32),
    #[error("status kind {0} is not a Boolean status (only fmi2Terminated is)")]
    NotABooleanStatus(u32),

    // ---- instantiation
    #[error("{what} {token} does not match this binary's guid/token of any model ({known}) (modelDescription.xml from another build?)")]
    UnknownToken {
        what: &'static str,
        token: String,
        known: String,
    },
    #[error("{model} is a co-simulation FMU only: it has no model-exchange interface")]
    NoModelExchange { model: &'static str },
    #[error("fmuType = {0} is neither fmi2ModelExchange nor fmi2CoSimulation")]
    UnknownFmuType(u32),

    // ---- the arguments of a call
    #[error("{0} is a null pointer")]
    NullPointer(String),
    #[error("{what} is a null pointer (n = {n})")]
    NullArray { what: String, n: usize },
    #[error("{vrs} value references but {}{values} values", if *.room { "room for " } else { "" })]
    LengthMismatch {
        vrs: usize,
        values: usize,
        /// The values are written (get), not read (set).
        room: bool,
    },
    #[error("nValues = {n_values} but the {n_vr} value references are all scalars and need {n_vr} values")]
    NValues { n_values: usize, n_vr: usize },
    #[error("nx = {n} but {model} has {expected} continuous states")]
    StateCount {
        n: usize,
        model: &'static str,
        expected: usize,
    },
    #[error("ni = {n} but {model} has {expected} event indicators")]
    IndicatorCount {
        n: usize,
        model: &'static str,
        expected: usize,
    },
    #[error("unknown log category \"{0}\" (known: logStatusError, logStatusWarning, logEvents, logCalls)")]
    UnknownCategory(String),
    /// `name = value is not finite`; `name` says what it is (`startTime`, `h2`, `continuous state
    /// x_q_w`, ...).
    #[error("{name} = {value} is not finite")]
    NotFinite { name: String, value: f64 },
    #[error("tolerance = {0} is invalid: it must be finite and > 0")]
    BadTolerance(f64),
    #[error("stopTime = {stop} is invalid: it must be finite and >= startTime = {start}")]
    BadStopTime { stop: f64, start: f64 },
    #[error("communicationStepSize = {0} is invalid: it must be finite and > 0")]
    BadStepSize(f64),
    #[error("currentCommunicationPoint = {current} s does not match the FMU's time {time} s")]
    TimeMismatch { current: f64, time: f64 },
    #[error("a step from {current} s by {dt} s would pass the stopTime {stop} s given at setup")]
    PastStopTime { current: f64, dt: f64, stop: f64 },

    // ---- variables
    #[error("value reference {vr} is not a variable of {model}")]
    UnknownVariable { vr: u32, model: &'static str },
    #[error("{name} (value reference {vr}) is a {is:?} variable, not {not:?}")]
    WrongType {
        name: String,
        vr: u32,
        is: VarType,
        not: VarType,
    },
    #[error(
        "value reference {vr} is not a {type_name} variable: {model} has no {type_name} variables"
    )]
    NoVariablesOfType {
        vr: u32,
        type_name: &'static str,
        model: &'static str,
    },
    #[error("{name} cannot be set: its causality is {causality}")]
    NotSettable {
        name: String,
        causality: &'static str,
    },
    #[error("{name} = {value} is below its minimum {min}")]
    BelowMinimum { name: String, value: f64, min: f64 },
    #[error("{name} = {value} is above its maximum {max}")]
    AboveMaximum { name: String, value: f64, max: f64 },
    #[error("{0} contains a NUL character")]
    ContainsNul(String),

    // ---- the model's parameters and inputs
    #[error("parameter {name} is refused: {source}")]
    ParameterRefused {
        name: String,
        #[source]
        source: Refusal,
    },
    #[error("the parameters are refused: {0}")]
    ParametersRefused(#[source] ControlError),
    #[error("parameter seed = {0} is refused: it must be an integer in 0 ..= 2^53")]
    BadSeed(f64),
    #[error("the nominal joint is refused: {0}")]
    NominalJoint(#[source] ModelError),
    #[error("the inputs are refused: {0}")]
    InputsRefused(#[source] StepError),
    /// An input or state the model cannot take, as the library words it (it names the variable).
    #[error(transparent)]
    Model(#[from] StepError),
    #[error("at t = {time} s: input {name} is refused: {source}")]
    InputRefusedAt {
        time: f64,
        name: String,
        #[source]
        source: ControlError,
    },
    #[error("at t = {time} s: the inputs are refused: {0}", time = .1)]
    InputsRefusedAt(#[source] ControlError, f64),
    #[error("at t = {time} s: the inputs q_w, q_x, q_y, q_z = {q:?} are refused: zero or non-finite norm")]
    QuaternionRefused { time: f64, q: [f64; 4] },
    #[error("the quaternion states x_q_w..x_q_z are all zero, or their norm is too small or too large to normalise: no orientation")]
    ZeroQuaternionStates,
    #[error("the quaternion states x_q_w..x_q_z have a zero or non-finite norm, or one too small or too large to normalise")]
    BadQuaternionStates,
    #[error("the step from t = {t} s by {dt} s failed: {source} (it started from {site})")]
    StepFailed {
        t: f64,
        dt: f64,
        #[source]
        source: StepError,
        site: Box<StepSite>,
    },

    // ---- the rig bridge
    #[error("zenoh_mode = {0:?} needs co-simulation: the rig bridge runs at doStep, so model exchange takes zenoh_mode = off only")]
    BridgeNeedsCoSimulation(String),
    /// Dry friction in model exchange (the FMU has no stick/slip events there).
    #[error("mu_s = {mu_s}, mu_k = {mu_k}: dry friction needs co-simulation. Sticking and slipping are events that the model-exchange interface does not declare, and an importer's ODE solver chatters at the joint's first stop (CVODE in fmpy gave up 10 ms into a run); model exchange takes mu_s = mu_k = 0 only")]
    FrictionNeedsCoSimulation { mu_s: f64, mu_k: f64 },
    #[error(transparent)]
    Bridge(#[from] BridgeError),

    // ---- FMU state
    #[error("FMUstate is null or not an FMU state of this FMU")]
    NotAState,
    #[error("*FMUstate is neither null nor an FMU state of this FMU")]
    ForeignStateOut,
    #[error("*FMUstate is not an FMU state of this FMU")]
    ForeignStateFreed,
    #[error("*FMUstate was handed out by another instance: only that instance writes into it or frees it (its freeInstance frees it otherwise)")]
    StateOfAnotherInstance,
    #[error("size = {size} bytes is too small: the serialized state has {needed} bytes")]
    BufferTooSmall { size: usize, needed: usize },
    #[error("the FMU state is refused: {0}")]
    StateRefused(#[source] StateError),
    #[error("the serialized FMU state is refused: {0}")]
    SerializedStateRefused(#[source] StateError),
    #[error("eventModeUsed = true, but this FMU declares hasEventMode = false (co-simulation without Event Mode): instantiate it with eventModeUsed = false")]
    EventModeNotDeclared,
    #[error("the FMU state is in mode {mode:?} with zenoh_mode = {zenoh_mode}, but this instance has no open Zenoh bridge (it is terminated, or not initialised): restore it into an instance initialised with the same bridge, or set zenoh_mode = off")]
    StateNeedsBridge { mode: Mode, zenoh_mode: String },
    #[error("the FMU state's bridge ({saved}) is not this instance's open bridge ({open}): restore it into an instance initialised with the state's bridge")]
    StateBridgeDiffers { saved: String, open: String },
}

impl FmuError {
    /// The status the call returns.
    pub fn status(&self) -> Status {
        Status::Error
    }

    /// `name = value is not finite`.
    pub fn not_finite(name: impl Into<String>, value: f64) -> FmuError {
        FmuError::NotFinite {
            name: name.into(),
            value,
        }
    }

    /// `what is a null pointer`.
    pub fn null(what: impl Into<String>) -> FmuError {
        FmuError::NullPointer(what.into())
    }
}

fn mode_list(modes: &[Mode]) -> String {
    modes
        .iter()
        .map(|m| format!("{m:?}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Why a buffer is not an FMU state of this instance.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("{len} bytes is too short for a TendonJoint FMU state (at least {min})")]
    TooShort { len: usize, min: usize },
    #[error("not a TendonJoint FMU state (wrong magic)")]
    Magic,
    #[error(
        "format version {found} is not supported (this FMU reads versions {oldest} to {reads})"
    )]
    FormatVersion { found: u32, oldest: u32, reads: u32 },
    #[error("length mismatch: the header announces a {announced}-byte payload, the buffer has {len} bytes")]
    Length { announced: u64, len: usize },
    #[error("checksum mismatch: the buffer is corrupted")]
    Checksum,
    #[error("truncated payload (need {need} bytes at offset {at})")]
    Truncated { need: usize, at: usize },
    #[error("the state was written by a different TendonJoint model (token mismatch)")]
    Token,
    #[error("unknown FMI version tag {0}")]
    VersionTag(u8),
    #[error("unknown interface tag {0}")]
    InterfaceTag(u8),
    #[error("unknown mode tag {0}")]
    ModeTag(u8),
    #[error("unknown flags {0:#x}")]
    Flags(u8),
    #[error("{0} values is implausible")]
    Implausible(usize),
    #[error("{what} = {value} is not finite")]
    NotFinite { what: &'static str, value: f64 },
    #[error("{0} unexpected bytes after the payload")]
    Trailing(usize),
    #[error("its String parameter {index} is not UTF-8")]
    NotUtf8 { index: usize },
    #[error("it holds {saved} String parameters, TendonJoint has {expected}")]
    Strings { saved: usize, expected: usize },
    /// A slot whose flag says it is unused holds something: the buffer is not one this FMU wrote
    /// (it would write 0), and accepting it would let two buffers mean the same state.
    #[error(
        "the {what} slot holds {value:e} but its flag says there is none (an unused slot is 0)"
    )]
    UnusedSlot { what: &'static str, value: f64 },
    #[error("it belongs to an FMI {saved_version:?} {saved_interface:?} instance, this is FMI {version:?} {interface:?}")]
    Instance {
        saved_version: FmiVersion,
        saved_interface: Interface,
        version: FmiVersion,
        interface: Interface,
    },
    #[error("it was saved by an instance with eventModeUsed = {saved}, this one has eventModeUsed = {this}")]
    EventModeUsed { saved: bool, this: bool },
    #[error("it holds {saved} values, TendonJoint has {expected}")]
    Values { saved: usize, expected: usize },
    #[error("its quaternion has norm {0}, not 1")]
    QuaternionNorm(f64),
    /// The linearisation's flag is neither 1 (with a step size >= 0) nor 0 with zeros after it.
    #[error("its linearisation flag is {0}: it must be 1 with a step size >= 0, or 0 with 50 zeros after it")]
    Linearisation(f64),
    /// The parameters it holds build no model.
    #[error(transparent)]
    Model(Box<FmuError>),
}

/// Why the rig bridge failed.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("zenoh_mode = {0:?} is refused: it must be off, drive or shadow")]
    Mode(String),
    #[error("rig_timeout = {0} is refused: it must be finite and > 0")]
    Timeout(f64),
    #[error("zenoh_protocol = {0:?} is refused: it must be native or ros2")]
    Protocol(String),
    /// The ROS 2 names are refused (ros_namespace, or ROS_DOMAIN_ID of the environment).
    #[error("{0}")]
    Ros2Names(String),
    #[error(
        "zenoh_connect is empty and no zenoh_config is given: the bridge has nowhere to connect"
    )]
    NowhereToConnect,
    #[error("zenoh_mode is not off, but this FMU was built without the zenoh feature")]
    NotBuilt,
    /// The rig id makes no valid key (the message names it).
    #[cfg(feature = "zenoh")]
    #[error(transparent)]
    RigId(#[from] tendon_joint_bridge::RigIdError),
    #[cfg(feature = "zenoh")]
    #[error(transparent)]
    Zenoh(#[from] tendon_joint_bridge::BridgeError),
    #[error(
        "the shadow step from t = {from} s to {to} s failed: {source} (it started from {site})"
    )]
    ShadowStep {
        from: f64,
        to: f64,
        #[source]
        source: StepError,
        site: Box<StepSite>,
    },
}
