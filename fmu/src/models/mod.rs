//! The models of the library as FMUs, each an [`crate::model::FmuModel`]: the plant, and the
//! controller and sensor models through [`sampled::Sampled`].

pub mod controller;
pub mod plant;
pub mod sampled;
pub mod servo;
pub mod tracker;

/// `TendonJoint`.
pub type Plant = plant::Plant;
/// `TendonJointController`.
pub type Controller = sampled::Sampled<controller::OpenLoopController>;
/// `TendonJointServo`.
pub type Servo = sampled::Sampled<servo::Servo>;
/// `OpticalTracker`.
pub type Tracker = sampled::Sampled<tracker::Tracker>;
