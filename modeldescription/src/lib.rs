//! The `TendonJoint` FMU's variable table, and the FMI 2.0 / FMI 3.0 `modelDescription.xml`
//! generators built from it.
//!
//! There is exactly one table per model: the plant's ([`table`]) and those of the controller and
//! sensor models ([`controllers`], [`table_of`]). For the plant, the FMU binary (crate `tendon_joint_fmu`) looks up value
//! references, start values, ranges and the meaning of every variable ([`Role`]) in it, the XML
//! generators ([`xml::fmi2`], [`xml::fmi3`]) write it out, and the packager (`cargo xtask dist`)
//! writes the documentation from it. Start values of the parameters come from
//! [`tendon_joint::Params::prototype`], so the library's defaults, the FMU and its description
//! cannot drift apart. The guid / instantiationToken is a hash of the table's content.
//!
//! The variables are those of the contract (`shared/design/contracts.md`, section 4), for N = 4
//! tendons, plus:
//! * `time` (independent variable, required by FMI 3.0 and given in both versions);
//! * `x_q_w` .. `x_q_z`: the quaternion as continuous state of model exchange (not normalised,
//!   sign as integrated); the outputs `q_w` .. `q_z` are its normalised, `w >= 0` form;
//! * `der(x_q_w)` .. `der(omega_z)`: the state derivatives (model exchange);
//! * `s1` .. `s4`: tendon stretches, the event indicators (a tendon is slack when `s_n < 0`);
//! * `rtol`, `atol`: the co-simulation integrator's tolerances.

use std::sync::OnceLock;

pub mod controllers;
pub mod xml;

pub use controllers::{table_by_token, table_of, ModelKind};

/// Number of tendons the FMUs export.
pub const N_TENDONS: usize = 4;
/// Number of continuous states of model exchange: quaternion (4) and omega (3).
pub const N_STATES: usize = 7;
/// Number of event indicators of model exchange: one stretch per tendon.
pub const N_EVENT_INDICATORS: usize = N_TENDONS;

/// The model identifier: name of the shared library and of the FMU.
pub const MODEL_IDENTIFIER: &str = "TendonJoint";
/// The model name.
pub const MODEL_NAME: &str = "TendonJoint";

/// Default experiment (both FMI versions).
pub const DEFAULT_START_TIME: f64 = 0.0;
/// Default experiment stop time, s.
pub const DEFAULT_STOP_TIME: f64 = 10.0;
/// Default experiment step size, s.
pub const DEFAULT_STEP_SIZE: f64 = 1e-3;

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    Parameter,
    Input,
    Output,
    Local,
    Independent,
}

impl Causality {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
            Causality::Independent => "independent",
        }
    }
}

/// FMI variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    Fixed,
    Discrete,
    Continuous,
}

impl Variability {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// FMI `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    Exact,
    Calculated,
}

impl Initial {
    /// The attribute value in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Calculated => "calculated",
        }
    }
}

/// The variable's type: FMI 2.0 `Real` / FMI 3.0 `Float64`, `Boolean`, or `String`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    Real,
    Boolean,
    String,
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    Real(f64),
    Boolean(bool),
    String(&'static str),
}

/// A Cartesian axis, 0 = x, 1 = y, 2 = z.
pub type Axis = usize;
/// A tendon index, from 0 (tendon 1) to N - 1.
pub type Tendon = usize;

/// What a variable means to the FMU: the binding between the table and the model library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// The independent variable.
    Time,
    /// Input `h_n`.
    H(Tendon),
    /// Input `tau_ext` component.
    TauExt(Axis),
    /// Output angle theta1, theta2, theta3 (index 0, 1, 2).
    Theta(usize),
    /// Output (and continuous state) omega component.
    Omega(Axis),
    /// Output quaternion component, 0 = w, 1 = x, 2 = y, 3 = z (normalised, w >= 0).
    Q(usize),
    /// Output tension `t_n`.
    Tension(Tendon),
    /// Output arc length `L_n`.
    ArcLength(Tendon),
    /// Output `singularity_margin`.
    SingularityMargin,
    /// Local: quaternion continuous state, 0 = w .. 3 = z.
    StateQ(usize),
    /// Local: derivative of continuous state k (0..3 quaternion, 4..6 omega).
    Derivative(usize),
    /// Local: stretch `s_n` (event indicator).
    Stretch(Tendon),
    /// Parameter `r`.
    Radius,
    /// Parameter `O_n` component.
    Origin(Tendon, Axis),
    /// Parameter `I_n` component.
    Insertion(Tendon, Axis),
    /// Parameter `EA`.
    Ea,
    /// Parameter `L_route`.
    LRoute,
    /// Parameter: entry (i, j) of J_M (i <= j; the matrix is symmetric).
    Inertia(usize, usize),
    /// Parameter `B` component.
    Damping(Axis),
    /// Parameter `m_link`.
    LinkMass,
    /// Parameter `c` component.
    Com(Axis),
    /// Parameter `g` component.
    Gravity(Axis),
    /// Boolean parameter `gyroscopic`.
    Gyroscopic,
    /// Parameter initial angle theta1_0 .. theta3_0 (index 0..2).
    Theta0(usize),
    /// Parameter initial omega component.
    Omega0(Axis),
    /// Parameter: relative tolerance of the co-simulation integrator.
    Rtol,
    /// Parameter: absolute tolerance of the co-simulation integrator.
    Atol,
    /// Parameter `mu_s`: static friction coefficient of the ball in its socket (0 = no friction).
    FrictionStatic,
    /// Parameter `mu_k`: kinetic friction coefficient (<= mu_s).
    FrictionKinetic,
    // ---- controller and sensor models (see [`controllers`])
    /// Input reference angle theta_ref1 .. theta_ref3 (index 0..2).
    ThetaRef(usize),
    /// Input observed tension t_obs_n (eq. 11).
    TObs(Tendon),
    /// Output commanded actuator position h_n.
    Command(Tendon),
    /// Input (servo) or output (tracker) measured angle theta_meas1 .. theta_meas3.
    ThetaMeas(usize),
    /// Input (tracker) true orientation quaternion component, 0 = w .. 3 = z.
    QIn(usize),
    /// A controller or sensor parameter, named as the library names it (`t_min`, `Kg`, `Kp`, ...).
    Setting(&'static str),
    // ---- the Zenoh rig bridge (CS only)
    /// String parameter `zenoh_mode`: off, drive or shadow.
    ZenohMode,
    /// String parameter `zenoh_connect`: endpoints to connect to.
    ZenohConnect,
    /// String parameter `zenoh_config`: path of a zenoh JSON5 configuration file.
    ZenohConfig,
    /// String parameter `rig_id`.
    RigId,
    /// Boolean parameter `realtime`: pace doStep to the wall clock.
    Realtime,
    /// Parameter `rig_timeout`, s.
    RigTimeout,
    /// Output: the rig's measured angle theta1..theta3 (index 0..2).
    MeasTheta(usize),
    /// Output: the rig's measured actuator position h_n.
    MeasH(Tendon),
    /// Output `meas_age`: seconds since the last measured sample.
    MeasAge,
    /// Boolean output `rig_alive`: the rig's liveliness token is declared.
    RigAlive,
}

