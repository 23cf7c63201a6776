//! Load compensation (paper section II.D, eq. 11): the open-loop controller refined by the observed
//! tensions `t_ob`,
//!
//! ```text
//! t_r = P_r(theta)^-1 (Kg P(theta) t_ob - t_min f_e)        (eq. 11)
//! ```
//!
//! i.e. the commanded tensions balance `Kg` times the torque `A(R_ref) t_ob` that the tendons were
//! observed to carry: the command's tensions satisfy `A t = Kg A t_ob`, which is the open-loop
//! problem with `load = -Kg A(R_ref) t_ob` (N.m, in F). Under a steady external torque `tau_ext`
//! the observed tendons carry `A t_ob = -tau_ext` at equilibrium, so the command anticipates the
//! fraction Kg of the load and the pose error left by the tendons' stretch shrinks to about
//! `(1 - Kg)` of the uncompensated one.
//!
//! **Stability.** The observed tendon torque is fed back with loop gain `Kg` from one sample to the
//! next. For `Kg < 1` a tension disturbance decays geometrically (factor about Kg per sample, plus
//! the joint's own dynamics); at `Kg = 1` it never decays and for `Kg > 1` it grows, because the
//! controller reproduces tensions produced by inertial forces at full or larger size ("the controller
//! will react to tensions introduced by inertial forces in an overly aggressive manner", section
//! II.D). [`LoadCompensation::new`] therefore refuses `Kg >= 1` ([`ControlError::UnstableLoadGain`]).
//!
//! In continuous time without delay the loop is `tau_cmd = Kg (tau_cmd - K_theta dtheta)` around the
//! joint `J dtheta'' + B dtheta' = tau_cmd - K_theta dtheta`, i.e. `(J s^2 + B s)(1 - Kg) + K_theta = 0`:
//! stable for `Kg < 1`, a real positive root for `Kg > 1`. A sampled controller adds the sample
//! delay `T`; to first order (`e^{-sT} ~ 1 - sT`, Routh-Hurwitz on the cubic) stability then needs
//!
//! ```text
//! T < B (1 - Kg)^2 / (Kg K_theta)
//! ```
//!
//! so `Kg < 1` is necessary, not sufficient. Measured on the weightless prototype at 5 N
//! pretension (`tests/control.rs`; `K_theta` about 4.6 N.m/rad, B = 2e-3 N.m.s/rad): at T = 0.1 ms
//! Kg = 0.3 and 0.5 settle with the error shrunk to 0.698 and 0.497 of the uncompensated one
//! (prediction `1 - Kg`), Kg = 0.5 is marginal at T = 0.25 ms (bound 0.22 ms) and oscillates at 1 ms,
//! Kg = 0.8 oscillates at 0.1 ms (bound 0.02 ms), Kg = 1.2 runs away within 10 ms.
//!
//! Either distribution of [`OpenLoop`] can be used; with [`crate::control::Distribution::MinPretension`]
//! this is exactly eq. 11.

use super::error::{check_finite, ControlError};
use super::open_loop::{Command, OpenLoop};
use crate::geometry::kinematics::moment_arms;
use crate::geometry::rotation::rotation_from_angles;
use crate::Model;
use nalgebra::DVector;

/// The load-compensating controller of eq. 11.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadCompensation {
    open_loop: OpenLoop,
    kg: f64,
}

impl LoadCompensation {
    /// `open_loop` refined with gain `kg` (dimensionless), `0 <= kg < 1`.
    pub fn new(open_loop: OpenLoop, kg: f64) -> Result<LoadCompensation, ControlError> {
        if !kg.is_finite() {
            return Err(ControlError::bad("Kg", kg, "must be finite"));
        }
        if kg < 0.0 {
            return Err(ControlError::bad(
                "Kg",
                kg,
                "must be >= 0: a negative gain adds the observed load instead of compensating it",
            ));
        }
        if kg >= 1.0 {
            return Err(ControlError::UnstableLoadGain(kg));
        }
        Ok(LoadCompensation { open_loop, kg })
    }

    /// The gain Kg.
    pub fn kg(&self) -> f64 {
        self.kg
    }

    /// The open-loop part.
    pub fn open_loop(&self) -> &OpenLoop {
        &self.open_loop
    }

    /// The command for reference angles `theta_ref` (rad) given the observed tensions `t_obs` (N,
    /// length N, each finite and >= 0): eq. 11, then `h = h_kin + K^-1 t` (eq. 10).
    pub fn command(
        &self,
        model: &Model,
        theta_ref: [f64; 3],
        t_obs: &[f64],
    ) -> Result<Command, ControlError> {
        let n = model.n_tendons();
        if t_obs.len() != n {
            return Err(ControlError::WrongLength {
                name: "t_obs".into(),
                expected: n,
                got: t_obs.len(),
            });
        }
        check_finite("t_obs", t_obs)?;
        if let Some((i, v)) = t_obs.iter().enumerate().find(|(_, v)| **v < 0.0) {
            return Err(ControlError::bad(
                &format!("t_obs{}", i + 1),
                *v,
                "an observed tension must be >= 0 N (tendons never push)",
            ));
        }
        check_finite("theta_ref", &theta_ref)?;
        let rot = rotation_from_angles(theta_ref);
        let a = moment_arms(model.layout(), &rot);
        let load = -(a * DVector::from_column_slice(t_obs)) * self.kg;
        self.open_loop.command(model, theta_ref, &load)
    }
}
