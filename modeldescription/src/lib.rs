//! The variable tables of the FMUs served by the `TendonJoint` library, and the FMI 2.0 / FMI 3.0
//! `modelDescription.xml` generators built from them.
//!
//! There is exactly one table per model ([`ModelKind`]): the plant's ([`plant`], [`table`]) and
//! those of the controller and sensor models ([`controller`], [`servo`], [`tracker`]). A table is
//! data, one [`Row`] a variable, each with its model's own role type saying what the variable
//! means to the runtime. The FMU binary (crate `tendon_joint_fmu`) looks up value references,
//! start values, ranges and roles in it, the XML generators ([`xml::fmi2`], [`xml::fmi3`]) write it
//! out, and the packager (`cargo xtask dist`) writes the documentation from it. The guid /
//! instantiationToken is a hash of the table's content ([`token`]).

pub mod controller;
mod controls;
mod kind;
pub mod plant;
pub mod servo;
mod table;
mod tables;
pub mod token;
pub mod tracker;
mod units;
mod variable;
pub mod xml;

pub use controls::cvr;
pub use kind::{ModelKind, MODEL_DESCRIPTION, MODEL_IDENTIFIER, MODEL_NAME};
pub use plant::{vr, DEFAULT_RIG_TIMEOUT, DEFAULT_ZENOH_CONNECT, J_ENTRIES};
pub use table::{Role, Roles, Row, Rows, Table};
pub use tables::{table, table_by_token, table_of};
pub use token::{fnv1a64, FNV64_BASIS};
pub use units::{ty, FloatType, Unit, DEG_PER_RAD, FLOAT_TYPES, UNITS};
pub use variable::{Causality, Initial, Start, VarType, Variability, Variable};

/// Number of tendons the FMUs export.
pub const N_TENDONS: usize = 4;
/// Number of continuous states of model exchange: quaternion (4) and omega (3).
pub const N_STATES: usize = 7;
/// Number of event indicators of model exchange: one stretch per tendon.
pub const N_EVENT_INDICATORS: usize = N_TENDONS;

/// Default experiment (both FMI versions).
pub const DEFAULT_START_TIME: f64 = 0.0;
/// Default experiment stop time, s.
pub const DEFAULT_STOP_TIME: f64 = 10.0;
/// Default experiment step size, s.
pub const DEFAULT_STEP_SIZE: f64 = 1e-3;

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
