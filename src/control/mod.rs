//! Controllers and sensors of the paper (sections II.D-E, II.F, III).
//!
//! * [`open_loop`]: the open-loop controller `theta_ref -> h = h_kin + K^-1 t` (eqs. 1-2, 9-10), with
//!   two tension distributions: the paper's minimum pretension ([`Distribution::MinPretension`],
//!   eqs. 9-10) and a bounded, continuous, minimal-norm one ([`Distribution::Bounded`]).
//! * [`load_compensation`]: eq. 11, the open-loop controller refined by observed tensions with a gain
//!   `0 <= Kg < 1`.
//! * [`visual_servo`]: eq. 12, a PI loop in tendon space from a measured orientation `R_vis`, with the
//!   paper's integrator saturation and sign-scheduled integral gain.
//! * [`servo_clock`]: when the servo updates (its own clock, or once per tracker frame) and the
//!   reference it compares a frame with (the one at the frame's capture time).
//! * [`tracker`]: a seeded, reproducible model of the optical tracker (noise, rate, latency).
//! * [`closed_loop`]: the visual servo, tracker and plant simulated together.
//!
//! Frames and units are the contract's: `R` maps M to F, angles `[theta1, theta2, theta3]` in rad
//! (`R = Rz(theta2) Ry(theta1) Rx(theta3)`), actuator positions `h` in m (a pull positive), tensions in
//! N, torques in N.m expressed in F, times in s.

pub mod closed_loop;
pub mod error;
pub mod load_compensation;
pub mod open_loop;
pub mod servo_clock;
pub mod tracker;
pub mod visual_servo;

pub use closed_loop::{run_visual_servo, LoopError, LoopSample};
pub use error::ControlError;
pub use load_compensation::LoadCompensation;
pub use open_loop::{
    bounded_tensions, bounded_tensions_enumerated, Command, Distribution, OpenLoop,
};
pub use servo_clock::ServoClock;
pub use tracker::{Measurement, OpticalTracker, TrackerSpec};
pub use visual_servo::{ServoGains, VisualServo};