/// One model variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    /// `None`: not written (inputs and the independent variable).
    pub initial: Option<Initial>,
    pub var_type: VarType,
    pub unit: Option<&'static str>,
    pub display_unit: Option<&'static str>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub nominal: Option<f64>,
    pub start: Option<Start>,
    pub description: String,
    pub role: Role,
    /// For a state derivative: the value reference of its state.
    pub derivative_of: Option<u32>,
    /// ModelStructure dependencies (value references of inputs and states) for outputs,
    /// derivatives and event indicators; `None` for other variables.
    pub dependencies: Option<Vec<u32>>,
    /// InitialUnknowns dependencies (value references of parameters and inputs) for variables
    /// that are initial unknowns; `None` for other variables.
    pub initial_dependencies: Option<Vec<u32>>,
}

impl Variable {
    /// The start value as f64 (Booleans: 0 / 1), if any.
    pub fn start_f64(&self) -> Option<f64> {
        match self.start {
            Some(Start::Real(v)) => Some(v),
            Some(Start::Boolean(b)) => Some(if b { 1.0 } else { 0.0 }),
            Some(Start::String(_)) | None => None,
        }
    }
}

/// A unit definition: name, SI base-unit exponents, display units (name, factor).
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    pub name: &'static str,
    /// (base unit attribute, exponent), e.g. ("kg", 1), ("m", 2), ("s", -2).
    pub base: &'static [(&'static str, i32)],
    /// (name, factor): display value = factor * value.
    pub display: &'static [(&'static str, f64)],
}

/// Degrees per radian, the factor of the display unit `deg`.
pub const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// The units used by the table.
pub const UNITS: &[Unit] = &[
    Unit {
        name: "s",
        base: &[("s", 1)],
        display: &[],
    },
    Unit {
        name: "m",
        base: &[("m", 1)],
        display: &[("mm", 1000.0)],
    },
    Unit {
        name: "rad",
        base: &[("rad", 1)],
        display: &[("deg", DEG_PER_RAD)],
    },
    Unit {
        name: "rad/s",
        base: &[("s", -1), ("rad", 1)],
        display: &[("deg/s", DEG_PER_RAD)],
    },
    Unit {
        name: "1",
        base: &[],
        display: &[],
    },
    Unit {
        name: "N",
        base: &[("kg", 1), ("m", 1), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "N.m",
        base: &[("kg", 1), ("m", 2), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "N.m.s/rad",
        base: &[("kg", 1), ("m", 2), ("s", -1), ("rad", -1)],
        display: &[],
    },
    Unit {
        name: "kg",
        base: &[("kg", 1)],
        display: &[],
    },
    Unit {
        name: "kg.m2",
        base: &[("kg", 1), ("m", 2)],
        display: &[],
    },
    Unit {
        name: "m/s2",
        base: &[("m", 1), ("s", -2)],
        display: &[],
    },
    Unit {
        name: "1/s",
        base: &[("s", -1)],
        display: &[],
    },
    Unit {
        name: "rad/s2",
        base: &[("s", -2), ("rad", 1)],
        display: &[],
    },
];

/// Log categories the FMU understands: (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logStatusError",
        "Errors: rejected calls, bad values, refused parameters (on unless switched off)",
    ),
    ("logStatusWarning", "Warnings (on unless switched off)"),
    (
        "logEvents",
        "Mode changes, initialization, state get/set, events",
    ),
    ("logCalls", "Every call of an FMI function (verbose)"),
];

