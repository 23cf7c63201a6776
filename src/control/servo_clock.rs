//! When the visual servo updates (eq. 12 is a sampled loop), and against which reference: the
//! servo's sample clock and its history of references. The library's closed loop
//! ([`super::closed_loop`]) and the servo FMU both drive the servo through it, so the two cannot
//! differ.
//!
//! Two ways to sample:
//! * on the servo's own clock ([`ServoClock::tick`]): once per `sample_period` from the start,
//!   against the reference at the sample;
//! * frame-triggered ([`ServoClock::record`], [`ServoClock::frame`]): once per new tracker frame,
//!   against the reference at the frame's capture time, so that a late frame is compared with the
//!   reference of the instant it shows. The clock keeps the references it was given (one per
//!   instant) from the one at or before the latest frame's capture time on, and answers with the
//!   recorded sample at the capture time, or the linear interpolation of the samples around it.

use super::error::{period_index, ControlError};
use std::collections::VecDeque;

/// How many references a frame-triggered clock keeps at most: a frame's capture time must still be
/// among them when the frame arrives, i.e. the tracker's latency must be below this many samples
/// (65 s at 1 ms). Older samples are dropped as soon as a frame passes them.
pub const REFERENCE_HISTORY: usize = 1 << 16;

/// The servo's sample clock and reference history.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoClock {
    period: f64,
    start: f64,
    /// Own clock: index of the next sample, at `start + next * period`.
    next: u64,
    /// Frame-triggered: the references by time, oldest first.
    history: VecDeque<(f64, [f64; 3])>,
    /// Frame-triggered: the time of the last reference recorded (-inf: none yet).
    last_sample: f64,
    /// Frame-triggered: the capture time of the last frame (-inf: none yet).
    last_frame: f64,
}

impl ServoClock {
    /// A clock of period `sample_period` (s, the servo's [`super::ServoGains::sample_period`])
    /// starting at `start` (s).
    pub fn new(sample_period: f64, start: f64) -> ServoClock {
        ServoClock {
            period: sample_period,
            start,
            next: 0,
            history: VecDeque::new(),
            last_sample: f64::NEG_INFINITY,
            last_frame: f64::NEG_INFINITY,
        }
    }

    /// Times within this of each other are the same instant.
    fn tolerance(&self) -> f64 {
        1e-9 * self.period
    }

    /// On the servo's own clock: `Some(theta_ref)` when a sample is due at `time` (s), the
    /// reference to update with; `None` between samples. Several overdue samples make one update.
    /// Err for a time beyond the clock's range (2^53 periods from the start).
    pub fn tick(
        &mut self,
        time: f64,
        theta_ref: [f64; 3],
    ) -> Result<Option<[f64; 3]>, ControlError> {
        let due = self.start + self.next as f64 * self.period;
        if time < due - self.tolerance() {
            return Ok(None);
        }
        let k_now = period_index(
            (time - self.start) / self.period + 1e-9,
            time,
            "servo's sample clock",
            self.period,
        )?;
        self.next = k_now.max(self.next) + 1;
        Ok(Some(theta_ref))
    }

    /// Frame-triggered: records the reference `theta_ref` (rad) at `time` (s), once per instant.
    /// Returns false, recording nothing, when `time` is not after the last time recorded.
    pub fn record(&mut self, time: f64, theta_ref: [f64; 3]) -> bool {
        if time <= self.last_sample {
            return false;
        }
        self.last_sample = time;
        if self.history.len() == REFERENCE_HISTORY {
            self.history.pop_front();
        }
        self.history.push_back((time, theta_ref));
        true
    }

