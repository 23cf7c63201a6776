//! The controller and sensor models (issue 4): `TendonJointController` (open loop with minimum
//! pretension, eqs. 9-10, and load compensation, eq. 11), `TendonJointServo` (visual servo, eq. 12)
//! and `OpticalTracker` (the seeded tracker model). One variable table per model, like the plant's;
//! parameter start values are the library's defaults ([`tendon_joint::control`]).
//!
//! All four models are served by the same shared library; the guid / instantiationToken (a hash of
//! the model's table) selects the model at instantiation. The controllers are co-simulation only
//! and do not support FMU state (`canGetAndSetFMUstate = false`).

use crate::{vr, Builder, Causality, Role, Start, Table, Variable, N_TENDONS};
use std::sync::OnceLock;
use tendon_joint::control::{ServoGains, TrackerSpec};

/// Which model a table (and an instance) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// `TendonJoint`, the plant.
    Plant,
    /// `TendonJointController`: open loop (eqs. 9-10) with optional load compensation (eq. 11).
    Controller,
    /// `TendonJointServo`: the visual servo (eq. 12).
    Servo,
    /// `OpticalTracker`: the optical tracker model.
    Tracker,
}

impl ModelKind {
    /// Every model, plant first.
    pub const ALL: [ModelKind; 4] = [
        ModelKind::Plant,
        ModelKind::Controller,
        ModelKind::Servo,
        ModelKind::Tracker,
    ];

    /// The model identifier (and model name): name of the FMU and of its shared library file.
    pub fn identifier(self) -> &'static str {
        match self {
            ModelKind::Plant => crate::MODEL_IDENTIFIER,
            ModelKind::Controller => "TendonJointController",
            ModelKind::Servo => "TendonJointServo",
            ModelKind::Tracker => "OpticalTracker",
        }
    }

    /// The description attribute of the modelDescription.
    pub fn description(self) -> &'static str {
        match self {
            ModelKind::Plant => crate::xml::MODEL_DESCRIPTION,
            ModelKind::Controller => {
                "Open-loop controller of the tendon-driven spherical joint: reference angles in, \
actuator positions out, with minimum pretension t_min (eqs. 9-10) and optional load compensation \
from observed tensions (eq. 11, gain Kg, 0 = off). Co-simulation."
            }
            ModelKind::Servo => {
                "Visual servo of the tendon-driven spherical joint (eq. 12): reference and measured \
angles in, actuator positions out (open-loop command plus a PI correction in tendon space, updated \
once per tracker frame against the reference at the frame's capture time t_meas, or once per \
sample_period when t_meas is not wired). Co-simulation."
            }
            ModelKind::Tracker => {
                "Optical tracker model: true orientation quaternion in, measured angles out, with \
seeded Gaussian noise, a frame rate and a latency; t_capture is the capture time of the frame shown. \
Co-simulation."
            }
        }
    }

    /// Model exchange offered (only the plant).
    pub fn model_exchange(self) -> bool {
        self == ModelKind::Plant
    }

    /// get/set/serialize FMU state supported (only the plant).
    pub fn fmu_state(self) -> bool {
        self == ModelKind::Plant
    }
}

/// The table of a model.
pub fn table_of(kind: ModelKind) -> &'static Table {
    static TABLES: [OnceLock<Table>; 3] = [OnceLock::new(), OnceLock::new(), OnceLock::new()];
    match kind {
        ModelKind::Plant => crate::table(),
        ModelKind::Controller => TABLES[0].get_or_init(controller),
        ModelKind::Servo => TABLES[1].get_or_init(servo),
        ModelKind::Tracker => TABLES[2].get_or_init(tracker),
    }
}

/// The table whose guid / instantiationToken is `token`.
pub fn table_by_token(token: &str) -> Option<&'static Table> {
    ModelKind::ALL
        .into_iter()
        .map(table_of)
        .find(|t| t.token() == token)
}