/// The variable table with its index by value reference and its content hash.
#[derive(Debug, Clone)]
pub struct Table {
    kind: ModelKind,
    vars: Vec<Variable>,
    by_vr: Vec<Option<usize>>,
    token: String,
}

/// The one table, built on first use.
pub fn table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(Table::build)
}

/// Value-reference blocks (documented in the generated documentation).
pub mod vr {
    pub const TIME: u32 = 0;
    pub const H: u32 = 1; // h1..h4 = 1..4
    pub const TAU_EXT: u32 = 5; // 5..7
    pub const THETA: u32 = 10; // 10..12
    pub const OMEGA: u32 = 13; // 13..15
    pub const Q: u32 = 16; // 16..19
    pub const TENSION: u32 = 20; // 20..23
    pub const ARC: u32 = 24; // 24..27
    pub const SINGULARITY_MARGIN: u32 = 28;
    pub const STATE_Q: u32 = 30; // 30..33
    pub const DER: u32 = 34; // 34..40
    pub const STRETCH: u32 = 41; // 41..44
    pub const R: u32 = 100;
    pub const ORIGIN: u32 = 101; // 101..112 (O1_x, O1_y, O1_z, O2_x, ...)
    pub const INSERTION: u32 = 113; // 113..124
    pub const EA: u32 = 130;
    pub const L_ROUTE: u32 = 131;
    pub const J: u32 = 132; // J_xx, J_yy, J_zz, J_xy, J_xz, J_yz = 132..137
    pub const B: u32 = 138; // 138..140
    pub const M_LINK: u32 = 141;
    pub const COM: u32 = 142; // 142..144
    pub const GRAVITY: u32 = 145; // 145..147
    pub const GYROSCOPIC: u32 = 148;
    pub const THETA0: u32 = 150; // 150..152
    pub const OMEGA0: u32 = 153; // 153..155
    pub const RTOL: u32 = 160;
    pub const ATOL: u32 = 161;
    pub const MU_S: u32 = 162;
    pub const MU_K: u32 = 163;
    pub const MEAS_THETA: u32 = 50; // 50..52
    pub const MEAS_H: u32 = 53; // 53..56
    pub const MEAS_AGE: u32 = 57;
    pub const RIG_ALIVE: u32 = 58;
    pub const ZENOH_MODE: u32 = 170;
    pub const ZENOH_CONNECT: u32 = 171;
    pub const ZENOH_CONFIG: u32 = 172;
    pub const RIG_ID: u32 = 173;
    pub const REALTIME: u32 = 174;
    pub const RIG_TIMEOUT: u32 = 175;
}

/// Default of `zenoh_connect`: where `tendon-joint rig` listens by default.
pub const DEFAULT_ZENOH_CONNECT: &str = "tcp/127.0.0.1:7447";
/// Default of `rig_timeout`, s.
pub const DEFAULT_RIG_TIMEOUT: f64 = 1.0;

const AX: [&str; 3] = ["x", "y", "z"];
const QC: [&str; 4] = ["w", "x", "y", "z"];
/// Entries of J_M in parameter order: (row, column, suffix).
pub const J_ENTRIES: [(usize, usize, &str); 6] = [
    (0, 0, "xx"),
    (1, 1, "yy"),
    (2, 2, "zz"),
    (0, 1, "xy"),
    (0, 2, "xz"),
    (1, 2, "yz"),
];

pub(crate) struct Builder {
    pub(crate) vars: Vec<Variable>,
}

impl Builder {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn push(
        &mut self,
        name: String,
        value_reference: u32,
        causality: Causality,
        role: Role,
        unit: Option<&'static str>,
        display_unit: Option<&'static str>,
        start: Option<Start>,
        description: String,
    ) -> &mut Variable {
        let (variability, initial) = match causality {
            Causality::Parameter => (Variability::Fixed, Some(Initial::Exact)),
            Causality::Input | Causality::Independent => (Variability::Continuous, None),
            Causality::Output | Causality::Local => {
                (Variability::Continuous, Some(Initial::Calculated))
            }
        };
        let var_type = match start {
            Some(Start::Boolean(_)) => VarType::Boolean,
            Some(Start::String(_)) => VarType::String,
            _ => VarType::Real,
        };
        self.vars.push(Variable {
            name,
            value_reference,
            causality,
            variability,
            initial,
            var_type,
            unit,
            display_unit,
            min: None,
            max: None,
            nominal: None,
            start,
            description,
            role,
            derivative_of: None,
            dependencies: None,
            initial_dependencies: None,
        });
        self.vars.last_mut().expect("just pushed")
    }

    #[allow(clippy::too_many_arguments)]
    pub(crate) fn param(
        &mut self,
        name: String,
        value_reference: u32,
        role: Role,
        unit: &'static str,
        display_unit: Option<&'static str>,
        start: f64,
        description: String,
    ) -> &mut Variable {
        self.push(
            name,
            value_reference,
            Causality::Parameter,
            role,
            Some(unit),
            display_unit,
            Some(Start::Real(start)),
            description,
        )
    }
}

