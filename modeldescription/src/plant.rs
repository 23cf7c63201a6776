//! The plant `TendonJoint`: its roles and its variable table.
//!
//! The variables are those of the contract (`shared/design/contracts.md`, section 4), for N = 4
//! tendons, plus:
//! * `time` (independent variable, required by FMI 3.0 and given in both versions);
//! * `x_q_w` .. `x_q_z`: the quaternion as continuous state of model exchange (not normalised,
//!   sign as integrated); the outputs `q_w` .. `q_z` are its normalised, `w >= 0` form;
//! * `der(x_q_w)` .. `der(omega_z)`: the state derivatives (model exchange);
//! * `s1` .. `s4`: tendon stretches, the event indicators (a tendon is slack when `s_n < 0`);
//! * `rtol`, `atol`: the co-simulation integrator's tolerances; `mu_s`, `mu_k`: friction;
//! * the rig bridge's parameters and outputs (contracts.md section 5).
//!
//! Start values of the parameters come from [`tendon_joint::Params::prototype`], so the library's
//! defaults, the FMU and its description cannot drift apart.

// The loops run over axes / tendons / quaternion components: the index names the variable,
// offsets its value reference and selects its role, so it is clearer than an iterator.
#![allow(clippy::needless_range_loop)]

use crate::kind::{ModelKind, N_STATES, N_TENDONS};
use crate::table::{Role as RoleTrait, Roles, Row, Rows};
use crate::units::ty;
use crate::variable::Variable;
use std::sync::OnceLock;

/// A Cartesian axis, 0 = x, 1 = y, 2 = z.
pub type Axis = usize;
/// A tendon index, from 0 (tendon 1) to N - 1.
pub type Tendon = usize;

/// What a variable of the plant means to the FMU: the binding between the table and the library.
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
    /// Parameter `h0_n`: the actuator zero offset of tendon n.
    ActuatorOffset(Tendon),
    /// Parameter: the tracker's base registration `A` (rotation vector), component.
    RegistrationBase(Axis),
    /// Parameter: the tracker's marker registration `B` (rotation vector), component.
    RegistrationMarker(Axis),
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
    /// Parameter `max_steps`: the integrator's work budget per call (internal steps, a whole
    /// number >= 1).
    MaxSteps,
    // ---- the Zenoh rig bridge (CS only)
    /// String parameter `zenoh_mode`: off, drive or shadow.
    ZenohMode,
    /// String parameter `zenoh_connect`: endpoints to connect to.
    ZenohConnect,
    /// String parameter `zenoh_config`: path of a zenoh JSON5 configuration file.
    ZenohConfig,
    /// String parameter `rig_id`.
    RigId,
    /// String parameter `zenoh_protocol`: native or ros2.
    ZenohProtocol,
    /// String parameter `ros_namespace`: the ROS 2 topics' namespace (empty: /<rig_id>).
    RosNamespace,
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

impl RoleTrait for Role {
    fn roles() -> &'static Roles<Role> {
        roles()
    }
}

impl Role {
    /// One of the rig's measurements (they depend on nothing of the model).
    pub fn is_rig_output(self) -> bool {
        matches!(
            self,
            Role::MeasTheta(_) | Role::MeasH(_) | Role::MeasAge | Role::RigAlive
        )
    }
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
    pub const MAX_STEPS: u32 = 164;
    pub const H0: u32 = 165; // h0_1..h0_4 = 165..168
    pub const REG_BASE: u32 = 180; // reg_base_x..z = 180..182
    pub const REG_MARKER: u32 = 183; // reg_marker_x..z = 183..185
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
    pub const ZENOH_PROTOCOL: u32 = 176;
    pub const ROS_NAMESPACE: u32 = 177;
}