/// The start value of the servo's input `t_meas`, minus the largest double (it stands for
/// -infinity, "no capture time", as the largest double stands for +infinity in `integral_max`):
/// while `t_meas` holds exactly this value (not wired), the servo samples on its own clock, once
/// per `sample_period`; any other value makes it frame-triggered (see `docs/controller-fmus.md`).
pub const T_MEAS_UNWIRED: f64 = -f64::MAX;

/// The role of the servo's input `t_meas` (the capture time of its `theta_meas`). [`Role`] has no
/// variant for it; the controllers' adapter finds it by this name.
pub const T_MEAS_ROLE: Role = Role::Setting("t_meas");

/// The role of the tracker's output `t_capture` (the capture time of the frame its `theta_meas`
/// show). [`Role`] has no variant for it; the controllers' adapter finds it by this name.
pub const T_CAPTURE_ROLE: Role = Role::Setting("t_capture");

/// Value references of the controller and sensor models.
pub mod cvr {
    pub const THETA_REF: u32 = 1; // 1..3
    pub const T_OBS: u32 = 4; // 4..7 (controller)
    pub const THETA_MEAS_IN: u32 = 4; // 4..6 (servo)
    pub const T_MEAS: u32 = 7; // (servo)
    pub const Q_IN: u32 = 1; // 1..4 (tracker)
    pub const H: u32 = 10; // 10..13
    pub const THETA_MEAS_OUT: u32 = 10; // 10..12 (tracker)
    pub const T_CAPTURE: u32 = 13; // (tracker)
    pub const PARAM: u32 = 100; // 100.. in table order
}

fn time(b: &mut Builder) {
    b.push(
        "time".into(),
        vr::TIME,
        Causality::Independent,
        Role::Time,
        Some("s"),
        None,
        None,
        "Simulation time".into(),
    );
}

fn input(b: &mut Builder, name: String, vr: u32, role: Role, unit: &'static str, desc: String) {
    let display = match unit {
        "rad" => Some("deg"),
        _ => None,
    };
    b.push(
        name,
        vr,
        Causality::Input,
        role,
        Some(unit),
        display,
        Some(Start::Real(if role == Role::QIn(0) { 1.0 } else { 0.0 })),
        desc,
    );
}

fn output(b: &mut Builder, name: String, vr: u32, role: Role, unit: &'static str, desc: String) {
    let display = match unit {
        "rad" => Some("deg"),
        "m" => Some("mm"),
        _ => None,
    };
    b.push(
        name,
        vr,
        Causality::Output,
        role,
        Some(unit),
        display,
        None,
        desc,
    );
}

/// A parameter; `unit` None for units the table has no definition of.
fn setting(
    b: &mut Builder,
    k: &mut u32,
    name: &'static str,
    unit: Option<&'static str>,
    start: f64,
    min: Option<f64>,
    desc: &str,
) {
    let v = b.push(
        name.into(),
        cvr::PARAM + *k,
        Causality::Parameter,
        Role::Setting(name),
        unit,
        None,
        Some(Start::Real(start)),
        desc.into(),
    );
    v.min = min;
    *k += 1;
}

/// Outputs depend on every input; initial unknowns on every input and parameter.
fn finish(kind: ModelKind, mut vars: Vec<Variable>) -> Table {
    let of = |f: &dyn Fn(&Variable) -> bool, vars: &[Variable]| -> Vec<u32> {
        vars.iter()
            .filter(|v| f(v))
            .map(|v| v.value_reference)
            .collect()
    };
    let inputs = of(&|v| v.causality == Causality::Input, &vars);
    let mut init = of(
        &|v| matches!(v.causality, Causality::Input | Causality::Parameter),
        &vars,
    );
    init.sort_unstable();
    for v in vars.iter_mut().filter(|v| v.causality == Causality::Output) {
        v.dependencies = Some(inputs.clone());
        v.initial_dependencies = Some(init.clone());
    }
    Table::index(kind, vars)
}

fn theta_ref_inputs(b: &mut Builder) {
    for j in 0..3 {
        input(
            b,
            format!("theta_ref{}", j + 1),
            cvr::THETA_REF + j as u32,
            Role::ThetaRef(j),
            "rad",
            format!("Reference angle theta{} (contract section 1)", j + 1),
        );
    }
}