impl Table {
    // The loops run over axes / tendons / quaternion components: the index names the variable,
    // offsets its value reference and selects its role, so it is clearer than an iterator.
    #[allow(clippy::needless_range_loop)]
    fn build() -> Table {
        let p = tendon_joint::Params::prototype();
        let n = N_TENDONS;
        let mut b = Builder { vars: Vec::new() };
        let per_tendon = |base: u32, k: usize| base + k as u32;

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

        // ---- inputs ----
        for k in 0..n {
            b.push(
                format!("h{}", k + 1),
                per_tendon(vr::H, k),
                Causality::Input,
                Role::H(k),
                Some("m"),
                Some("mm"),
                Some(Start::Real(0.0)),
                format!(
                    "Actuator position h_{} of tendon {}: proximal motion away from the joint, a pull is positive (held over a communication step)",
                    k + 1,
                    k + 1
                ),
            )
            .nominal = Some(1e-3);
        }
        for a in 0..3 {
            b.push(
                format!("tau_ext_{}", AX[a]),
                vr::TAU_EXT + a as u32,
                Causality::Input,
                Role::TauExt(a),
                Some("N.m"),
                None,
                Some(Start::Real(0.0)),
                format!(
                    "External torque on the ball, {} component in the fixed frame F",
                    AX[a]
                ),
            );
        }

        // ---- outputs ----
        let theta_desc = [
            "theta1: rotation about the fixed y axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
            "theta2: rotation about the fixed z axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
            "theta3: roll, rotation about the fixed x axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
        ];
        for (i, d) in theta_desc.iter().enumerate() {
            b.push(
                format!("theta{}", i + 1),
                vr::THETA + i as u32,
                Causality::Output,
                Role::Theta(i),
                Some("rad"),
                Some("deg"),
                None,
                (*d).into(),
            );
        }
        for a in 0..3 {
            b.push(
                format!("omega_{}", AX[a]),
                vr::OMEGA + a as u32,
                Causality::Output,
                Role::Omega(a),
                Some("rad/s"),
                Some("deg/s"),
                None,
                format!(
                    "Angular velocity of M relative to F, {} component in F (a continuous state of model exchange)",
                    AX[a]
                ),
            )
            .nominal = Some(1.0);
        }
        for c in 0..4 {
            let v = b.push(
                format!("q_{}", QC[c]),
                vr::Q + c as u32,
                Causality::Output,
                Role::Q(c),
                Some("1"),
                None,
                None,
                format!(
                    "Orientation quaternion (w, x, y, z), component {}: unit norm, reported with w >= 0",
                    QC[c]
                ),
            );
            v.min = Some(if c == 0 { 0.0 } else { -1.0 });
            v.max = Some(1.0);
        }
        for k in 0..n {
            b.push(
                format!("t{}", k + 1),
                per_tendon(vr::TENSION, k),
                Causality::Output,
                Role::Tension(k),
                Some("N"),
                None,
                None,
                format!(
                    "Tension of tendon {}: k_n max(0, s_n), never negative (a slack tendon carries nothing)",
                    k + 1
                ),
            )
            .min = Some(0.0);
        }
        for k in 0..n {
            b.push(
                format!("L{}", k + 1),
                per_tendon(vr::ARC, k),
                Causality::Output,
                Role::ArcLength(k),
                Some("m"),
                Some("mm"),
                None,
                format!(
                    "Arc length of tendon {} on the ball, L_n = r phi_n (eq. 1)",
                    k + 1
                ),
            )
            .min = Some(0.0);
        }
        {
            let v = b.push(
                "singularity_margin".into(),
                vr::SINGULARITY_MARGIN,
                Causality::Output,
                Role::SingularityMargin,
                Some("1"),
                None,
                None,
                "min_n sin(phi_n): 0 when a tendon's origin, insertion and the centre are collinear (section II.B)".into(),
            );
            v.min = Some(0.0);
            v.max = Some(1.0);
        }

        // ---- locals: model-exchange states, derivatives, event indicators ----
        for c in 0..4 {
            b.push(
                format!("x_q_{}", QC[c]),
                vr::STATE_Q + c as u32,
                Causality::Local,
                Role::StateQ(c),
                Some("1"),
                None,
                None,
                format!(
                    "Continuous state of model exchange: quaternion component {} as integrated (not normalised, any sign)",
                    QC[c]
                ),
            )
            .nominal = Some(1.0);
        }
        let state_names: Vec<String> = (0..4)
            .map(|c| format!("x_q_{}", QC[c]))
            .chain((0..3).map(|a| format!("omega_{}", AX[a])))
            .collect();
        for (k, s) in state_names.iter().enumerate() {
            let (unit, state_vr) = if k < 4 {
                ("1/s", vr::STATE_Q + k as u32)
            } else {
                ("rad/s2", vr::OMEGA + (k - 4) as u32)
            };
            let v = b.push(
                format!("der({s})"),
                vr::DER + k as u32,
                Causality::Local,
                Role::Derivative(k),
                Some(unit),
                None,
                None,
                format!("Time derivative of the continuous state {s} (eq. 7 and dq/dt = 0.5 (0, omega) q)"),
            );
            v.derivative_of = Some(state_vr);
        }
        for k in 0..n {
            b.push(
                format!("s{}", k + 1),
                per_tendon(vr::STRETCH, k),
                Causality::Local,
                Role::Stretch(k),
                Some("m"),
                Some("mm"),
                None,
                format!(
                    "Stretch of tendon {}: s_n = h_n - (L0_n - L_n); the tendon is slack when s_n < 0 (event indicator)",
                    k + 1
                ),
            );
        }

        // ---- parameters ----
        let layout = &p.layout;
        assert_eq!(
            layout.len(),
            n,
            "the prototype layout must have {n} tendons"
        );
        b.param(
            "r".into(),
            vr::R,
            Role::Radius,
            "m",
            Some("mm"),
            layout.radius(),
            "Ball radius r (> 0); every O_n and I_n lies on the sphere of this radius".into(),
        )
        .min = Some(0.0);
        for k in 0..n {
            for a in 0..3 {
                b.param(
                    format!("O{}_{}", k + 1, AX[a]),
                    vr::ORIGIN + (3 * k + a) as u32,
                    Role::Origin(k, a),
                    "m",
                    Some("mm"),
                    layout.origins()[k][a],
                    format!(
                        "Origin O_{} of tendon {} on the socket, {} coordinate in F",
                        k + 1,
                        k + 1,
                        AX[a]
                    ),
                );
            }
        }
        for k in 0..n {
            for a in 0..3 {
                b.param(
                    format!("I{}_{}", k + 1, AX[a]),
                    vr::INSERTION + (3 * k + a) as u32,
                    Role::Insertion(k, a),
                    "m",
                    Some("mm"),
                    layout.insertions()[k][a],
                    format!(
                        "Insertion I_{} of tendon {} on the ball, {} coordinate in M",
                        k + 1,
                        k + 1,
                        AX[a]
                    ),
                );
            }
        }
        b.param(
            "EA".into(),
            vr::EA,
            Role::Ea,
            "N",
            None,
            p.ea,
            "Axial stiffness E*A of a tendon; k_n = EA / (L_route + L0_n - h_n)".into(),
        )
        .min = Some(0.0);
        b.param(
            "L_route".into(),
            vr::L_ROUTE,
            Role::LRoute,
            "m",
            Some("mm"),
            p.l_route,
            "Route length of a tendon from its actuator to its origin O_n".into(),
        )
        .min = Some(0.0);
        for (i, j, s) in J_ENTRIES {
            let v = b.param(
                format!("J_{s}"),
                vr::J + J_ENTRIES.iter().position(|e| e.2 == s).expect("entry") as u32,
                Role::Inertia(i, j),
                "kg.m2",
                None,
                p.inertia[(i, j)],
                format!(
                    "Entry ({}, {}) of J_M, the inertia of ball and link about the centre in M (symmetric: J_M({}, {}) is the same)",
                    AX[i], AX[j], AX[j], AX[i]
                ),
            );
            if i == j {
                v.min = Some(0.0);
            }
        }
        for a in 0..3 {
            b.param(
                format!("B_{}", AX[a]),
                vr::B + a as u32,
                Role::Damping(a),
                "N.m.s/rad",
                None,
                p.damping[a],
                format!(
                    "Viscous damping about the fixed {} axis (diagonal of B, in F)",
                    AX[a]
                ),
            )
            .min = Some(0.0);
        }
        b.param(
            "m_link".into(),
            vr::M_LINK,
            Role::LinkMass,
            "kg",
            None,
            p.link_mass,
            "Mass m of the distal link (gravity load tau_g = (R c) x (m g))".into(),
        )
        .min = Some(0.0);
        for a in 0..3 {
            b.param(
                format!("c_{}", AX[a]),
                vr::COM + a as u32,
                Role::Com(a),
                "m",
                Some("mm"),
                p.com[a],
                format!("Centre of mass c of the link, {} coordinate in M", AX[a]),
            );
        }
        for a in 0..3 {
            b.param(
                format!("g_{}", AX[a]),
                vr::GRAVITY + a as u32,
                Role::Gravity(a),
                "m/s2",
                None,
                p.gravity[a],
                format!("Gravitational acceleration g, {} component in F", AX[a]),
            );
        }
        {
            let v = b.push(
                "gyroscopic".into(),
                vr::GYROSCOPIC,
                Causality::Parameter,
                Role::Gyroscopic,
                None,
                None,
                Some(Start::Boolean(p.gyroscopic)),
                "gamma = 1 when true: keep the gyroscopic term omega x (J_F omega); false is the paper's simplification".into(),
            );
            v.variability = Variability::Fixed;
            v.initial = Some(Initial::Exact);
        }
        for i in 0..3 {
            b.param(
                format!("theta{}_0", i + 1),
                vr::THETA0 + i as u32,
                Role::Theta0(i),
                "rad",
                Some("deg"),
                0.0,
                format!("Initial value of theta{}", i + 1),
            );
        }
        for a in 0..3 {
            b.param(
                format!("omega_{}_0", AX[a]),
                vr::OMEGA0 + a as u32,
                Role::Omega0(a),
                "rad/s",
                Some("deg/s"),
                0.0,
                format!("Initial value of omega_{} (in F)", AX[a]),
            );
        }
        b.param(
            "rtol".into(),
            vr::RTOL,
            Role::Rtol,
            "1",
            None,
            p.tolerance.rtol,
            "Relative tolerance of the co-simulation integrator (replaced by the importer's tolerance when it defines one)".into(),
        )
        .min = Some(0.0);
        b.param(
            "atol".into(),
            vr::ATOL,
            Role::Atol,
            "1",
            None,
            p.tolerance.atol,
            "Absolute tolerance of the co-simulation integrator (on the quaternion and omega states)".into(),
        )
        .min = Some(0.0);
        b.param(
            "mu_s".into(),
            vr::MU_S,
            Role::FrictionStatic,
            "1",
            None,
            p.friction.mu_static,
            "Static friction coefficient of the ball in its socket: it sticks while the other torques stay within mu_s r |net tendon force| (0 = frictionless, the default)".into(),
        )
        .min = Some(0.0);
        b.param(
            "mu_k".into(),
            vr::MU_K,
            Role::FrictionKinetic,
            "1",
            None,
            p.friction.mu_kinetic,
            "Kinetic friction coefficient (<= mu_s): sliding friction torque mu_k r |net tendon force|".into(),
        )
        .min = Some(0.0);
        rig_bridge(&mut b);

        let mut vars = b.vars;
        fill_dependencies(&mut vars);
        Table::index(ModelKind::Plant, vars)
    }