/// Default of `zenoh_connect`: where `tendon-joint rig` listens by default.
pub const DEFAULT_ZENOH_CONNECT: &str = "tcp/127.0.0.1:7447";
/// Default of `max_steps`: the integrator's budget of internal steps per call in the FMU, so that
/// no doStep runs for more than a fraction of a second (a doStep that uses all of it took
/// 0.080-0.093 s on the README's machine: `examples/fmu_budget.py`).
pub const DEFAULT_MAX_STEPS: f64 = 1e5;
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

/// The plant's table, built on first use.
pub fn roles() -> &'static Roles<Role> {
    static TABLE: OnceLock<Roles<Role>> = OnceLock::new();
    TABLE.get_or_init(build)
}

fn n(k: usize) -> u32 {
    k as u32
}

fn build() -> Roles<Role> {
    let mut rows = Rows::default();
    rows.push(
        Row::independent("time", vr::TIME, Role::Time)
            .ty(ty::TIME)
            .doc("Simulation time"),
    );
    inputs(&mut rows);
    outputs(&mut rows);
    model_exchange(&mut rows);
    parameters(&mut rows, &tendon_joint::Params::prototype());
    rig_bridge(&mut rows);
    let dependencies = dependencies_in(&rows);
    rows.set_dependencies(|_, role| dependencies(role));
    let stretches = rows.vrs(|r| matches!(r, Role::Stretch(_)));
    rows.finish(ModelKind::Plant, stretches)
}

fn inputs(rows: &mut Rows<Role>) {
    for k in 0..N_TENDONS {
        rows.push(
            Row::input(format!("h{}", k + 1), vr::H + n(k), Role::H(k), 0.0)
                .ty(ty::ACTUATOR_POSITION)
                .doc(format!(
                    "Actuator position h_{} of tendon {}: proximal motion away from the joint, a pull is positive (held over a communication step)",
                    k + 1,
                    k + 1
                )),
        );
    }
    for a in 0..3 {
        rows.push(
            Row::input(
                format!("tau_ext_{}", AX[a]),
                vr::TAU_EXT + n(a),
                Role::TauExt(a),
                0.0,
            )
            .ty(ty::TORQUE)
            .doc(format!(
                "External torque on the ball, {} component in the fixed frame F",
                AX[a]
            )),
        );
    }
}

fn outputs(rows: &mut Rows<Role>) {
    let theta_doc = [
        "theta1: rotation about the fixed y axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
        "theta2: rotation about the fixed z axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
        "theta3: roll, rotation about the fixed x axis (R = Rz(theta2) Ry(theta1) Rx(theta3))",
    ];
    for (i, doc) in theta_doc.into_iter().enumerate() {
        rows.push(
            Row::output(format!("theta{}", i + 1), vr::THETA + n(i), Role::Theta(i))
                .ty(ty::ANGLE)
                .doc(doc),
        );
    }
    for a in 0..3 {
        rows.push(
            Row::output(format!("omega_{}", AX[a]), vr::OMEGA + n(a), Role::Omega(a))
                .ty(ty::ANGULAR_VELOCITY_STATE)
                .doc(format!(
                    "Angular velocity of M relative to F, {} component in F (a continuous state of model exchange)",
                    AX[a]
                )),
        );
    }
    for c in 0..4 {
        rows.push(
            Row::output(format!("q_{}", QC[c]), vr::Q + n(c), Role::Q(c))
                .ty(ty::DIMENSIONLESS)
                .min(if c == 0 { 0.0 } else { -1.0 })
                .max(1.0)
                .doc(format!(
                    "Orientation quaternion (w, x, y, z), component {}: unit norm, reported with w >= 0",
                    QC[c]
                )),
        );
    }
    for k in 0..N_TENDONS {
        rows.push(
            Row::output(format!("t{}", k + 1), vr::TENSION + n(k), Role::Tension(k))
                .ty(ty::FORCE)
                .min(0.0)
                .doc(format!(
                    "Tension of tendon {}: k_n max(0, s_n), never negative (a slack tendon carries nothing)",
                    k + 1
                )),
        );
    }
    for k in 0..N_TENDONS {
        rows.push(
            Row::output(format!("L{}", k + 1), vr::ARC + n(k), Role::ArcLength(k))
                .ty(ty::LENGTH)
                .min(0.0)
                .doc(format!(
                    "Arc length of tendon {} on the ball, L_n = r phi_n (eq. 1)",
                    k + 1
                )),
        );
    }
    rows.push(
        Row::output("singularity_margin", vr::SINGULARITY_MARGIN, Role::SingularityMargin)
            .ty(ty::DIMENSIONLESS)
            .min(0.0)
            .max(1.0)
            .doc("min_n sin(phi_n): 0 when a tendon's origin, insertion and the centre are collinear (section II.B)"),
    );
}

