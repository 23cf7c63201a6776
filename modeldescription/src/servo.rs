//! `TendonJointServo`: the visual servo (eq. 12).

use crate::controls::{self, cvr, Setting};
use crate::kind::ModelKind;
use crate::table::{Roles, Row, Rows};
use crate::units::ty;
use tendon_joint::control::ServoGains;

/// What a variable of the servo means to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Time,
    /// Input reference angle theta_ref1 .. theta_ref3 (index 0..2).
    ThetaRef(usize),
    /// Input measured angle theta_meas1 .. theta_meas3 (index 0..2).
    ThetaMeas(usize),
    /// Input `t_meas`: the capture time of `theta_meas`.
    TMeas,
    /// Output commanded actuator position h_n.
    Command(usize),
    /// Parameter `t_min`.
    TMin,
    /// Parameter `Kp`.
    Kp,
    /// Parameter `Ki_neg`.
    KiNeg,
    /// Parameter `Ki_pos`.
    KiPos,
    /// Parameter `integral_min`.
    IntegralMin,
    /// Parameter `integral_max`.
    IntegralMax,
    /// Parameter `sample_period`.
    SamplePeriod,
}

controls::control_roles!(Role, build);

/// The start value of the servo's input `t_meas`, minus the largest double (it stands for
/// -infinity, "no capture time", as the largest double stands for +infinity in `integral_max`):
/// while `t_meas` holds exactly this value (not wired), the servo samples on its own clock, once
/// per `sample_period`; any other value makes it frame-triggered (see `docs/controller-fmus.md`).
pub const T_MEAS_UNWIRED: f64 = -f64::MAX;

fn build() -> Roles<Role> {
    let g = ServoGains::paper();
    let mut rows = Rows::default();
    controls::time(&mut rows, Role::Time);
    controls::theta_ref_inputs(&mut rows, Role::ThetaRef);
    for j in 0..3 {
        rows.push(
            Row::input(
                format!("theta_meas{}", j + 1),
                cvr::THETA_MEAS_IN + j as u32,
                Role::ThetaMeas(j),
                0.0,
            )
            .ty(ty::ANGLE)
            .doc(format!("Measured angle theta{} (from the tracker)", j + 1)),
        );
    }
    rows.push(
        Row::input("t_meas", cvr::T_MEAS, Role::TMeas, T_MEAS_UNWIRED)
            .ty(ty::TIME)
            .doc(
                "Capture time of theta_meas (wire from the tracker's t_capture): the servo then updates \
once per new frame against the reference at this time; left at its start value (minus the largest \
double: not wired) it updates once per sample_period against the current reference",
            ),
    );
    controls::h_outputs(&mut rows, Role::Command);
    let integral_max = if g.integral_max.is_finite() {
        g.integral_max
    } else {
        f64::MAX
    };
    controls::settings(
        &mut rows,
        &[
            controls::t_min(Role::TMin),
            Setting {
                name: "Kp",
                role: Role::Kp,
                ty: Some(ty::DIMENSIONLESS),
                start: g.kp,
                min: Some(0.0),
                doc: "Proportional gain of eq. 12",
            },
            Setting {
                name: "Ki_neg",
                role: Role::KiNeg,
                ty: Some(ty::RATE),
                start: g.ki_neg,
                min: Some(0.0),
                doc: "Integral gain of eq. 12 while the integral is negative",
            },
            Setting {
                name: "Ki_pos",
                role: Role::KiPos,
                ty: Some(ty::RATE),
                start: g.ki_pos,
                min: Some(0.0),
                doc: "Integral gain of eq. 12 while the integral is >= 0",
            },
            Setting {
                name: "integral_min",
                role: Role::IntegralMin,
                ty: None,
                start: g.integral_min,
                min: None,
                doc: "Lower saturation of each tendon's integral, m.s (<= 0)",
            },
            Setting {
                name: "integral_max",
                role: Role::IntegralMax,
                ty: None,
                start: integral_max,
                min: None,
                doc: "Upper saturation of each tendon's integral, m.s (>= 0; the largest double stands for the library's +infinity)",
            },
            Setting {
                name: "sample_period",
                role: Role::SamplePeriod,
                ty: Some(ty::TIME),
                start: g.sample_period,
                min: Some(0.0),
                doc: "Servo sample period: the integral is updated once per period (at t = start + k * sample_period)",
            },
        ],
    );
    controls::finish(rows, ModelKind::Servo)
}
