//! Design-time analysis of a tendon layout: the force-closure workspace over SO(3)
//! (paper section II.C, eq. 8), a search over tendon layouts that maximises it (the paper explored
//! layouts "simply by manually altering the tendon layout", section II.C), and the sensitivity of
//! the open-loop trajectory to errors in origins and insertions (section III, "about 1 mm ... on the
//! order of 20 deg").
//!
//! * [`workspace`]: the sampled workspace, its part connected to home, volume fractions, tilt cones
//!   and tilt maps per roll band, optionally restricted to wrench-feasible tensions.
//! * [`optimize`]: a seeded, parallel evolution strategy over origin and insertion placements.
//! * [`sensitivity`]: open-loop runs of a plant whose points are moved by a given error.
//!
//! Every heavy loop runs on all cores with rayon (feature `parallel`; in order without it, with the
//! same results) and reports progress through a callback, so the library draws nothing itself.

mod error;
pub mod optimize;
mod par;
mod random;
pub mod sensitivity;
pub mod workspace;

pub use error::AnalysisError;
pub use par::{no_progress, Progress, Report, Stoppable};
pub use random::SplitMix64;
