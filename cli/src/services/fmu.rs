//! A co-simulation FMU (FMI 2.0 or 3.0) in the bridge's shadow mode, loaded through the `fmi`
//! crate's importer. Variables are looked up by name in the FMU's model description, so any FMU with
//! the contract's variables works (theta1..3, meas_theta1..3, meas_age, rig_alive and the String
//! parameters zenoh_mode, zenoh_connect, zenoh_config, rig_id; the Real parameter rig_timeout).

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi2::schema::{Causality, Fmi2ModelDescription, ScalarVariableElement};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::schema::{Causality as Causality3, VariableType};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _};
use fmi::schema::traits::FmiModelDescription as _;
use fmi::traits::FmiImport as _;
use std::ffi::CString;
use std::path::Path;

/// The bridge settings of a shadow run.
#[derive(Debug, Clone)]
pub struct ShadowSettings {
    pub connect: String,
    /// A zenoh JSON5 configuration file, or "" for none.
    pub config: String,
    pub rig_id: String,
    /// rig_timeout (s).
    pub rig_timeout: f64,
    /// zenoh_protocol: native or ros2.
    pub protocol: String,
    /// ros_namespace ("" = /<rig_id>).
    pub ros_namespace: String,
    /// Parameters set before initialization (name and start value; Reals and Booleans), e.g. a
    /// params file's ([`modeldescription::plant::physical_parameters`]); empty: the FMU's own.
    pub parameters: Vec<modeldescription::Variable>,
}

/// A shadow FMU's initial state (`theta1_0` .. `theta3_0`, `omega_x_0` .. `omega_z_0`): the
/// angles theta1..3 (rad) and omega in F (rad/s), as the FMU reads them out ([`Readings`]). A
/// twin that reopens its FMU with refitted parameters starts it where the last instance was.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StartState {
    pub theta: [f64; 3],
    pub omega: [f64; 3],
}

/// The value references and values of `vars`, looked up by name and type with `lookup`:
/// (Real refs, Real values, Boolean refs, Boolean values).
type Settable = (Vec<u32>, Vec<f64>, Vec<u32>, Vec<bool>);

fn settable(
    vars: &[modeldescription::Variable],
    lookup: impl Fn(&str, Kind) -> Result<u32, String>,
) -> Result<Settable, String> {
    let mut out: Settable = Default::default();
    for v in vars {
        match &v.start {
            Some(modeldescription::Start::Real(x)) => {
                out.0.push(lookup(&v.name, Kind::Real)?);
                out.1.push(*x);
            }
            Some(modeldescription::Start::Boolean(b)) => {
                out.2.push(lookup(&v.name, Kind::Boolean)?);
                out.3.push(*b);
            }
            other => {
                return Err(format!(
                    "parameter {:?}: the twin sets Reals and Booleans, not {other:?}",
                    v.name
                ))
            }
        }
    }
    Ok(out)
}

/// What one step reads back.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Readings {
    pub theta: [f64; 3],
    /// The orientation q_w .. q_z (M to F).
    pub q: [f64; 4],
    pub meas_theta: [f64; 3],
    pub meas_age: f64,
    pub rig_alive: bool,
}

/// The instance of either standard, each declared before its import so that it is freed before
/// the import's directory is removed.
enum Instance {
    V2 {
        inst: Box<fmi::fmi2::instance::InstanceCS>,
        _import: Fmi2Import,
    },
    V3 {
        inst: Box<fmi::fmi3::instance::InstanceCS>,
        _import: Fmi3Import,
    },
}

/// An instantiated, initialized FMU in shadow mode.
pub struct ShadowFmu {
    inst: Instance,
    theta: [u32; 3],
    omega: [u32; 3],
    q: [u32; 4],
    meas_theta: [u32; 3],
    meas_age: u32,
    rig_alive: u32,
    terminated: bool,
    /// The FMU time of the next step.
    pub time: f64,
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    Real,
    Boolean,
    String,
}