/// The locals of model exchange: states, derivatives, event indicators.
fn model_exchange(rows: &mut Rows<Role>) {
    for c in 0..4 {
        rows.push(
            Row::local(format!("x_q_{}", QC[c]), vr::STATE_Q + n(c), Role::StateQ(c))
                .ty(ty::QUATERNION_STATE)
                .doc(format!(
                    "Continuous state of model exchange: quaternion component {} as integrated (not normalised, any sign)",
                    QC[c]
                )),
        );
    }
    for k in 0..N_STATES {
        let (state, ty, state_vr) = if k < 4 {
            (format!("x_q_{}", QC[k]), ty::RATE, vr::STATE_Q + n(k))
        } else {
            (
                format!("omega_{}", AX[k - 4]),
                ty::ANGULAR_ACCELERATION,
                vr::OMEGA + n(k - 4),
            )
        };
        rows.push(
            Row::local(format!("der({state})"), vr::DER + n(k), Role::Derivative(k))
                .ty(ty)
                .derivative_of(state_vr)
                .doc(format!(
                    "Time derivative of the continuous state {state} (eq. 7 and dq/dt = 0.5 (0, omega) q)"
                )),
        );
    }
    for k in 0..N_TENDONS {
        rows.push(
            Row::local(format!("s{}", k + 1), vr::STRETCH + n(k), Role::Stretch(k))
                .ty(ty::LENGTH)
                .doc(format!(
                    "Stretch of tendon {}: s_n = h_n - (L0_n - L_n); the tendon is slack when s_n < 0 (event indicator)",
                    k + 1
                )),
        );
    }
}

