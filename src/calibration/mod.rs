//! System identification of a rig (feature `calibration`): the twin learns its rig from recorded
//! data, the paper's own main error source being the tendon points ("errors in the supposed origin or
//! insertion location of about 1 mm could dramatically affect the trajectory of the joint, on the
//! order of 20 deg", section III.A) and the unknown initial tensions (the actuator zero offsets).
//!
//! * [`rig`]: [`RigParams`], the model's parameters plus what only a rig has (actuator offsets), and
//!   its files (TOML or JSON), which every command takes with `--params`.
//! * [`recording`]: a [`Recording`] (commands and tracker frames), its CSV layout, and the
//!   simulation of a rig through the same dynamics the FMU runs ([`predict`], [`record_virtual`]).
//! * [`mod@excite`]: a command trajectory that makes the unknowns observable, within the rig's limits
//!   and the force-closure workspace (eqs. 8-10), with pretension so that no tendon goes slack.
//! * [`unknowns`]: the parameter vector of the fit and its map onto [`RigParams`].
//! * [`fit`]: nonlinear least squares of simulated against measured orientation (eq. 7 through
//!   [`Model::step`](crate::Model::step)), with a robust loss, standard errors and an
//!   identifiability analysis ([`calibrate`]).
//!
//! # The gauge
//! The tracker's frames are taken as the joint's: the tracker's base body defines F and its
//! end-effector body defines M (the registration is fixed at the identity, not fitted). A rotation
//! of the marker frame is otherwise indistinguishable from a rotation of every insertion and of the
//! centre of mass together (the tendons only see `R I_n`), and a rotation of the base frame from a
//! rotation of every origin and of gravity: fixing the registration removes those six exact
//! symmetries, and the points are then estimated in the tracker's frames.

pub mod error;
pub mod excite;
pub mod fit;
pub mod recording;
pub mod rig;
pub mod unknowns;

pub use error::CalibrationError;
pub use excite::{excite, ExciteOptions};
pub use fit::{calibrate, CalibrationReport, Estimate, FitOptions};
pub use recording::{predict, record_virtual, CommandSample, Frame, Recording};
pub use rig::{Departure, RigParams};
pub use unknowns::Unknown;