fn h_outputs(b: &mut Builder) {
    for k in 0..N_TENDONS {
        output(
            b,
            format!("h{}", k + 1),
            cvr::H + k as u32,
            Role::Command(k),
            "m",
            format!("Commanded actuator position h{} (a pull positive)", k + 1),
        );
    }
}

const T_MIN_DOC: &str =
    "Minimum pretension t_min of the open-loop command (eqs. 9-10); the library's scenarios use 5 N";
const T_MIN_DEFAULT: f64 = 5.0;

fn controller() -> Table {
    let mut b = Builder { vars: Vec::new() };
    time(&mut b);
    theta_ref_inputs(&mut b);
    for k in 0..N_TENDONS {
        let v = b.push(
            format!("t_obs{}", k + 1),
            cvr::T_OBS + k as u32,
            Causality::Input,
            Role::TObs(k),
            Some("N"),
            None,
            Some(Start::Real(0.0)),
            format!(
                "Observed tension of tendon {} (eq. 11; used only when Kg > 0)",
                k + 1
            ),
        );
        v.min = Some(0.0);
    }
    h_outputs(&mut b);
    let mut k = 0;
    setting(
        &mut b,
        &mut k,
        "t_min",
        Some("N"),
        T_MIN_DEFAULT,
        Some(0.0),
        T_MIN_DOC,
    );
    setting(
        &mut b,
        &mut k,
        "Kg",
        Some("1"),
        0.0,
        Some(0.0),
        "Load-compensation gain of eq. 11, 0 <= Kg < 1 (0 = off: pure open loop)",
    );
    finish(ModelKind::Controller, b.vars)
}

fn servo() -> Table {
    let g = ServoGains::paper();
    let mut b = Builder { vars: Vec::new() };
    time(&mut b);
    theta_ref_inputs(&mut b);
    for j in 0..3 {
        input(
            &mut b,
            format!("theta_meas{}", j + 1),
            cvr::THETA_MEAS_IN + j as u32,
            Role::ThetaMeas(j),
            "rad",
            format!("Measured angle theta{} (from the tracker)", j + 1),
        );
    }
    b.push(
        "t_meas".into(),
        cvr::T_MEAS,
        Causality::Input,
        T_MEAS_ROLE,
        Some("s"),
        None,
        Some(Start::Real(T_MEAS_UNWIRED)),
        "Capture time of theta_meas (wire from the tracker's t_capture): the servo then updates \
once per new frame against the reference at this time; left at its start value (minus the largest \
double: not wired) it updates once per sample_period against the current reference"
            .into(),
    );
    h_outputs(&mut b);
    let mut k = 0;
    setting(
        &mut b,
        &mut k,
        "t_min",
        Some("N"),
        T_MIN_DEFAULT,
        Some(0.0),
        T_MIN_DOC,
    );
    setting(
        &mut b,
        &mut k,
        "Kp",
        Some("1"),
        g.kp,
        Some(0.0),
        "Proportional gain of eq. 12",
    );
    setting(
        &mut b,
        &mut k,
        "Ki_neg",
        Some("1/s"),
        g.ki_neg,
        Some(0.0),
        "Integral gain of eq. 12 while the integral is negative",
    );
    setting(
        &mut b,
        &mut k,
        "Ki_pos",
        Some("1/s"),
        g.ki_pos,
        Some(0.0),
        "Integral gain of eq. 12 while the integral is >= 0",
    );
    setting(
        &mut b,
        &mut k,
        "integral_min",
        None,
        g.integral_min,
        None,
        "Lower saturation of each tendon's integral, m.s (<= 0)",
    );
    setting(
        &mut b,
        &mut k,
        "integral_max",
        None,
        if g.integral_max.is_finite() { g.integral_max } else { f64::MAX },
        None,
        "Upper saturation of each tendon's integral, m.s (>= 0; the largest double stands for the library's +infinity)",
    );
    setting(
        &mut b,
        &mut k,
        "sample_period",
        Some("s"),
        g.sample_period,
        Some(0.0),
        "Servo sample period: the integral is updated once per period (at t = start + k * sample_period)",
    );
    finish(ModelKind::Servo, b.vars)
}

