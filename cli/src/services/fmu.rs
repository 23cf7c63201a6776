//! An FMI 2.0 co-simulation FMU in the bridge's shadow mode, loaded through the `fmi` crate's
//! importer. Variables are looked up by name in the FMU's model description, so any FMU with the
//! contract's variables works (theta1..3, meas_theta1..3, meas_age, rig_alive and the String
//! parameters zenoh_mode, zenoh_connect, zenoh_config, rig_id; the Real parameter rig_timeout).

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _, InstanceCS};
use fmi::fmi2::schema::{Causality, Fmi2ModelDescription, ScalarVariableElement};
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
}

/// What one step reads back.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Readings {
    pub theta: [f64; 3],
    pub meas_theta: [f64; 3],
    pub meas_age: f64,
    pub rig_alive: bool,
}

/// An instantiated, initialized FMU in shadow mode.
pub struct ShadowFmu {
    // the instance is declared first: dropped (fmi2FreeInstance) before the import's directory
    inst: InstanceCS,
    _import: Fmi2Import,
    theta: [u32; 3],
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

fn fmi_err(what: &str, e: impl std::fmt::Display) -> String {
    format!("{what} failed: {e} (the FMU's own message goes to its logger)")
}

impl ShadowFmu {
    /// Load the FMU at `path` (FMI 2.0, co-simulation), set the bridge parameters, initialize
    /// (which opens its zenoh session) at time 0.
    pub fn open(path: &Path, s: &ShadowSettings) -> Result<ShadowFmu, String> {
        let shown = path.display();
        let min = fmi::import::peek_descr_path(path)
            .map_err(|e| format!("--fmu {shown}: not a readable FMU: {e}"))?;
        let version = min.version_string().to_string();
        if !version.starts_with("2.") {
            return Err(format!(
                "--fmu {shown}: FMI {version} is not supported by the twin (the fmi 0.8 importer rejects the FMI 3.0 Float64 unit attributes); use the FMI 2.0 FMU, e.g. dist/2.0/TendonJoint.fmu"
            ));
        }
        let import: Fmi2Import = fmi::import::from_path(path)
            .map_err(|e| format!("--fmu {shown}: the fmi importer refused it: {e}"))?;
        let md = import.model_description();
        if md.co_simulation.is_none() {
            return Err(format!(
                "--fmu {shown}: the FMU has no co-simulation interface"
            ));
        }
        let real = |n: &str| lookup(md, n, Kind::Real);
        let theta = [real("theta1")?, real("theta2")?, real("theta3")?];
        let meas_theta = [
            real("meas_theta1")?,
            real("meas_theta2")?,
            real("meas_theta3")?,
        ];
        let meas_age = real("meas_age")?;
        let rig_timeout = real("rig_timeout")?;
        let rig_alive = lookup(md, "rig_alive", Kind::Boolean)?;
        let strings = [
            ("zenoh_mode", "shadow".to_string()),
            ("zenoh_connect", s.connect.clone()),
            ("zenoh_config", s.config.clone()),
            ("rig_id", s.rig_id.clone()),
        ];
        let mut svrs = Vec::new();
        let mut svals = Vec::new();
        for (name, value) in &strings {
            let vr = lookup(md, name, Kind::String)?;
            let v = md.model_variable_by_name(name).expect("looked up");
            if v.causality != Causality::Parameter {
                return Err(format!("variable {name:?} of the FMU is not a parameter"));
            }
            svrs.push(vr);
            svals.push(
                CString::new(value.as_str())
                    .map_err(|_| format!("{name} = {value:?} contains a NUL byte"))?,
            );
        }
        let mut inst = import
            .instantiate_cs("twin", false, true)
            .map_err(|e| format!("--fmu {shown}: instantiation failed: {e}"))?;
        inst.setup_experiment(None, 0.0, None)
            .map_err(|e| fmi_err("fmi2SetupExperiment", e))?;
        inst.set_string(&svrs, &svals).map_err(|e| {
            fmi_err(
                "setting zenoh_mode, zenoh_connect, zenoh_config, rig_id (fmi2SetString)",
                e,
            )
        })?;
        inst.set_real(&[rig_timeout], &[s.rig_timeout])
            .map_err(|e| fmi_err(&format!("setting rig_timeout = {}", s.rig_timeout), e))?;
        inst.enter_initialization_mode()
            .map_err(|e| fmi_err("fmi2EnterInitializationMode", e))?;
        inst.exit_initialization_mode().map_err(|e| {
            fmi_err(
                &format!(
                    "fmi2ExitInitializationMode (the FMU opens its zenoh session to {:?} here, within rig_timeout = {} s)",
                    s.connect, s.rig_timeout
                ),
                e,
            )
        })?;
        Ok(ShadowFmu {
            inst,
            _import: import,
            theta,
            meas_theta,
            meas_age,
            rig_alive,
            terminated: false,
            time: 0.0,
        })
    }

    /// One doStep of `dt` from the current time.
    pub fn step(&mut self, dt: f64) -> Result<(), String> {
        self.inst
            .do_step(self.time, dt, true)
            .map_err(|e| fmi_err(&format!("fmi2DoStep at t = {} s", self.time), e))?;
        self.time += dt;
        Ok(())
    }

    /// theta1..3, meas_theta1..3, meas_age and rig_alive after the last step.
    pub fn read(&mut self) -> Result<Readings, String> {
        let mut th = [0.0; 3];
        let mut mt = [0.0; 3];
        let mut age = [0.0];
        let mut alive = [0];
        self.inst
            .get_real(&self.theta, &mut th)
            .map_err(|e| fmi_err("reading theta1..3", e))?;
        self.inst
            .get_real(&self.meas_theta, &mut mt)
            .map_err(|e| fmi_err("reading meas_theta1..3", e))?;
        self.inst
            .get_real(&[self.meas_age], &mut age)
            .map_err(|e| fmi_err("reading meas_age", e))?;
        self.inst
            .get_boolean(&[self.rig_alive], &mut alive)
            .map_err(|e| fmi_err("reading rig_alive", e))?;
        Ok(Readings {
            theta: th,
            meas_theta: mt,
            meas_age: age[0],
            rig_alive: alive[0] != 0,
        })
    }

    /// fmi2Terminate (closes the FMU's zenoh session).
    pub fn terminate(&mut self) -> Result<(), String> {
        if self.terminated {
            return Ok(());
        }
        self.terminated = true;
        self.inst
            .terminate()
            .map(|_| ())
            .map_err(|e| fmi_err("fmi2Terminate", e))
    }
}

impl Drop for ShadowFmu {
    fn drop(&mut self) {
        let _ = self.terminate();
    }
}
