//! `OpticalTracker`: the seeded optical tracker model.

use crate::controls::{self, cvr, Setting};
use crate::kind::ModelKind;
use crate::table::{Roles, Row, Rows};
use crate::units::ty;
use tendon_joint::control::TrackerSpec;

/// What a variable of the tracker means to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    Time,
    /// Input true orientation quaternion component, 0 = w .. 3 = z.
    QIn(usize),
    /// Output measured angle theta_meas1 .. theta_meas3 (index 0..2).
    ThetaMeas(usize),
    /// Output `t_capture`: the capture time of the frame `theta_meas` show.
    TCapture,
    /// Parameter `seed`.
    Seed,
    /// Parameter `rate`.
    Rate,
    /// Parameter `latency`.
    Latency,
    /// Parameter `position_error`.
    PositionError,
    /// Parameter `roll_lever_arm`.
    RollLeverArm,
    /// Parameter `tilt_lever_arm`.
    TiltLeverArm,
    /// Parameter `coverage`.
    Coverage,
}

controls::control_roles!(Role, build);

fn build() -> Roles<Role> {
    let s = TrackerSpec::paper();
    let mut rows = Rows::default();
    controls::time(&mut rows, Role::Time);
    for (c, name) in ["w", "x", "y", "z"].into_iter().enumerate() {
        rows.push(
            Row::input(
                format!("q_{name}"),
                cvr::Q_IN + c as u32,
                Role::QIn(c),
                if c == 0 { 1.0 } else { 0.0 },
            )
            .ty(ty::DIMENSIONLESS)
            .doc(format!(
                "True orientation quaternion, component {name} (normalised by the tracker)"
            )),
        );
    }
    for j in 0..3 {
        rows.push(
            Row::output(
                format!("theta_meas{}", j + 1),
                cvr::THETA_MEAS_OUT + j as u32,
                Role::ThetaMeas(j),
            )
            .ty(ty::ANGLE)
            .doc(format!(
                "Measured angle theta{} of the last delivered frame (held between frames)",
                j + 1
            )),
        );
    }
    rows.push(
        Row::output("t_capture", cvr::T_CAPTURE, Role::TCapture)
            .ty(ty::TIME)
            .doc(
                "Capture time of the last delivered frame (the instant its theta_meas show; held between \
frames); before the first frame, one frame period before the start time",
            ),
    );
    let setting = |name, role, ty, start, doc| Setting {
        name,
        role,
        ty: Some(ty),
        start,
        min: Some(0.0),
        doc,
    };
    controls::settings(
        &mut rows,
        &[
            setting(
                "seed",
                Role::Seed,
                ty::DIMENSIONLESS,
                0.0,
                "Seed of the tracker's noise (an integer, 0 <= seed <= 2^53)",
            ),
            setting("rate", Role::Rate, ty::RATE, s.rate, "Frame rate, Hz"),
            setting(
                "latency",
                Role::Latency,
                ty::TIME,
                s.latency,
                "Delay from capture to delivery of a frame",
            ),
            setting(
                "position_error",
                Role::PositionError,
                ty::MARKER_LENGTH,
                s.position_error,
                "Marker position error bound",
            ),
            setting(
                "roll_lever_arm",
                Role::RollLeverArm,
                ty::MARKER_LENGTH,
                s.roll_lever_arm,
                "Lever arm of the roll angle (theta3) markers",
            ),
            setting(
                "tilt_lever_arm",
                Role::TiltLeverArm,
                ty::MARKER_LENGTH,
                s.tilt_lever_arm,
                "Lever arm of the tilt angles (theta1, theta2) markers",
            ),
            setting(
                "coverage",
                Role::Coverage,
                ty::DIMENSIONLESS,
                s.coverage,
                "Coverage factor: the angle bound is this many standard deviations",
            ),
        ],
    );
    controls::finish(rows, ModelKind::Tracker)
}