fn lookup(md: &Fmi2ModelDescription, name: &str, kind: Kind) -> Result<u32, String> {
    let v = md.model_variable_by_name(name).map_err(|_| {
        format!(
            "the FMU {} has no variable {name:?}: the twin needs an FMU with the rig bridge's variables (contracts.md section 5; build it with `cargo xtask dist`)",
            md.model_name
        )
    })?;
    let found = match v.elem {
        ScalarVariableElement::Real(_) => Kind::Real,
        ScalarVariableElement::Boolean(_) => Kind::Boolean,
        ScalarVariableElement::String => Kind::String,
        _ => {
            return Err(format!(
                "variable {name:?} of the FMU has an unexpected type (want {kind:?})"
            ))
        }
    };
    if found != kind {
        return Err(format!(
            "variable {name:?} of the FMU is a {found:?}, the twin needs a {kind:?}"
        ));
    }
    Ok(v.value_reference)
}

fn lookup3(
    md: &fmi::fmi3::schema::Fmi3ModelDescription,
    name: &str,
    kind: Kind,
) -> Result<u32, String> {
    let v = md.model_variables.find_by_name(name).ok_or_else(|| {
        format!(
            "the FMU {} has no variable {name:?}: the twin needs an FMU with the rig bridge's variables (contracts.md section 5; build it with `cargo xtask dist`)",
            md.model_name
        )
    })?;
    let found = match v.data_type() {
        VariableType::FmiFloat64 => Kind::Real,
        VariableType::FmiBoolean => Kind::Boolean,
        VariableType::FmiString => Kind::String,
        other => {
            return Err(format!(
                "variable {name:?} of the FMU is a {other:?}, the twin needs a {kind:?}"
            ))
        }
    };
    if found != kind {
        return Err(format!(
            "variable {name:?} of the FMU is a {found:?}, the twin needs a {kind:?}"
        ));
    }
    if kind == Kind::String && v.causality() != Causality3::Parameter {
        return Err(format!("variable {name:?} of the FMU is not a parameter"));
    }
    Ok(v.value_reference())
}

/// The value references the twin uses, looked up in either standard's model description.
struct Refs {
    theta: [u32; 3],
    omega: [u32; 3],
    /// theta1_0 .. theta3_0, then omega_x_0 .. omega_z_0
    start: [u32; 6],
    q: [u32; 4],
    meas_theta: [u32; 3],
    meas_age: u32,
    rig_timeout: u32,
    rig_alive: u32,
    /// zenoh_mode, zenoh_connect, zenoh_config, rig_id, zenoh_protocol, ros_namespace
    strings: [u32; 6],
}

impl Refs {
    fn find(lookup: impl Fn(&str, Kind) -> Result<u32, String>) -> Result<Refs, String> {
        let real = |n: &str| lookup(n, Kind::Real);
        let string = |n: &str| lookup(n, Kind::String);
        Ok(Refs {
            theta: [real("theta1")?, real("theta2")?, real("theta3")?],
            omega: [real("omega_x")?, real("omega_y")?, real("omega_z")?],
            start: [
                real("theta1_0")?,
                real("theta2_0")?,
                real("theta3_0")?,
                real("omega_x_0")?,
                real("omega_y_0")?,
                real("omega_z_0")?,
            ],
            q: [real("q_w")?, real("q_x")?, real("q_y")?, real("q_z")?],
            meas_theta: [
                real("meas_theta1")?,
                real("meas_theta2")?,
                real("meas_theta3")?,
            ],
            meas_age: real("meas_age")?,
            rig_timeout: real("rig_timeout")?,
            rig_alive: lookup("rig_alive", Kind::Boolean)?,
            strings: [
                string("zenoh_mode")?,
                string("zenoh_connect")?,
                string("zenoh_config")?,
                string("rig_id")?,
                string("zenoh_protocol")?,
                string("ros_namespace")?,
            ],
        })
    }
}

/// What setting a [`StartState`] is called in an error.
const START_SET: &str = "setting the start state theta1_0..theta3_0, omega_x_0..omega_z_0";