    /// The table of `vars` (dependencies filled in): its index by value reference and its token.
    pub(crate) fn index(kind: ModelKind, vars: Vec<Variable>) -> Table {
        let mut by_vr = Vec::new();
        for (i, v) in vars.iter().enumerate() {
            let k = v.value_reference as usize;
            if by_vr.len() <= k {
                by_vr.resize(k + 1, None);
            }
            assert!(by_vr[k].is_none(), "duplicate value reference {k}");
            by_vr[k] = Some(i);
        }
        let token = content_token(kind, &vars);
        Table {
            kind,
            vars,
            by_vr,
            token,
        }
    }

    /// Which model this is the table of.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// All variables, in modelDescription order.
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// Position of the variable with this value reference in [`Table::variables`].
    pub fn index_of(&self, value_reference: u32) -> Option<usize> {
        self.by_vr.get(value_reference as usize).copied().flatten()
    }

    /// The variable with this value reference.
    pub fn by_vr(&self, value_reference: u32) -> Option<&Variable> {
        self.index_of(value_reference).map(|i| &self.vars[i])
    }

    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.vars.iter().find(|v| v.name == name)
    }

    /// The variable with this role.
    pub fn by_role(&self, role: Role) -> Option<&Variable> {
        self.vars.iter().find(|v| v.role == role)
    }

    /// Value reference of the variable with this role (panics if absent: a table bug).
    pub fn vr_of(&self, role: Role) -> u32 {
        self.by_role(role)
            .unwrap_or_else(|| panic!("no variable with role {role:?}"))
            .value_reference
    }

    /// The guid (FMI 2.0) / instantiationToken (FMI 3.0): `{8-4-4-4-12}` hex digits of a 128-bit
    /// hash of the table's content.
    pub fn token(&self) -> &str {
        &self.token
    }

    /// The continuous states in order (value references): x_q_w..x_q_z, omega_x..omega_z.
    pub fn state_vrs(&self) -> [u32; N_STATES] {
        [
            vr::STATE_Q,
            vr::STATE_Q + 1,
            vr::STATE_Q + 2,
            vr::STATE_Q + 3,
            vr::OMEGA,
            vr::OMEGA + 1,
            vr::OMEGA + 2,
        ]
    }

    /// The state derivatives in order (value references).
    pub fn derivative_vrs(&self) -> [u32; N_STATES] {
        std::array::from_fn(|k| vr::DER + k as u32)
    }

    /// The event indicators in order (value references).
    pub fn event_indicator_vrs(&self) -> [u32; N_EVENT_INDICATORS] {
        std::array::from_fn(|k| vr::STRETCH + k as u32)
    }
}

