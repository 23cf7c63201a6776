//! # tendon_joint
//!
//! A model library for the tendon-driven 3-DOF spherical joint of the paper
//! "A tendon-driven spherical joint" (`shared/paper/tendon-driven-spherical-joint.txt`): a ball in a
//! socket, turned by N >= 4 tendons that run along the ball's surface from an origin `O_n` on the
//! socket (fixed frame F) to an insertion `I_n` on the ball (moving frame M). The physics only:
//! the command-line tool, the FMUs and the Zenoh bridge are other crates of the workspace.
//!
//! Data flows one way, and every module imports only from the ones above it in this list:
//!
//! ```text
//! Layout (r, O_n, I_n) -> Model (layout + parameters, immutable) -> State (q, omega, t) -> step(dt, inputs) -> Outputs
//! ```
//!
//! * [`geometry`]: the validated [`Layout`], the contract's angle convention
//!   `R = Rz(theta2) Ry(theta1) Rx(theta3)`, and the tendon kinematics (eqs. 1-2, 4-5).
//! * [`mechanics`]: unilateral elastic tendons and their torques (normalised eq. 3, eq. 6).
//! * [`statics`]: force closure (eq. 8) and minimum pretension (eqs. 9-10).
//! * [`model`]: the immutable [`Model`], its [`Params`] and options.
//! * [`equilibrium`]: static forward kinematics.
//! * [`dynamics`]: the [`State`], the inputs and the equations of motion (eq. 7, generalised),
//!   with ball-socket friction.
//! * [`integrate`]: [`Model::step`] and [`Model::advance`], the integrators.
//! * [`scenario`]: the paper's open-loop runs.
//! * [`control`]: the controllers (eqs. 9-12) and the tracker, and their closed loop.
//! * [`analysis`]: workspace maps, layout optimisation, sensitivity.
//! * `files` (feature `files`): layout files in TOML and JSON.
//! * `calibration` (feature `calibration`): the rig's parameters identified from its recordings.
//!
//! Units are SI everywhere (m, N, rad, s). Angles are radians in every interface.
//!
//! Features: `files` (layout files: toml, serde_json), `calibration` (levenberg-marquardt; it
//! turns on `files`) and `parallel` (the analyses, and the calibration's Jacobians, on all cores:
//! rayon). All three are off by default; the results do not depend on `parallel`.

pub mod geometry;

pub mod mechanics;

pub mod statics;

pub mod model;

pub mod equilibrium;

pub mod dynamics;

pub mod integrate;

pub mod scenario;

pub mod control;

pub mod analysis;

#[cfg(feature = "files")]
pub mod files;

#[cfg(feature = "calibration")]
pub mod calibration;

pub use dynamics::{HermiteInput, InputSignal, Inputs, Linearisation, Outputs, State, StepError};
pub use geometry::{Layout, LayoutError};
pub use integrate::{FixedPlan, StepReport};
pub use model::{Friction, Method, Model, ModelError, Params, Tolerance};

/// A 3-vector of `f64` (m, rad/s, N.m ... as documented at each use).
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix of `f64`.
pub type Mat3 = nalgebra::Matrix3<f64>;
