//! `TendonJointController`: the library's open loop (eqs. 9-10), with load compensation (eq. 11)
//! when Kg > 0.

use super::sampled::{input_refused, nominal_model, open_loop, refused, three, Control};
use crate::error::FmuResult;
use crate::values::Values;
use modeldescription::controller::Role;
use modeldescription::N_TENDONS;
use tendon_joint::control::{LoadCompensation, OpenLoop};
use tendon_joint::{Model, Vec3};

/// The open-loop controller, built from its parameters.
#[derive(Debug)]
pub struct OpenLoopController {
    model: Model,
    open_loop: OpenLoop,
    compensation: Option<LoadCompensation>,
}

impl Control for OpenLoopController {
    type Role = Role;

    fn build(v: &Values<Role>, _start_time: f64) -> FmuResult<Self> {
        let open_loop = open_loop(v.of(Role::TMin))?;
        let kg = v.of(Role::Kg);
        let compensation = if kg == 0.0 {
            None
        } else {
            Some(LoadCompensation::new(open_loop, kg).map_err(refused)?)
        };
        Ok(OpenLoopController {
            model: nominal_model()?,
            open_loop,
            compensation,
        })
    }

    /// h1..h4.
    fn outputs(&mut self, v: &Values<Role>, time: f64) -> FmuResult<Vec<f64>> {
        let theta_ref = three(v, Role::ThetaRef);
        let c = match &self.compensation {
            None => self
                .open_loop
                .command(&self.model, theta_ref, &Vec3::zeros()),
            Some(lc) => {
                let t_obs: Vec<f64> = (0..N_TENDONS).map(|k| v.of(Role::TObs(k))).collect();
                lc.command(&self.model, theta_ref, &t_obs)
            }
        }
        .map_err(|e| input_refused(time, e))?;
        Ok(c.h)
    }

    fn output_index(role: Role) -> Option<usize> {
        match role {
            Role::Command(k) => Some(k),
            _ => None,
        }
    }
}
