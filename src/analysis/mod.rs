//! Design-time analysis of a tendon layout (issue 5): the force-closure workspace over SO(3)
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
//! Every heavy loop runs on all cores with rayon and reports progress through a callback, so the
//! library does not draw anything itself.

pub mod optimize;
pub mod sensitivity;
pub mod workspace;

/// A small, fast, seeded random number generator (SplitMix64, Steele, Lea and Flood 2014):
/// reproducible on every platform, which is all the analysis needs.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A progress callback: called with the number of work units just finished (from any thread).
pub type Progress<'a> = &'a (dyn Fn(u64) + Sync);

/// A progress callback that does nothing.
pub fn no_progress(_: u64) {}