fn tracker() -> Table {
    let s = TrackerSpec::paper();
    let mut b = Builder { vars: Vec::new() };
    time(&mut b);
    for (c, name) in ["w", "x", "y", "z"].iter().enumerate() {
        input(
            &mut b,
            format!("q_{name}"),
            cvr::Q_IN + c as u32,
            Role::QIn(c),
            "1",
            format!("True orientation quaternion, component {name} (normalised by the tracker)"),
        );
    }
    for j in 0..3 {
        output(
            &mut b,
            format!("theta_meas{}", j + 1),
            cvr::THETA_MEAS_OUT + j as u32,
            Role::ThetaMeas(j),
            "rad",
            format!(
                "Measured angle theta{} of the last delivered frame (held between frames)",
                j + 1
            ),
        );
    }
    output(
        &mut b,
        "t_capture".into(),
        cvr::T_CAPTURE,
        T_CAPTURE_ROLE,
        "s",
        "Capture time of the last delivered frame (the instant its theta_meas show; held between \
frames); before the first frame, one frame period before the start time"
            .into(),
    );
    let mut k = 0;
    setting(
        &mut b,
        &mut k,
        "seed",
        Some("1"),
        0.0,
        Some(0.0),
        "Seed of the tracker's noise (an integer, 0 <= seed <= 2^53)",
    );
    setting(
        &mut b,
        &mut k,
        "rate",
        Some("1/s"),
        s.rate,
        Some(0.0),
        "Frame rate, Hz",
    );
    setting(
        &mut b,
        &mut k,
        "latency",
        Some("s"),
        s.latency,
        Some(0.0),
        "Delay from capture to delivery of a frame",
    );
    setting(
        &mut b,
        &mut k,
        "position_error",
        Some("m"),
        s.position_error,
        Some(0.0),
        "Marker position error bound",
    );
    setting(
        &mut b,
        &mut k,
        "roll_lever_arm",
        Some("m"),
        s.roll_lever_arm,
        Some(0.0),
        "Lever arm of the roll angle (theta3) markers",
    );
    setting(
        &mut b,
        &mut k,
        "tilt_lever_arm",
        Some("m"),
        s.tilt_lever_arm,
        Some(0.0),
        "Lever arm of the tilt angles (theta1, theta2) markers",
    );
    setting(
        &mut b,
        &mut k,
        "coverage",
        Some("1"),
        s.coverage,
        Some(0.0),
        "Coverage factor: the angle bound is this many standard deviations",
    );
    finish(ModelKind::Tracker, b.vars)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_have_distinct_tokens_and_resolve_by_token() {
        let tokens: Vec<&str> = ModelKind::ALL
            .iter()
            .map(|k| table_of(*k).token())
            .collect();
        for (i, a) in tokens.iter().enumerate() {
            for b in &tokens[i + 1..] {
                assert_ne!(a, b);
            }
            assert_eq!(table_by_token(a).unwrap().kind(), ModelKind::ALL[i]);
        }
        assert!(table_by_token("{nope}").is_none());
    }

    #[test]
    fn controller_names() {
        let t = table_of(ModelKind::Controller);
        for n in [
            "theta_ref1",
            "theta_ref3",
            "t_obs4",
            "h1",
            "h4",
            "t_min",
            "Kg",
        ] {
            assert!(t.by_name(n).is_some(), "{n}");
        }
        let s = table_of(ModelKind::Servo);
        for n in [
            "theta_meas1",
            "theta_meas3",
            "t_meas",
            "Kp",
            "Ki_neg",
            "sample_period",
        ] {
            assert!(s.by_name(n).is_some(), "{n}");
        }
        let r = table_of(ModelKind::Tracker);
        for n in [
            "q_w",
            "q_z",
            "theta_meas1",
            "t_capture",
            "seed",
            "rate",
            "latency",
        ] {
            assert!(r.by_name(n).is_some(), "{n}");
        }
    }
}
