//! The models one shared library serves, and what they declare of themselves: identifiers,
//! descriptions, capabilities, sizes, the default experiment and the log categories.

/// The model identifier of the plant: name of its shared library and of its FMU.
pub const MODEL_IDENTIFIER: &str = "TendonJoint";
/// The model name of the plant.
pub const MODEL_NAME: &str = "TendonJoint";

/// Description of the plant in both XML files.
pub const MODEL_DESCRIPTION: &str =
    "Tendon-driven 3-DOF spherical joint (ball in socket turned by 4 elastic tendons): \
tendon positions in, angles, angular velocity and tensions out. Co-simulation and model exchange.";

/// Number of tendons the FMUs export.
pub const N_TENDONS: usize = 4;
/// Number of continuous states of model exchange: quaternion (4) and omega (3).
pub const N_STATES: usize = 7;
/// Number of event indicators of model exchange: one stretch per tendon.
pub const N_EVENT_INDICATORS: usize = N_TENDONS;

/// Default experiment (both FMI versions).
pub const DEFAULT_START_TIME: f64 = 0.0;
/// Default experiment stop time, s.
pub const DEFAULT_STOP_TIME: f64 = 10.0;
/// Default experiment step size, s.
pub const DEFAULT_STEP_SIZE: f64 = 1e-3;

/// Log categories the FMU understands: (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logStatusError",
        "Errors: rejected calls, bad values, refused parameters (on unless switched off)",
    ),
    ("logStatusWarning", "Warnings (on unless switched off)"),
    (
        "logEvents",
        "Mode changes, initialization, state get/set, events",
    ),
    ("logCalls", "Every call of an FMI function (verbose)"),
];

/// Which model a table (and an instance) is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// `TendonJoint`, the plant.
    Plant,
    /// `TendonJointController`: open loop (eqs. 9-10) with optional load compensation (eq. 11).
    Controller,
    /// `TendonJointServo`: the visual servo (eq. 12).
    Servo,
    /// `OpticalTracker`: the optical tracker model.
    Tracker,
}

impl ModelKind {
    /// Every model, plant first.
    pub const ALL: [ModelKind; 4] = [
        ModelKind::Plant,
        ModelKind::Controller,
        ModelKind::Servo,
        ModelKind::Tracker,
    ];

    /// The model identifier (and model name): name of the FMU and of its shared library file.
    pub fn identifier(self) -> &'static str {
        match self {
            ModelKind::Plant => MODEL_IDENTIFIER,
            ModelKind::Controller => "TendonJointController",
            ModelKind::Servo => "TendonJointServo",
            ModelKind::Tracker => "OpticalTracker",
        }
    }

    /// The description attribute of the modelDescription.
    pub fn description(self) -> &'static str {
        match self {
            ModelKind::Plant => MODEL_DESCRIPTION,
            ModelKind::Controller => {
                "Open-loop controller of the tendon-driven spherical joint: reference angles in, \
actuator positions out, with minimum pretension t_min (eqs. 9-10) and optional load compensation \
from observed tensions (eq. 11, gain Kg, 0 = off). Co-simulation."
            }
            ModelKind::Servo => {
                "Visual servo of the tendon-driven spherical joint (eq. 12): reference and measured \
angles in, actuator positions out (open-loop command plus a PI correction in tendon space, updated \
once per tracker frame against the reference at the frame's capture time t_meas, or once per \
sample_period when t_meas is not wired). Co-simulation."
            }
            ModelKind::Tracker => {
                "Optical tracker model: true orientation quaternion in, measured angles out, with \
seeded Gaussian noise, a frame rate and a latency; t_capture is the capture time of the frame shown. \
Co-simulation."
            }
        }
    }

    /// Model exchange offered (only the plant).
    pub fn model_exchange(self) -> bool {
        self == ModelKind::Plant
    }

    /// get/set/serialize FMU state supported (only the plant).
    pub fn fmu_state(self) -> bool {
        self == ModelKind::Plant
    }
}
