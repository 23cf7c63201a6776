//! `TendonJoint`: the tendon-driven spherical joint ([`tendon_joint`]) and its controller and
//! sensor models as FMUs.
//!
//! One shared library exports every FMI 2.0 function (`fmi2*`, [`fmi2`]) and every FMI 3.0 function
//! (`fmi3*`, [`fmi3`]); both are thin wrappers over [`instance::Fmu`], the instance of one model.
//! The guid / instantiationToken given at instantiation selects the model ([`ffi::model_of`]):
//! the plant `TendonJoint` (co-simulation and model exchange, with FMU state), or
//! `TendonJointController`, `TendonJointServo`, `OpticalTracker` (co-simulation only, without FMU
//! state). `cargo xtask dist` packs the library into each FMU under that FMU's model identifier.
//!
//! The layers, each importing only those below it:
//! * [`status`], [`error`]: modes, statuses, and every error of the crate;
//! * [`machine`] (which call is allowed in which mode, as a table), [`log`], [`values`];
//! * [`state_format`], [`model`] (the [`model::FmuModel`] trait every model implements);
//! * [`instance`]: `Instance<M: FmuModel>`, the state machine, logging and value store;
//! * [`models`] (the plant with its optional rig bridge, [`rig`]; the controllers);
//! * [`ffi`], [`fmi2`], [`fmi3`]: the C boundary.
//!
//! Each instance carries all its state; there are no globals (the variable tables of
//! [`modeldescription`] are immutable), so instances can run in parallel threads.

// The library is named after the model identifier, as FMI requires.
#![allow(non_snake_case)]

pub mod error;
pub mod ffi;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod log;
pub mod machine;
pub mod model;
pub mod models;
pub mod rig;
pub mod state_format;
pub mod status;
pub mod values;

/// Re-exported for tests and tools: the variable table.
pub use modeldescription::table;
