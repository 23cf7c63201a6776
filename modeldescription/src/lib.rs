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
//!
//! [`mjcf`] describes the same joint to MuJoCo: an MJCF model to include in a MuJoCo robot.

pub mod controller;
mod controls;
mod kind;
pub mod mjcf;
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
pub use kind::{
    ModelKind, DEFAULT_START_TIME, DEFAULT_STEP_SIZE, DEFAULT_STOP_TIME, LOG_CATEGORIES,
    MODEL_DESCRIPTION, MODEL_IDENTIFIER, MODEL_NAME, N_EVENT_INDICATORS, N_STATES, N_TENDONS,
};
pub use plant::{vr, DEFAULT_MAX_STEPS, DEFAULT_RIG_TIMEOUT, DEFAULT_ZENOH_CONNECT, J_ENTRIES};
pub use table::{Role, Roles, Row, Rows, Table};
pub use tables::{table, table_by_token, table_of};
pub use token::{fnv1a64, FNV64_BASIS};
pub use units::{ty, FloatType, Unit, DEG_PER_RAD, FLOAT_TYPES, UNITS};
pub use variable::{Causality, Initial, Start, VarType, Variability, Variable};