impl PreparedFmu {
    /// Sets the state the instance starts from (`None`: the FMU's own start values) and
    /// initializes it at time 0, which opens its zenoh session (about 5 ms on loopback): from
    /// then on it follows the rig's stream from the first measured/tendon sample it receives.
    pub fn start(self, start: Option<StartState>) -> Result<ShadowFmu, String> {
        let PreparedFmu {
            mut inst,
            refs,
            exit,
        } = self;
        let values = start.map(|st| {
            let ([t1, t2, t3], [w1, w2, w3]) = (st.theta, st.omega);
            [t1, t2, t3, w1, w2, w3]
        });
        match &mut inst {
            Instance::V2 { inst, .. } => {
                if let Some(v) = values {
                    inst.set_real(&refs.start, &v)
                        .map_err(|e| fmi_err(START_SET, e))?;
                }
                inst.enter_initialization_mode()
                    .map_err(|e| fmi_err("fmi2EnterInitializationMode", e))?;
                inst.exit_initialization_mode()
                    .map_err(|e| fmi_err(&format!("fmi2{exit}"), e))?;
            }
            Instance::V3 { inst, .. } => {
                if let Some(v) = values {
                    inst.set_float64(&refs.start, &v)
                        .map_err(|e| fmi_err(START_SET, e))?;
                }
                inst.enter_initialization_mode(None, 0.0, None)
                    .map_err(|e| fmi_err("fmi3EnterInitializationMode", e))?;
                inst.exit_initialization_mode()
                    .map_err(|e| fmi_err(&format!("fmi3{exit}"), e))?;
            }
        }
        Ok(ShadowFmu {
            inst,
            theta: refs.theta,
            omega: refs.omega,
            q: refs.q,
            meas_theta: refs.meas_theta,
            meas_age: refs.meas_age,
            rig_alive: refs.rig_alive,
            terminated: false,
            time: 0.0,
        })
    }
}

fn fmi_err(what: &str, e: impl std::fmt::Display) -> String {
    format!("{what} failed: {e} (the FMU's message, if it logged one, is on stderr above)")
}

/// The FMU's logger calls: the `fmi` importer hands them to the `log` facade (target: the
/// instance name, module path `logger`). Warnings and errors go to stderr, so that a failed
/// call says why; the rest (and other crates' `log` records) are dropped.
struct FmuLog;

impl log::Log for FmuLog {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= log::Level::Warn
    }
    fn log(&self, r: &log::Record) {
        if self.enabled(r.metadata()) && r.module_path() == Some("logger") {
            eprintln!("FMU {} ({}): {}", r.target(), r.level(), r.args());
        }
    }
    fn flush(&self) {}
}

/// Installs [`FmuLog`] once per process (a second call, or another logger already set, keeps
/// the one there).
fn install_fmu_log() {
    static LOG: FmuLog = FmuLog;
    if log::set_logger(&LOG).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
}

/// An FMU loaded, instantiated and given its parameters, not yet initialized
/// ([`ShadowFmu::prepare`]): what takes long in opening one (unpacking and loading it, about
/// 70 ms), so that a twin can do it while the instance it replaces still runs.
pub struct PreparedFmu {
    inst: Instance,
    refs: Refs,
    /// What ExitInitializationMode is called in an error.
    exit: String,
}

impl ShadowFmu {
    /// Load the FMU at `path` (FMI 2.0 or 3.0, co-simulation), set the bridge parameters,
    /// initialize (which opens its zenoh session) at time 0, at rest (the FMU's start values).
    pub fn open(path: &Path, s: &ShadowSettings) -> Result<ShadowFmu, String> {
        Self::prepare(path, s)?.start(None)
    }

