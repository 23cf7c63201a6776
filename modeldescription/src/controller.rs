//! `TendonJointController`: open loop with minimum pretension (eqs. 9-10) and load compensation
//! (eq. 11).

use crate::controls::{self, cvr, Setting};
use crate::kind::{ModelKind, N_TENDONS};
use crate::table::{Roles, Row, Rows};
use crate::units::ty;

/// What a variable of the controller means to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Time,
    /// Input reference angle theta_ref1 .. theta_ref3 (index 0..2).
    ThetaRef(usize),
    /// Input observed tension t_obs_n (eq. 11).
    TObs(usize),
    /// Output commanded actuator position h_n.
    Command(usize),
    /// Parameter `t_min`.
    TMin,
    /// Parameter `Kg`.
    Kg,
}

controls::control_roles!(Role, build);

fn build() -> Roles<Role> {
    let mut rows = Rows::default();
    controls::time(&mut rows, Role::Time);
    controls::theta_ref_inputs(&mut rows, Role::ThetaRef);
    for k in 0..N_TENDONS {
        rows.push(
            Row::input(
                format!("t_obs{}", k + 1),
                cvr::T_OBS + k as u32,
                Role::TObs(k),
                0.0,
            )
            .ty(ty::FORCE)
            .min(0.0)
            .doc(format!(
                "Observed tension of tendon {} (eq. 11; used only when Kg > 0)",
                k + 1
            )),
        );
    }
    controls::h_outputs(&mut rows, Role::Command);
    controls::settings(
        &mut rows,
        &[
            controls::t_min(Role::TMin),
            Setting {
                name: "Kg",
                role: Role::Kg,
                ty: Some(ty::DIMENSIONLESS),
                start: 0.0,
                min: Some(0.0),
                doc: "Load-compensation gain of eq. 11, 0 <= Kg < 1 (0 = off: pure open loop)",
            },
        ],
    );
    controls::finish(rows, ModelKind::Controller)
}
