//! The analyses' loops run on all cores with rayon when the `parallel` feature is on, and in order
//! on one core without it. Both give the same results: every parallel loop maps and collects in
//! order, or sums integers.

use super::error::AnalysisError;
use std::ops::ControlFlow;

#[cfg(feature = "parallel")]
pub(crate) use rayon::prelude::{
    IndexedParallelIterator, IntoParallelIterator, IntoParallelRefIterator, ParallelIterator,
    ParallelSliceMut,
};

#[cfg(not(feature = "parallel"))]
pub(crate) use serial::{IntoParallelIterator, IntoParallelRefIterator, ParallelSliceMut};

#[cfg(not(feature = "parallel"))]
mod serial {
    /// `into_par_iter` is `into_iter` on one core.
    pub(crate) trait IntoParallelIterator: IntoIterator + Sized {
        fn into_par_iter(self) -> Self::IntoIter {
            self.into_iter()
        }
    }
    impl<I: IntoIterator> IntoParallelIterator for I {}

    /// `par_iter` is `iter` on one core.
    pub(crate) trait IntoParallelRefIterator<T> {
        fn par_iter(&self) -> std::slice::Iter<'_, T>;
    }
    impl<T> IntoParallelRefIterator<T> for [T] {
        fn par_iter(&self) -> std::slice::Iter<'_, T> {
            self.iter()
        }
    }

    /// `par_chunks_mut` is `chunks_mut` on one core.
    pub(crate) trait ParallelSliceMut<T> {
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T>;
    }
    impl<T> ParallelSliceMut<T> for [T] {
        fn par_chunks_mut(&mut self, size: usize) -> std::slice::ChunksMut<'_, T> {
            self.chunks_mut(size)
        }
    }
}

/// What an analysis reports its progress to, from any thread, after each unit of work: a plain
/// `Fn(u64)` (the number of work units just finished), or a [`Stoppable`] one that can also ask
/// the analysis to stop.
pub trait Report: Sync {
    /// `done` work units just finished. `ControlFlow::Break` asks the analysis to stop: it then
    /// finishes no further unit and returns [`AnalysisError::Cancelled`].
    fn report(&self, done: u64) -> ControlFlow<()>;
}

impl<F: Fn(u64) + Sync> Report for F {
    fn report(&self, done: u64) -> ControlFlow<()> {
        self(done);
        ControlFlow::Continue(())
    }
}

/// A progress callback that decides whether the analysis goes on (an interactive caller's
/// interrupt, a deadline).
pub struct Stoppable<F>(pub F);

impl<F: Fn(u64) -> ControlFlow<()> + Sync> Report for Stoppable<F> {
    fn report(&self, done: u64) -> ControlFlow<()> {
        (self.0)(done)
    }
}

/// A progress callback (see [`Report`]).
pub type Progress<'a> = &'a dyn Report;

/// A progress callback that does nothing.
pub fn no_progress(_: u64) {}

/// Reports `done` units to `progress`; `Err(Cancelled)` when it asks to stop.
pub(crate) fn report(progress: Progress, done: u64) -> Result<(), AnalysisError> {
    match progress.report(done) {
        ControlFlow::Continue(()) => Ok(()),
        ControlFlow::Break(()) => Err(AnalysisError::Cancelled),
    }
}
