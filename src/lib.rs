//! # tendon_joint
//!
//! A model library for the tendon-driven 3-DOF spherical joint of the paper
//! "A tendon-driven spherical joint" (`shared/paper/tendon-driven-spherical-joint.txt`): a ball in a
//! socket, turned by N >= 4 tendons that run along the ball's surface from an origin `O_n` on the
//! socket (fixed frame F) to an insertion `I_n` on the ball (moving frame M).
//!
//! The crate follows the data flow of the design sketch:
//!
//! ```text
//! Layout (r, O_n, I_n) -> Model (layout + parameters, immutable) -> State (q, omega, t) -> step(dt, inputs) -> Outputs
//! ```
//!
//! * [`layout`]: the geometry, validated once ([`Layout`]).
//! * [`rotation`]: the contract's angle convention `R = Rz(theta2) Ry(theta1) Rx(theta3)`, quaternions, `E(theta)`.
//! * [`kinematics`]: arc lengths and actuator positions (eqs. 1-2), moment arms `A`, `P = dh/dtheta` (eqs. 4-5).
//! * [`mechanics`]: unilateral elastic tendons and their torques (normalised eq. 3, eq. 6).
//! * [`statics`]: force closure (eq. 8), minimum pretension (eqs. 9-10), static forward kinematics.
//! * [`model`]: the immutable [`Model`] and its [`Params`].
//! * [`dynamics`]: the equations of motion (eq. 7, generalised), the [`State`] and the integrator.
//!
//! Units are SI everywhere (m, N, rad, s). Angles are radians in every interface.

pub mod analysis;
pub mod control;
pub mod dynamics;
pub mod kinematics;
pub mod layout;
pub mod mechanics;
pub mod model;
pub mod plot;
pub mod rotation;
pub mod scenario;
pub mod statics;

pub use dynamics::{
    HermiteInput, InputSignal, Inputs, Method, Outputs, State, StepError, StepReport,
};
pub use layout::{Layout, LayoutError};
pub use model::{Friction, Model, ModelError, Params, Tolerance};

/// A 3-vector of `f64` (m, rad/s, N.m ... as documented at each use).
pub type Vec3 = nalgebra::Vector3<f64>;
/// A 3x3 matrix of `f64`.
pub type Mat3 = nalgebra::Matrix3<f64>;
