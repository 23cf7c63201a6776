//! `OpticalTracker`: the library's tracker model. It captures a frame once per `1 / rate` and
//! shows the last delivered frame with its capture time `t_capture`.

use super::sampled::{input_refused, refused, Control};
use crate::error::{FmuError, FmuResult};
use crate::values::Values;
use modeldescription::tracker::Role;
use nalgebra::{Quaternion, UnitQuaternion};
use tendon_joint::control::{OpticalTracker, TrackerSpec};

/// The tracker, built from its parameters.
#[derive(Debug)]
pub struct Tracker {
    tracker: Box<OpticalTracker>,
    /// The last delivered angles (zero before the first frame).
    last: [f64; 3],
    /// The capture time of the last delivered frame (one frame period before the start time
    /// before the first frame).
    t_capture: f64,
}

impl Control for Tracker {
    type Role = Role;

    fn build(v: &Values<Role>, start_time: f64) -> FmuResult<Self> {
        let seed = v.of(Role::Seed);
        if !(seed.fract() == 0.0 && (0.0..=9_007_199_254_740_992.0).contains(&seed)) {
            return Err(FmuError::BadSeed(seed));
        }
        let spec = TrackerSpec {
            rate: v.of(Role::Rate),
            latency: v.of(Role::Latency),
            position_error: v.of(Role::PositionError),
            roll_lever_arm: v.of(Role::RollLeverArm),
            tilt_lever_arm: v.of(Role::TiltLeverArm),
            coverage: v.of(Role::Coverage),
        };
        let tracker = OpticalTracker::new(spec, seed as u64).map_err(refused)?;
        Ok(Tracker {
            tracker: Box::new(tracker),
            last: [0.0; 3],
            t_capture: start_time - 1.0 / spec.rate,
        })
    }

    fn sample(&mut self, v: &Values<Role>, time: f64) -> FmuResult {
        let c = [0, 1, 2, 3].map(|i| v.of(Role::QIn(i)));
        let q = Quaternion::new(c[0], c[1], c[2], c[3]);
        let norm = q.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return Err(FmuError::QuaternionRefused { time, q: c });
        }
        // a unit quaternion (the plant's output) is taken as it is: normalising it again would
        // move its last bits, and the measurement would differ from the library's in round-off
        let unit = if (norm - 1.0).abs() <= 4.0 * f64::EPSILON {
            UnitQuaternion::new_unchecked(q)
        } else {
            UnitQuaternion::new_normalize(q)
        };
        self.tracker
            .capture(time, &unit)
            .map_err(|e| input_refused(time, e))?;
        if let Some(m) = self.tracker.deliver(time).last() {
            self.last = m.theta;
            self.t_capture = m.t_capture;
        }
        Ok(())
    }

    /// theta_meas1..3 and t_capture.
    fn outputs(&mut self, _v: &Values<Role>, _time: f64) -> FmuResult<Vec<f64>> {
        Ok(vec![
            self.last[0],
            self.last[1],
            self.last[2],
            self.t_capture,
        ])
    }

    fn output_index(role: Role) -> Option<usize> {
        match role {
            Role::ThetaMeas(j) => Some(j),
            Role::TCapture => Some(3),
            _ => None,
        }
    }
}
