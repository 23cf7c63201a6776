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
//! The tendons only see `R I_n`: a rotation of the tracker's marker frame is otherwise the same
//! as a rotation of every insertion and of the centre of mass, and a rotation of its base frame
//! the same as a rotation of every origin and of gravity (with the actuator offsets taking up the
//! rest lengths at home). Two gauges remove those six symmetries:
//! * By default the registration is fixed at the identity: the tracker's base body defines F, its
//!   end-effector body M, and the points are estimated in the tracker's frames.
//! * With the registration among the unknowns ([`Unknown::registration`], `calibrate
//!   --registration`), where every point of a frame and every offset is free, the fit holds those
//!   points' best-fit rotation from their nominal positions at the identity, and the registration
//!   takes up the rotation ([`unknowns::gauged`]); [`in_gauge`] states a truth in that gauge.
//!   Where some of them are fixed, they set the gauge.

pub mod error;
pub mod excite;
pub mod fit;
pub mod recording;
pub mod rig;
pub mod unknowns;

pub use error::CalibrationError;
pub use excite::{excite, ExciteOptions};
pub use fit::{calibrate, CalibrationReport, Estimate, FitOptions};
pub use recording::{
    predict, predict_seen, predict_seen_with, predict_with, record_virtual, whitened_rms,
    CommandSample, Frame, Integration, Recording,
};
pub use rig::{Departure, RigParams};
pub use unknowns::{in_gauge, Tracked, Unknown};
