//! The ground floor: the tendon layout and the orientation conventions, and the tendon kinematics
//! that follow from them alone (paper section II.A, eqs. 1-2 and 4-5). Nothing here knows about
//! stiffness, loads or time.
//!
//! * [`rotation`]: the contract's angles `R = Rz(theta2) Ry(theta1) Rx(theta3)`, quaternions, `E(theta)`;
//! * [`layout`]: the validated geometry `r, O_n, I_n` ([`Layout`]);
//! * [`kinematics`]: arc lengths, actuator positions, moment arms `A`, `P = dh/dtheta`;
//! * [`registration`]: where a tracker's frames sit relative to F and M ([`Registration`]).

pub mod kinematics;
pub mod layout;
pub mod registration;
pub mod rotation;

pub use layout::{Layout, LayoutError, Point};
pub use registration::Registration;