fn parameters(rows: &mut Rows<Role>, p: &tendon_joint::Params) {
    let layout = &p.layout;
    assert_eq!(
        layout.len(),
        N_TENDONS,
        "the prototype layout must have {N_TENDONS} tendons"
    );
    rows.push(
        Row::parameter("r", vr::R, Role::Radius, layout.radius())
            .ty(ty::LENGTH)
            .min(0.0)
            .doc("Ball radius r (> 0); every O_n and I_n lies on the sphere of this radius"),
    );
    let points = [
        (
            "O",
            vr::ORIGIN,
            Role::Origin as fn(usize, usize) -> Role,
            layout.origins(),
            "Origin",
            "on the socket",
            "F",
        ),
        (
            "I",
            vr::INSERTION,
            Role::Insertion,
            layout.insertions(),
            "Insertion",
            "on the ball",
            "M",
        ),
    ];
    for (letter, base, role, at, what, on, frame) in points {
        for k in 0..N_TENDONS {
            for a in 0..3 {
                rows.push(
                    Row::parameter(
                        format!("{letter}{}_{}", k + 1, AX[a]),
                        base + n(3 * k + a),
                        role(k, a),
                        at[k][a],
                    )
                    .ty(ty::LENGTH)
                    .doc(format!(
                        "{what} {letter}_{} of tendon {} {on}, {} coordinate in {frame}",
                        k + 1,
                        k + 1,
                        AX[a]
                    )),
                );
            }
        }
    }
    rows.push(
        Row::parameter("EA", vr::EA, Role::Ea, p.ea)
            .ty(ty::FORCE)
            .min(0.0)
            .doc("Axial stiffness E*A of a tendon; k_n = EA / (L_route + L0_n - h_n)"),
    );
    rows.push(
        Row::parameter("L_route", vr::L_ROUTE, Role::LRoute, p.l_route)
            .ty(ty::LENGTH)
            .min(0.0)
            .doc("Route length of a tendon from its actuator to its origin O_n"),
    );
    for k in 0..N_TENDONS {
        rows.push(
            Row::parameter(
                format!("h0_{}", k + 1),
                vr::H0 + n(k),
                Role::ActuatorOffset(k),
                p.actuator_offset(k),
            )
            .ty(ty::LENGTH)
            .doc(format!(
                "Actuator zero offset h0_{} of tendon {}: the model sees the actuator at h_{} + h0_{} (eq. 2), because an encoder's zero is never exactly at the tendon's rest length; tendon-joint calibrate estimates it",
                k + 1,
                k + 1,
                k + 1,
                k + 1
            )),
        );
    }
    let registrations = [
        (
            "base",
            vr::REG_BASE,
            Role::RegistrationBase as fn(usize) -> Role,
            p.registration.base,
            "A, the rotation from F to the tracker's base frame",
        ),
        (
            "marker",
            vr::REG_MARKER,
            Role::RegistrationMarker,
            p.registration.marker,
            "B, the rotation from the tracker's marker frame to M",
        ),
    ];
    for (which, base, role, at, what) in registrations {
        for a in 0..3 {
            rows.push(
                Row::parameter(format!("reg_{which}_{}", AX[a]), base + n(a), role(a), at[a])
                    .ty(ty::ANGLE)
                    .doc(format!(
                        "Tracker registration, {} component of the rotation vector (axis times angle, at most pi) of {what}: the tracker reports A R B for the joint's R. Shadow mode's twin/residual compares measured/joint with A R B; the outputs stay in F and M. tendon-joint calibrate --registration estimates it",
                        AX[a]
                    )),
            );
        }
    }
    for (e, (i, j, s)) in J_ENTRIES.into_iter().enumerate() {
        rows.push(
            Row::parameter(format!("J_{s}"), vr::J + n(e), Role::Inertia(i, j), p.inertia[(i, j)])
                .ty(ty::MOMENT_OF_INERTIA)
                .min_opt((i == j).then_some(0.0))
                .doc(format!(
                    "Entry ({}, {}) of J_M, the inertia of ball and link about the centre in M (symmetric: J_M({}, {}) is the same)",
                    AX[i], AX[j], AX[j], AX[i]
                )),
        );
    }
    for a in 0..3 {
        rows.push(
            Row::parameter(
                format!("B_{}", AX[a]),
                vr::B + n(a),
                Role::Damping(a),
                p.damping[a],
            )
            .ty(ty::ROTATIONAL_DAMPING)
            .min(0.0)
            .doc(format!(
                "Viscous damping about the fixed {} axis (diagonal of B, in F)",
                AX[a]
            )),
        );
    }
    rows.push(
        Row::parameter("m_link", vr::M_LINK, Role::LinkMass, p.link_mass)
            .ty(ty::MASS)
            .min(0.0)
            .doc("Mass m of the distal link (gravity load tau_g = (R c) x (m g))"),
    );
    for a in 0..3 {
        rows.push(
            Row::parameter(
                format!("c_{}", AX[a]),
                vr::COM + n(a),
                Role::Com(a),
                p.com[a],
            )
            .ty(ty::LENGTH)
            .doc(format!(
                "Centre of mass c of the link, {} coordinate in M",
                AX[a]
            )),
        );
    }
    for a in 0..3 {
        rows.push(
            Row::parameter(
                format!("g_{}", AX[a]),
                vr::GRAVITY + n(a),
                Role::Gravity(a),
                p.gravity[a],
            )
            .ty(ty::ACCELERATION)
            .doc(format!(
                "Gravitational acceleration g, {} component in F",
                AX[a]
            )),
        );
    }
    rows.push(
        Row::flag("gyroscopic", vr::GYROSCOPIC, Role::Gyroscopic, p.gyroscopic)
            .doc("gamma = 1 when true: keep the gyroscopic term omega x (J_F omega); false is the paper's simplification"),
    );
    for i in 0..3 {
        rows.push(
            Row::parameter(
                format!("theta{}_0", i + 1),
                vr::THETA0 + n(i),
                Role::Theta0(i),
                0.0,
            )
            .ty(ty::ANGLE)
            .doc(format!("Initial value of theta{}", i + 1)),
        );
    }
    for a in 0..3 {
        rows.push(
            Row::parameter(
                format!("omega_{}_0", AX[a]),
                vr::OMEGA0 + n(a),
                Role::Omega0(a),
                0.0,
            )
            .ty(ty::ANGULAR_VELOCITY)
            .doc(format!("Initial value of omega_{} (in F)", AX[a])),
        );
    }
    let dimensionless = [
        ("rtol", vr::RTOL, Role::Rtol, p.tolerance.rtol, "Relative tolerance of the co-simulation integrator (replaced by the importer's tolerance when it defines one)"),
        ("atol", vr::ATOL, Role::Atol, p.tolerance.atol, "Absolute tolerance of the co-simulation integrator (on the quaternion and omega states)"),
        ("mu_s", vr::MU_S, Role::FrictionStatic, p.friction.mu_static, "Static friction coefficient of the ball in its socket: it sticks while the other torques stay within mu_s r |net tendon force| (0 = frictionless, the default)"),
        ("mu_k", vr::MU_K, Role::FrictionKinetic, p.friction.mu_kinetic, "Kinetic friction coefficient (<= mu_s): sliding friction torque mu_k r |net tendon force|"),
    ];
    for (name, vr, role, start, doc) in dimensionless {
        rows.push(
            Row::parameter(name, vr, role, start)
                .ty(ty::DIMENSIONLESS)
                .min(0.0)
                .doc(doc),
        );
    }
    rows.push(
        Row::parameter("max_steps", vr::MAX_STEPS, Role::MaxSteps, DEFAULT_MAX_STEPS)
            .ty(ty::DIMENSIONLESS)
            .min(1.0)
            .max(u32::MAX as f64)
            .doc("Work budget of the co-simulation integrator: at most this many internal steps (a whole number) per integration call, one per doStep outside shadow mode; a doStep that needs more is refused with an error naming max_steps, and the state stays where it was"),
    );
}