    /// [`ShadowFmu::open`] up to its initialization: load, instantiate, set the bridge
    /// parameters and `s.parameters`.
    pub fn prepare(path: &Path, s: &ShadowSettings) -> Result<PreparedFmu, String> {
        install_fmu_log();
        let shown = path.display();
        let min = fmi::import::peek_descr_path(path)
            .map_err(|e| format!("--fmu {shown}: not a readable FMU: {e}"))?;
        let version = min.version_string().to_string();
        let values = [
            ("zenoh_mode", "shadow".to_string()),
            ("zenoh_connect", s.connect.clone()),
            ("zenoh_config", s.config.clone()),
            ("rig_id", s.rig_id.clone()),
            ("zenoh_protocol", s.protocol.clone()),
            ("ros_namespace", s.ros_namespace.clone()),
        ];
        let mut svals = Vec::new();
        for (name, value) in &values {
            svals.push(
                CString::new(value.as_str())
                    .map_err(|_| format!("{name} = {value:?} contains a NUL byte"))?,
            );
        }
        let strings_set =
            "setting zenoh_mode, zenoh_connect, zenoh_config, rig_id, zenoh_protocol, ros_namespace";
        let timeout_set = format!("setting rig_timeout = {}", s.rig_timeout);
        let params_set = "setting the parameters of --params";
        let exit = format!(
            "ExitInitializationMode (the FMU opens its zenoh session to {:?} here, within rig_timeout = {} s)",
            s.connect, s.rig_timeout
        );
        let (inst, refs) = if version.starts_with("2.") {
            let import: Fmi2Import = fmi::import::from_path(path)
                .map_err(|e| format!("--fmu {shown}: the fmi importer refused it: {e}"))?;
            let md = import.model_description();
            if md.co_simulation.is_none() {
                return Err(format!(
                    "--fmu {shown}: the FMU has no co-simulation interface"
                ));
            }
            let refs = Refs::find(|n, k| {
                let vr = lookup(md, n, k)?;
                if k == Kind::String
                    && md.model_variable_by_name(n).expect("looked up").causality
                        != Causality::Parameter
                {
                    return Err(format!("variable {n:?} of the FMU is not a parameter"));
                }
                Ok(vr)
            })?;
            let (rvr, rval, bvr, bval) = settable(&s.parameters, |n, k| lookup(md, n, k))?;
            let mut inst = import
                .instantiate_cs("twin", false, true)
                .map_err(|e| format!("--fmu {shown}: instantiation failed: {e}"))?;
            inst.setup_experiment(None, 0.0, None)
                .map_err(|e| fmi_err("fmi2SetupExperiment", e))?;
            inst.set_string(&refs.strings, &svals)
                .map_err(|e| fmi_err(&format!("{strings_set} (fmi2SetString)"), e))?;
            inst.set_real(&[refs.rig_timeout], &[s.rig_timeout])
                .map_err(|e| fmi_err(&timeout_set, e))?;
            inst.set_real(&rvr, &rval)
                .map_err(|e| fmi_err(params_set, e))?;
            let bval: Vec<i32> = bval.iter().map(|&b| b as i32).collect();
            inst.set_boolean(&bvr, &bval)
                .map_err(|e| fmi_err(params_set, e))?;
            (
                Instance::V2 {
                    inst: Box::new(inst),
                    _import: import,
                },
                refs,
            )
        } else if version.starts_with("3.") {
            let import: Fmi3Import = fmi::import::from_path(path)
                .map_err(|e| format!("--fmu {shown}: the fmi importer refused it: {e}"))?;
            let md = import.model_description();
            if md.co_simulation.is_none() {
                return Err(format!(
                    "--fmu {shown}: the FMU has no co-simulation interface"
                ));
            }
            let refs = Refs::find(|n, k| lookup3(md, n, k))?;
            let (rvr, rval, bvr, bval) = settable(&s.parameters, |n, k| lookup3(md, n, k))?;
            let mut inst = import
                .instantiate_cs("twin", false, true, false, false, &[])
                .map_err(|e| format!("--fmu {shown}: instantiation failed: {e}"))?;
            inst.set_string(&refs.strings, &svals)
                .map_err(|e| fmi_err(&format!("{strings_set} (fmi3SetString)"), e))?;
            inst.set_float64(&[refs.rig_timeout], &[s.rig_timeout])
                .map_err(|e| fmi_err(&timeout_set, e))?;
            inst.set_float64(&rvr, &rval)
                .map_err(|e| fmi_err(params_set, e))?;
            inst.set_boolean(&bvr, &bval)
                .map_err(|e| fmi_err(params_set, e))?;
            (
                Instance::V3 {
                    inst: Box::new(inst),
                    _import: import,
                },
                refs,
            )
        } else {
            return Err(format!(
                "--fmu {shown}: FMI {version} is not supported by the twin (FMI 2.0 and 3.0 are)"
            ));
        };
        Ok(PreparedFmu { inst, refs, exit })
    }