/// The Zenoh rig bridge's parameters and outputs (issue #6, contracts.md section 5).
fn rig_bridge(b: &mut Builder) {
    fn fixed_string(
        b: &mut Builder,
        name: &str,
        vr: u32,
        role: Role,
        start: &'static str,
        description: &str,
    ) {
        b.push(
            name.into(),
            vr,
            Causality::Parameter,
            role,
            None,
            None,
            Some(Start::String(start)),
            description.into(),
        );
    }
    fixed_string(
        b,
        "zenoh_mode",
        vr::ZENOH_MODE,
        Role::ZenohMode,
        "off",
        "Rig bridge: off (no socket is opened), drive (publish the h inputs on cmd/tendon each doStep and report the rig's measurements) or shadow (follow the rig's measured/tendon stream, ignore the h inputs, publish twin/state and twin/residual); co-simulation only",
    );
    fixed_string(
        b,
        "zenoh_connect",
        vr::ZENOH_CONNECT,
        Role::ZenohConnect,
        DEFAULT_ZENOH_CONNECT,
        "Rig bridge: zenoh endpoints to connect to, comma-separated (e.g. tcp/127.0.0.1:7447, tls/rig.local:7447); empty: those of zenoh_config",
    );
    fixed_string(
        b,
        "zenoh_config",
        vr::ZENOH_CONFIG,
        Role::ZenohConfig,
        "",
        "Rig bridge: path of a standard zenoh JSON5 configuration file (TLS, user/password, ACL); empty: none. Scouting stays off whatever it says",
    );
    fixed_string(
        b,
        "rig_id",
        vr::RIG_ID,
        Role::RigId,
        "rig0",
        "Rig bridge: the rig id <rig> of the keys tendonjoint/<rig>/...",
    );
    let v = b.push(
        "realtime".into(),
        vr::REALTIME,
        Causality::Parameter,
        Role::Realtime,
        None,
        None,
        Some(Start::Boolean(false)),
        "Rig bridge: pace doStep to the wall clock (a step of dt returns no earlier than dt after the previous one)".into(),
    );
    v.variability = Variability::Fixed;
    v.initial = Some(Initial::Exact);
    let v = b.param(
        "rig_timeout".into(),
        vr::RIG_TIMEOUT,
        Role::RigTimeout,
        "s",
        None,
        DEFAULT_RIG_TIMEOUT,
        "Rig bridge: how long initialization waits to reach the endpoints, and how long a shadow-mode doStep waits for the rig samples it needs (then it holds the last one, and meas_age shows the gap)".into(),
    );
    v.min = Some(0.0);
    for i in 0..3 {
        b.push(
            format!("meas_theta{}", i + 1),
            vr::MEAS_THETA + i as u32,
            Causality::Output,
            Role::MeasTheta(i),
            Some("rad"),
            Some("deg"),
            None,
            format!(
                "Rig bridge: theta{} of the latest measured/joint sample (0 before the first)",
                i + 1
            ),
        );
    }
    for k in 0..N_TENDONS {
        b.push(
            format!("meas_h{}", k + 1),
            vr::MEAS_H + k as u32,
            Causality::Output,
            Role::MeasH(k),
            Some("m"),
            Some("mm"),
            None,
            format!(
                "Rig bridge: h{} of the latest measured/tendon sample (0 before the first)",
                k + 1
            ),
        )
        .nominal = Some(1e-3);
    }
    b.push(
        "meas_age".into(),
        vr::MEAS_AGE,
        Causality::Output,
        Role::MeasAge,
        Some("s"),
        None,
        None,
        "Rig bridge: wall-clock seconds since the latest measured sample (either topic) arrived, at the end of the last doStep; since initialization when none has; 0 when zenoh_mode = off".into(),
    );
    b.push(
        "rig_alive".into(),
        vr::RIG_ALIVE,
        Causality::Output,
        Role::RigAlive,
        None,
        None,
        None,
        "Rig bridge: the rig's liveliness token tendonjoint/<rig>/alive/rig is declared (false when zenoh_mode = off)".into(),
    )
    .var_type = VarType::Boolean;
    // the rig's values change only at communication points
    for v in b.vars.iter_mut() {
        if matches!(
            v.role,
            Role::MeasTheta(_) | Role::MeasH(_) | Role::MeasAge | Role::RigAlive
        ) {
            v.variability = Variability::Discrete;
        }
    }
}