/// The plant's physical parameters with `p`'s values as their start values, in table order: the
/// geometry, `EA`, `L_route`, the actuator offsets, `J_M`, `B`, the gravity load, `gyroscopic` and
/// friction; not the integrator's tolerances and budget, the initial state or the bridge's
/// settings, which are the experiment's, not the rig's. What a params file sets in the FMU (the
/// start-values JSON and the SSP parameter set `tendon-joint calibrate` writes). Refused when the
/// layout does not have the plant's 4 tendons.
pub fn physical_parameters(p: &tendon_joint::Params) -> Result<Vec<Variable>, String> {
    if p.layout.len() != N_TENDONS {
        return Err(format!(
            "the TendonJoint FMU has {N_TENDONS} tendons; these parameters have {}",
            p.layout.len()
        ));
    }
    let mut rows = Rows::default();
    parameters(&mut rows, p);
    Ok(rows
        .iter()
        .filter(|(_, r)| {
            !matches!(
                r,
                Role::Rtol | Role::Atol | Role::MaxSteps | Role::Theta0(_) | Role::Omega0(_)
            )
        })
        .map(|(v, _)| v.clone())
        .collect())
}

/// The Zenoh rig bridge's parameters and outputs (contracts.md section 5).
fn rig_bridge(rows: &mut Rows<Role>) {
    let strings = [
        ("zenoh_mode", vr::ZENOH_MODE, Role::ZenohMode, "off", "Rig bridge: off (no socket is opened), drive (publish the h inputs on cmd/tendon each doStep and report the rig's measurements) or shadow (follow the rig's measured/tendon stream, ignore the h inputs, publish twin/state and twin/residual); co-simulation only"),
        ("zenoh_connect", vr::ZENOH_CONNECT, Role::ZenohConnect, DEFAULT_ZENOH_CONNECT, "Rig bridge: zenoh endpoints to connect to, comma-separated (e.g. tcp/127.0.0.1:7447, tls/rig.local:7447); empty: those of zenoh_config"),
        ("zenoh_config", vr::ZENOH_CONFIG, Role::ZenohConfig, "", "Rig bridge: path of a standard zenoh JSON5 configuration file (TLS, user/password, ACL); empty: none. Scouting stays off whatever it says"),
        ("rig_id", vr::RIG_ID, Role::RigId, "rig0", "Rig bridge: the rig id <rig> of the keys tendonjoint/<rig>/..."),
        ("zenoh_protocol", vr::ZENOH_PROTOCOL, Role::ZenohProtocol, "native", "Rig bridge: native (the rig protocol's JSON keys tendonjoint/<rig>/...) or ros2 (ROS 2 over Zenoh in rmw_zenoh's wire format, sensor_msgs/msg/JointState: shadow follows tendon_states and joint_states and publishes twin/joint_states and twin/residual, drive publishes tendon_commands; the domain is ROS_DOMAIN_ID of the environment, 0 when unset; docs/protocol.md)"),
        ("ros_namespace", vr::ROS_NAMESPACE, Role::RosNamespace, "", "Rig bridge, zenoh_protocol = ros2: the ROS 2 topics' namespace (/ or /a/b); empty: /<rig_id>"),
    ];
    for (name, vr, role, start, doc) in strings {
        rows.push(Row::text(name, vr, role, start).doc(doc));
    }
    rows.push(
        Row::flag("realtime", vr::REALTIME, Role::Realtime, false)
            .doc("Rig bridge: pace doStep to the wall clock (a step of dt returns no earlier than dt after the previous one)"),
    );
    rows.push(
        Row::parameter("rig_timeout", vr::RIG_TIMEOUT, Role::RigTimeout, DEFAULT_RIG_TIMEOUT)
            .ty(ty::TIME)
            .min(0.0)
            .doc("Rig bridge: how long initialization waits to reach the endpoints, and how long a shadow-mode doStep waits for the rig samples it needs (then it holds the last one, and meas_age shows the gap)"),
    );
    // the rig's values change only at communication points
    for i in 0..3 {
        rows.push(
            Row::output(
                format!("meas_theta{}", i + 1),
                vr::MEAS_THETA + n(i),
                Role::MeasTheta(i),
            )
            .ty(ty::ANGLE)
            .discrete()
            .doc(format!(
                "Rig bridge: theta{} of the latest measured/joint sample (0 before the first)",
                i + 1
            )),
        );
    }
    for k in 0..N_TENDONS {
        rows.push(
            Row::output(
                format!("meas_h{}", k + 1),
                vr::MEAS_H + n(k),
                Role::MeasH(k),
            )
            .ty(ty::ACTUATOR_POSITION)
            .discrete()
            .doc(format!(
                "Rig bridge: h{} of the latest measured/tendon sample (0 before the first)",
                k + 1
            )),
        );
    }
    rows.push(
        Row::output("meas_age", vr::MEAS_AGE, Role::MeasAge)
            .ty(ty::TIME)
            .discrete()
            .doc("Rig bridge: wall-clock seconds since the latest measured sample (either topic) arrived, at the end of the last doStep; since initialization when none has; 0 when zenoh_mode = off"),
    );
    rows.push(
        Row::output("rig_alive", vr::RIG_ALIVE, Role::RigAlive)
            .boolean()
            .discrete()
            .doc("Rig bridge: the rig's liveliness token tendonjoint/<rig>/alive/rig is declared (false when zenoh_mode = off)"),
    );
}

