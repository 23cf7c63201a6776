//! What a call of the integrator did, for benchmarks and for callers that watch the cost.

/// What a step did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepReport {
    /// Accepted internal steps.
    pub accepted: u32,
    /// Rejected internal steps.
    pub rejected: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
}

/// The counts of several calls together.
impl std::ops::AddAssign for StepReport {
    fn add_assign(&mut self, other: StepReport) {
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.evaluations += other.evaluations;
    }
}