fn fill_dependencies(vars: &mut [Variable]) {
    let vrs = |f: &dyn Fn(&Role) -> bool, vars: &[Variable]| -> Vec<u32> {
        vars.iter()
            .filter(|v| f(&v.role))
            .map(|v| v.value_reference)
            .collect()
    };
    let xq = vrs(&|r| matches!(r, Role::StateQ(_)), vars);
    let omega = vrs(&|r| matches!(r, Role::Omega(_)), vars);
    let inputs = vrs(&|r| matches!(r, Role::H(_) | Role::TauExt(_)), vars);
    let theta0 = vrs(&|r| matches!(r, Role::Theta0(_)), vars);
    let omega0 = vrs(&|r| matches!(r, Role::Omega0(_)), vars);
    let all_params_but_tol = vrs(
        &|r| {
            matches!(
                r,
                Role::Radius
                    | Role::Origin(..)
                    | Role::Insertion(..)
                    | Role::Ea
                    | Role::LRoute
                    | Role::Inertia(..)
                    | Role::Damping(_)
                    | Role::LinkMass
                    | Role::Com(_)
                    | Role::Gravity(_)
                    | Role::Gyroscopic
                    | Role::FrictionStatic
                    | Role::FrictionKinetic
                    | Role::Theta0(_)
                    | Role::Omega0(_)
            )
        },
        vars,
    );
    let geometry_of = |k: usize, vars: &[Variable]| -> Vec<u32> {
        vrs(
            &|r| {
                matches!(r, Role::Radius)
                    || matches!(r, Role::Origin(j, _) | Role::Insertion(j, _) if *j == k)
            },
            vars,
        )
    };
    let geometry_all = vrs(
        &|r| matches!(r, Role::Radius | Role::Origin(..) | Role::Insertion(..)),
        vars,
    );
    let h_vr = |k: usize| vr::H + k as u32;
    let ea_lroute = vec![vr::EA, vr::L_ROUTE];
    let cat = |parts: &[&[u32]]| -> Vec<u32> {
        let mut v: Vec<u32> = parts.iter().flat_map(|p| p.iter().copied()).collect();
        v.sort_unstable();
        v.dedup();
        v
    };

    let snapshot: Vec<Variable> = vars.to_vec();
    for v in vars.iter_mut() {
        let (deps, init): (Option<Vec<u32>>, Option<Vec<u32>>) = match v.role {
            Role::Theta(_) | Role::Q(_) => (Some(cat(&[&xq])), Some(cat(&[&theta0]))),
            Role::SingularityMargin => (Some(cat(&[&xq])), Some(cat(&[&theta0, &geometry_all]))),
            Role::ArcLength(k) => (
                Some(cat(&[&xq])),
                Some(cat(&[&theta0, &geometry_of(k, &snapshot)])),
            ),
            Role::Tension(k) => (
                Some(cat(&[&xq, &[h_vr(k)]])),
                Some(cat(&[
                    &theta0,
                    &geometry_of(k, &snapshot),
                    &ea_lroute,
                    &[h_vr(k)],
                ])),
            ),
            Role::Omega(a) => (Some(vec![vr::OMEGA + a as u32]), Some(cat(&[&omega0]))),
            Role::StateQ(_) => (None, Some(cat(&[&theta0]))),
            Role::Derivative(k) if k < 4 => {
                (Some(cat(&[&xq, &omega])), Some(cat(&[&theta0, &omega0])))
            }
            Role::Derivative(_) => (
                Some(cat(&[&xq, &omega, &inputs])),
                Some(cat(&[&all_params_but_tol, &inputs])),
            ),
            Role::Stretch(k) => (Some(cat(&[&xq, &[h_vr(k)]])), None),
            // the rig's measurements depend on no input or state of the model
            Role::MeasTheta(_) | Role::MeasH(_) | Role::MeasAge | Role::RigAlive => {
                (Some(vec![]), Some(vec![]))
            }
            _ => (None, None),
        };
        v.dependencies = deps;
        v.initial_dependencies = init;
    }
}