    /// Frame-triggered: for a frame captured at `t_capture` (s), the reference to update with when
    /// it is a new frame (captured after the last one, and not before the start), else `None`.
    /// Then forgets the references before the one at or before `t_capture` (capture times only
    /// grow). Err when `t_capture` lies outside the recorded references.
    pub fn frame(&mut self, t_capture: f64) -> Result<Option<[f64; 3]>, ControlError> {
        let tol = self.tolerance();
        let new_frame = t_capture > self.last_frame && t_capture >= self.start - tol;
        let reference = if new_frame {
            Some(self.reference_at(t_capture)?)
        } else {
            None
        };
        while self.history.len() > 1 && self.history[1].0 <= t_capture + tol {
            self.history.pop_front();
        }
        if reference.is_some() {
            self.last_frame = t_capture;
        }
        Ok(reference)
    }

    /// The reference at `t` from the history: the sample at `t`, else the linear interpolation
    /// between the samples around it.
    fn reference_at(&self, t: f64) -> Result<[f64; 3], ControlError> {
        let tol = self.tolerance();
        let i = self.history.partition_point(|(ti, _)| *ti < t - tol);
        let Some(&(t1, r1)) = self.history.get(i) else {
            return Err(ControlError::FrameAfterLatestSample {
                t_capture: t,
                latest: self.history.back().map_or(f64::NAN, |h| h.0),
            });
        };
        if (t1 - t).abs() <= tol {
            return Ok(r1);
        }
        if i == 0 {
            return Err(ControlError::FrameBeforeHistory {
                t_capture: t,
                oldest: t1,
                kept: REFERENCE_HISTORY,
            });
        }
        let (t0, r0) = self.history[i - 1];
        let a = (t - t0) / (t1 - t0);
        Ok([0, 1, 2].map(|j| r0[j] + a * (r1[j] - r0[j])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_clock_samples_once_per_period_and_catches_up_once() {
        let mut c = ServoClock::new(0.05, 0.0);
        let r = [0.1, 0.2, 0.3];
        let due: Vec<bool> = (0..12)
            .map(|k| c.tick(k as f64 * 0.01, r).unwrap().is_some())
            .collect();
        assert_eq!(
            due,
            [true, false, false, false, false, true, false, false, false, false, true, false]
        );
        // three periods overdue: one update, then the next due time is after `time`
        assert!(c.tick(0.26, r).unwrap().is_some());
        assert!(c.tick(0.27, r).unwrap().is_none());
        assert!(c.tick(0.30, r).unwrap().is_some());
        // beyond 2^53 periods the index would not be exact: refused, naming the time
        let e = c.tick(1e300, r).unwrap_err();
        assert!(e.to_string().contains("time = 1e300"), "{e}");
    }

    #[test]
    fn frames_get_the_reference_at_their_capture_time() {
        let mut c = ServoClock::new(0.05, 0.0);
        for k in 0..10 {
            assert!(c.record(k as f64 * 0.01, [k as f64, 0.0, 0.0]));
        }
        assert!(!c.record(0.09, [99.0, 0.0, 0.0]), "one sample per instant");
        assert_eq!(c.frame(0.03).unwrap(), Some([3.0, 0.0, 0.0]));
        // not a new frame: no update
        assert_eq!(c.frame(0.03).unwrap(), None);
        // between samples: interpolated
        let r = c.frame(0.045).unwrap().unwrap();
        assert!((r[0] - 4.5).abs() < 1e-12, "{r:?}");
        // after the latest sample, and (after pruning) before the oldest kept
        assert!(matches!(
            c.frame(0.2),
            Err(ControlError::FrameAfterLatestSample { .. })
        ));
        let mut d = ServoClock::new(0.05, 0.0);
        d.record(0.0, [0.0; 3]);
        d.record(0.01, [1.0, 0.0, 0.0]);
        d.frame(0.01).unwrap();
        assert!(matches!(
            d.frame(0.005),
            Ok(None) // older than the last frame: not a new frame
        ));
        let mut e = ServoClock::new(0.05, 0.0);
        e.record(0.02, [2.0, 0.0, 0.0]);
        assert!(matches!(
            e.frame(0.01),
            Err(ControlError::FrameBeforeHistory { .. })
        ));
        // a capture time before the start is not a frame
        assert_eq!(e.frame(-0.05).unwrap(), None);
    }
}
