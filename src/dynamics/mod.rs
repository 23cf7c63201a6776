//! Joint dynamics: the physics of motion, stated once (paper eq. 7, generalised as in contract
//! section 3). The integrators that advance a [`State`] in time are [`crate::integrate`]; this
//! module says what they integrate.
//!
//! * [`state`]: the mutable [`State`], the [`Outputs`] observed at it, and [`StepError`];
//! * [`inputs`]: [`Inputs`] held over a step, and [`InputSignal`]s that vary within it;
//! * [`equations`]: the right-hand side of eq. 7 ([`Model::rhs`](crate::model::Model)), outputs,
//!   stretches and energy;
//! * [`jacobian`]: its Jacobian, for the Rosenbrock integrator;
//! * [`friction`]: the ball-socket dry friction `tau_f` (off by default, where nothing of it runs).

pub mod equations;
pub mod friction;
pub mod inputs;
pub mod jacobian;
pub mod state;

pub use inputs::{HermiteInput, InputSignal, Inputs};
pub use state::{Linearisation, Outputs, State, StepError};

use crate::model::Model;
use crate::Vec3;
use state::check_state;

impl Model {
    /// Model exchange: `dy/dt` for `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` at the given
    /// inputs. The rotation uses the normalised q; dq/dt is that of the q given. A state whose
    /// derivatives overflow is refused with the first one that is not finite, named (`domega_x/dt`).
    ///
    /// With dry friction on, this is the sliding right-hand side (the friction along
    /// `omega / |omega|`, or along the breakaway direction at rest; zero while stuck), with no
    /// events: an ODE solver given it chatters where the joint stops (fmpy's CVODE gave up 10 ms
    /// into a run through the FMU, which therefore refuses friction in model exchange). Stick and
    /// slip are handled by [`Model::step`] and [`Model::advance`].
    pub fn derivatives(&self, y: &[f64; 7], inputs: &Inputs) -> Result<[f64; 7], StepError> {
        check_state(y)?;
        let drives = self.drives(inputs)?;
        if self.params.friction.is_on() {
            let omega = Vec3::new(y[4], y[5], y[6]);
            let dir = if omega == Vec3::zeros() {
                match self.breakaway(y, &drives, &inputs.tau_ext) {
                    Some(d) => d,
                    None => return Ok([0.0; 7]),
                }
            } else {
                omega / omega.norm()
            };
            return finite_derivatives(self.rhs_friction(y, &drives, &inputs.tau_ext, &dir));
        }
        finite_derivatives(self.rhs(y, &drives, &inputs.tau_ext))
    }
}

/// `f`, or the error naming its first component that is not finite (a state so far out, such as
/// omega = 1e200 rad/s, that eq. 7 overflows).
fn finite_derivatives(f: [f64; 7]) -> Result<[f64; 7], StepError> {
    match f.iter().position(|v| !v.is_finite()) {
        None => Ok(f),
        Some(i) => Err(StepError::NotFinite {
            name: format!("d{}/dt", state::NAMES[i]),
            value: f[i],
        }),
    }
}
