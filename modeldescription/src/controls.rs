//! What the tables of the controller and sensor models share: their value-reference blocks, the
//! rows several of them have, their parameters as data, and their dependencies.
//!
//! All four models are served by the same shared library; the guid / instantiationToken (a hash of
//! the model's table) selects the model at instantiation. The controllers are co-simulation only
//! and do not support FMU state (`canGetAndSetFMUstate = false`). Parameter start values are the
//! library's defaults ([`tendon_joint::control`]).

use crate::kind::{ModelKind, N_TENDONS};
use crate::table::{Role, Roles, Row, Rows};
use crate::units::{ty, FloatType};
use crate::variable::Causality;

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

/// One parameter of a controller or sensor, named as the library names it.
pub(crate) struct Setting<R> {
    pub name: &'static str,
    pub role: R,
    /// `None` for a quantity the unit definitions do not cover.
    pub ty: Option<FloatType>,
    pub start: f64,
    pub min: Option<f64>,
    pub doc: &'static str,
}

/// The minimum pretension `t_min` of the open-loop command, a parameter of the controller and the
/// servo.
pub(crate) fn t_min<R>(role: R) -> Setting<R> {
    Setting {
        name: "t_min",
        role,
        ty: Some(ty::FORCE),
        start: 5.0,
        min: Some(0.0),
        doc: "Minimum pretension t_min of the open-loop command (eqs. 9-10); the library's scenarios use 5 N",
    }
}

/// The [`Role`] impl of a controller or sensor model's role enum and the model's `roles()`: its
/// table, built by `$build` on first use.
macro_rules! control_roles {
    ($role:ty, $build:ident) => {
        impl $crate::table::Role for $role {
            fn roles() -> &'static $crate::table::Roles<$role> {
                roles()
            }
            fn hash_key(&self, name: &str) -> String {
                $crate::controls::hash_key(self, name)
            }
        }

        /// The model's table, built on first use.
        pub fn roles() -> &'static $crate::table::Roles<$role> {
            static TABLE: std::sync::OnceLock<$crate::table::Roles<$role>> =
                std::sync::OnceLock::new();
            TABLE.get_or_init($build)
        }
    };
}
pub(crate) use control_roles;

/// How a role of a controller or sensor enters the guid hash: the roles with an index and `Time`
/// by their name, every other one (parameters, `t_meas`, `t_capture`) as `Setting("<variable
/// name>")`, which is how the released FMUs' tables named them.
pub(crate) fn hash_key(role: &impl std::fmt::Debug, name: &str) -> String {
    let key = format!("{role:?}");
    if key == "Time" || key.contains('(') {
        key
    } else {
        format!("Setting({name:?})")
    }
}

pub(crate) fn time<R: Role>(rows: &mut Rows<R>, role: R) {
    rows.push(
        Row::independent("time", 0, role)
            .ty(ty::TIME)
            .doc("Simulation time"),
    );
}

pub(crate) fn theta_ref_inputs<R: Role>(rows: &mut Rows<R>, role: fn(usize) -> R) {
    for j in 0..3 {
        rows.push(
            Row::input(
                format!("theta_ref{}", j + 1),
                cvr::THETA_REF + j as u32,
                role(j),
                0.0,
            )
            .ty(ty::ANGLE)
            .doc(format!(
                "Reference angle theta{} (contract section 1)",
                j + 1
            )),
        );
    }
}

pub(crate) fn h_outputs<R: Role>(rows: &mut Rows<R>, role: fn(usize) -> R) {
    for k in 0..N_TENDONS {
        rows.push(
            Row::output(format!("h{}", k + 1), cvr::H + k as u32, role(k))
                .ty(ty::LENGTH)
                .doc(format!(
                    "Commanded actuator position h{} (a pull positive)",
                    k + 1
                )),
        );
    }
}

/// The parameters, at value references from [`cvr::PARAM`] on, in order.
pub(crate) fn settings<R: Role>(rows: &mut Rows<R>, settings: &[Setting<R>]) {
    for (k, s) in settings.iter().enumerate() {
        rows.push(
            Row::parameter(s.name, cvr::PARAM + k as u32, s.role, s.start)
                .ty_opt(s.ty)
                .min_opt(s.min)
                .doc(s.doc),
        );
    }
}

/// The finished table: outputs depend on every input; initial unknowns on every input and
/// parameter.
pub(crate) fn finish<R: Role>(mut rows: Rows<R>, kind: ModelKind) -> Roles<R> {
    let inputs = rows.vrs_where(|v, _| v.causality == Causality::Input);
    let mut init =
        rows.vrs_where(|v, _| matches!(v.causality, Causality::Input | Causality::Parameter));
    init.sort_unstable();
    rows.set_dependencies(|v, _| match v.causality {
        Causality::Output => (Some(inputs.clone()), Some(init.clone())),
        _ => (None, None),
    });
    rows.finish(kind, Vec::new())
}