/// (dependencies, initial dependencies) of each role: what an output, derivative or event
/// indicator is computed from, during the run and at initialization.
fn dependencies_in(rows: &Rows<Role>) -> impl Fn(Role) -> (Option<Vec<u32>>, Option<Vec<u32>>) {
    let xq = rows.vrs(|r| matches!(r, Role::StateQ(_)));
    let omega = rows.vrs(|r| matches!(r, Role::Omega(_)));
    let inputs = rows.vrs(|r| matches!(r, Role::H(_) | Role::TauExt(_)));
    let theta0 = rows.vrs(|r| matches!(r, Role::Theta0(_)));
    let omega0 = rows.vrs(|r| matches!(r, Role::Omega0(_)));
    let all_params_but_tol = rows.vrs(|r| {
        matches!(
            r,
            Role::Radius
                | Role::Origin(..)
                | Role::Insertion(..)
                | Role::Ea
                | Role::LRoute
                | Role::ActuatorOffset(_)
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
    });
    let geometry: Vec<Vec<u32>> = (0..N_TENDONS)
        .map(|k| {
            rows.vrs(|r| {
                matches!(r, Role::Radius)
                    || matches!(r, Role::Origin(j, _) | Role::Insertion(j, _) if j == k)
            })
        })
        .collect();
    let geometry_all =
        rows.vrs(|r| matches!(r, Role::Radius | Role::Origin(..) | Role::Insertion(..)));
    let h = rows.vrs(|r| matches!(r, Role::H(_)));
    let ea_lroute = vec![vr::EA, vr::L_ROUTE];
    move |role| {
        let cat = |parts: &[&[u32]]| -> Option<Vec<u32>> {
            let mut v: Vec<u32> = parts.iter().flat_map(|p| p.iter().copied()).collect();
            v.sort_unstable();
            v.dedup();
            Some(v)
        };
        match role {
            Role::Theta(_) | Role::Q(_) => (cat(&[&xq]), cat(&[&theta0])),
            Role::SingularityMargin => (cat(&[&xq]), cat(&[&theta0, &geometry_all])),
            Role::ArcLength(k) => (cat(&[&xq]), cat(&[&theta0, &geometry[k]])),
            Role::Tension(k) => (
                cat(&[&xq, &[h[k]]]),
                cat(&[&theta0, &geometry[k], &ea_lroute, &[h[k], vr::H0 + n(k)]]),
            ),
            Role::Omega(a) => (Some(vec![omega[a]]), cat(&[&omega0])),
            Role::StateQ(_) => (None, cat(&[&theta0])),
            Role::Derivative(k) if k < 4 => (cat(&[&xq, &omega]), cat(&[&theta0, &omega0])),
            Role::Derivative(_) => (
                cat(&[&xq, &omega, &inputs]),
                cat(&[&all_params_but_tol, &inputs]),
            ),
            Role::Stretch(k) => (cat(&[&xq, &[h[k]]]), None),
            // the rig's measurements depend on no input or state of the model
            r if r.is_rig_output() => (Some(vec![]), Some(vec![])),
            _ => (None, None),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{table, Causality, Start, VarType};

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
        assert_eq!(t.by_name("theta1").unwrap().display_unit(), Some("deg"));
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
    fn every_role_is_one_variable() {
        let r = roles();
        for (i, v) in r.table().variables().iter().enumerate() {
            assert_eq!(r.index(r.role(i)), i, "{}", v.name);
        }
    }
}