    /// One doStep of `dt` from the current time.
    pub fn step(&mut self, dt: f64) -> Result<(), String> {
        let t = self.time;
        match &mut self.inst {
            Instance::V2 { inst, .. } => inst
                .do_step(t, dt, true)
                .map(|_| ())
                .map_err(|e| fmi_err(&format!("fmi2DoStep at t = {t} s"), e))?,
            Instance::V3 { inst, .. } => {
                let (mut event, mut terminate, mut early, mut last) = (false, false, false, t);
                inst.do_step(
                    t,
                    dt,
                    true,
                    &mut event,
                    &mut terminate,
                    &mut early,
                    &mut last,
                )
                .map_err(|e| fmi_err(&format!("fmi3DoStep at t = {t} s"), e))?;
                if terminate || early {
                    return Err(format!(
                        "fmi3DoStep at t = {t} s returned early (terminateSimulation = {terminate}, earlyReturn = {early}, lastSuccessfulTime = {last} s)"
                    ));
                }
            }
        }
        self.time += dt;
        Ok(())
    }

    /// theta1..3 and omega_x..z after the last step: where an instance that replaces this one
    /// starts ([`PreparedFmu::start`]). Read only then, not with every step's [`Self::read`].
    pub fn start_state(&mut self) -> Result<StartState, String> {
        let mut st = StartState::default();
        let read = match &mut self.inst {
            Instance::V2 { inst, .. } => inst
                .get_real(&self.theta, &mut st.theta)
                .and_then(|_| inst.get_real(&self.omega, &mut st.omega))
                .map(|_| ())
                .map_err(|e| e.to_string()),
            Instance::V3 { inst, .. } => inst
                .get_float64(&self.theta, &mut st.theta)
                .and_then(|_| inst.get_float64(&self.omega, &mut st.omega))
                .map(|_| ())
                .map_err(|e| e.to_string()),
        };
        read.map_err(|e| fmi_err("reading theta1..3 and omega_x..omega_z", e))?;
        Ok(st)
    }

    /// theta1..3, q, meas_theta1..3, meas_age and rig_alive after the last step.
    pub fn read(&mut self) -> Result<Readings, String> {
        let mut th = [0.0; 3];
        let mut q = [0.0; 4];
        let mut mt = [0.0; 3];
        let mut age = [0.0];
        let alive = match &mut self.inst {
            Instance::V2 { inst, .. } => {
                let mut alive = [0];
                inst.get_real(&self.theta, &mut th)
                    .map_err(|e| fmi_err("reading theta1..3", e))?;
                inst.get_real(&self.q, &mut q)
                    .map_err(|e| fmi_err("reading q_w..q_z", e))?;
                inst.get_real(&self.meas_theta, &mut mt)
                    .map_err(|e| fmi_err("reading meas_theta1..3", e))?;
                inst.get_real(&[self.meas_age], &mut age)
                    .map_err(|e| fmi_err("reading meas_age", e))?;
                inst.get_boolean(&[self.rig_alive], &mut alive)
                    .map_err(|e| fmi_err("reading rig_alive", e))?;
                alive[0] != 0
            }
            Instance::V3 { inst, .. } => {
                let mut alive = [false];
                inst.get_float64(&self.theta, &mut th)
                    .map_err(|e| fmi_err("reading theta1..3", e))?;
                inst.get_float64(&self.q, &mut q)
                    .map_err(|e| fmi_err("reading q_w..q_z", e))?;
                inst.get_float64(&self.meas_theta, &mut mt)
                    .map_err(|e| fmi_err("reading meas_theta1..3", e))?;
                inst.get_float64(&[self.meas_age], &mut age)
                    .map_err(|e| fmi_err("reading meas_age", e))?;
                inst.get_boolean(&[self.rig_alive], &mut alive)
                    .map_err(|e| fmi_err("reading rig_alive", e))?;
                alive[0]
            }
        };
        Ok(Readings {
            theta: th,
            q,
            meas_theta: mt,
            meas_age: age[0],
            rig_alive: alive,
        })
    }

    /// Terminate (closes the FMU's zenoh session).
    pub fn terminate(&mut self) -> Result<(), String> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        match &mut self.inst {
            Instance::V2 { inst, .. } => inst
                .terminate()
                .map(|_| ())
                .map_err(|e| fmi_err("fmi2Terminate", e)),
            Instance::V3 { inst, .. } => inst
                .terminate()
                .map(|_| ())
                .map_err(|e| fmi_err("fmi3Terminate", e)),
        }
    }
}

impl Drop for ShadowFmu {
    fn drop(&mut self) {
        let _ = self.terminate();
    }
}