/// FNV-1a, 64 bit, with a given offset basis.
pub fn fnv1a64(basis: u64, bytes: &[u8]) -> u64 {
    let mut h = basis;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The standard FNV-1a 64-bit offset basis.
pub const FNV64_BASIS: u64 = 0xcbf2_9ce4_8422_2325;

fn content_token(kind: ModelKind, vars: &[Variable]) -> String {
    // the plant's content string is unchanged from before the controller models existed
    let mut content = format!("{};N={N_TENDONS};", kind.identifier());
    for v in vars {
        // Debug of f64 is the shortest round-trip form: deterministic.
        content.push_str(&format!("{v:?};"));
    }
    for u in UNITS {
        content.push_str(&format!("{u:?};"));
    }
    let a = fnv1a64(FNV64_BASIS, content.as_bytes());
    let b = fnv1a64(FNV64_BASIS ^ 0x9e37_79b9_7f4a_7c15, content.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contract_section_4_names_are_all_present() {
        let t = table();
        let mut names: Vec<String> = Vec::new();
        for k in 1..=4 {
            names.push(format!("h{k}"));
            names.push(format!("t{k}"));
            names.push(format!("L{k}"));
            for a in ["x", "y", "z"] {
                names.push(format!("O{k}_{a}"));
                names.push(format!("I{k}_{a}"));
            }
        }
        for s in [
            "tau_ext_x",
            "tau_ext_y",
            "tau_ext_z",
            "theta1",
            "theta2",
            "theta3",
            "omega_x",
            "omega_y",
            "omega_z",
            "q_w",
            "q_x",
            "q_y",
            "q_z",
            "singularity_margin",
            "r",
            "EA",
            "L_route",
            "J_xx",
            "J_yy",
            "J_zz",
            "J_xy",
            "J_xz",
            "J_yz",
            "B_x",
            "B_y",
            "B_z",
            "m_link",
            "c_x",
            "c_y",
            "c_z",
            "g_x",
            "g_y",
            "g_z",
            "gyroscopic",
            "theta1_0",
            "theta2_0",
            "theta3_0",
            "omega_x_0",
            "omega_y_0",
            "omega_z_0",
        ] {
            names.push(s.into());
        }
        for n in &names {
            let v = t.by_name(n).unwrap_or_else(|| panic!("{n} missing"));
            let expect = if n.starts_with('h') || n.starts_with("tau_ext") {
                Causality::Input
            } else if n.starts_with("theta") && !n.ends_with("_0")
                || n.starts_with("omega") && !n.ends_with("_0")
                || n.starts_with("q_")
                || n.starts_with('t') && n.len() == 2
                || n.starts_with('L') && n.len() == 2
                || n == "singularity_margin"
            {
                Causality::Output
            } else {
                Causality::Parameter
            };
            assert_eq!(v.causality, expect, "{n}");
        }
        assert_eq!(t.by_name("gyroscopic").unwrap().var_type, VarType::Boolean);
        assert_eq!(t.by_name("theta1").unwrap().display_unit, Some("deg"));
    }

    #[test]
    fn names_and_value_references_are_unique() {
        let t = table();
        let mut names: Vec<&str> = t.variables().iter().map(|v| v.name.as_str()).collect();
        names.sort_unstable();
        let n = names.len();
        names.dedup();
        assert_eq!(n, names.len());
        for v in t.variables() {
            assert_eq!(t.by_vr(v.value_reference).unwrap().name, v.name);
        }
    }

    #[test]
    fn start_values_are_the_prototype() {
        let p = tendon_joint::Params::prototype();
        let t = table();
        assert_eq!(
            t.by_name("r").unwrap().start,
            Some(Start::Real(p.layout.radius()))
        );
        assert_eq!(t.by_name("EA").unwrap().start, Some(Start::Real(p.ea)));
        assert_eq!(
            t.by_name("I3_y").unwrap().start,
            Some(Start::Real(p.layout.insertions()[2][1]))
        );
        assert_eq!(
            t.by_name("J_xy").unwrap().start,
            Some(Start::Real(p.inertia[(0, 1)]))
        );
    }

    #[test]
    fn token_is_stable_and_well_formed() {
        let t = table();
        let again = content_token(ModelKind::Plant, t.variables());
        assert_eq!(t.token(), again);
        assert_eq!(t.token().len(), 38);
        let mut changed = t.variables().to_vec();
        changed[1].start = Some(Start::Real(1.0));
        assert_ne!(content_token(ModelKind::Plant, &changed), t.token());
    }
}
