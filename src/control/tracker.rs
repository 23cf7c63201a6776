//! A model of the optical tracker (paper sections II.F and III; a MicronTracker): noisy angle
//! measurements at a fixed frame rate, delivered after a latency, seeded and reproducible.
//!
//! # Noise, derived from the paper
//! The tracker's position error is at most `delta_p = 0.25 mm` per target (section II.F). A rotation
//! `delta_theta` about an axis moves a target at distance `d` from that axis by `d delta_theta`, so a
//! position error `delta_p` reads as an angle error `delta_p / d`. The joint's rotation `R_vis` is the
//! relative rotation between two tracked bodies, the base and the end effector (section II.E), whose
//! errors are independent: they add in quadrature, a factor `sqrt(2)`. Hence the bound on angle
//! error about an axis is `b = sqrt(2) delta_p / d`:
//!
//! * theta3 (roll, about x): the furthest target is about `d3 = 19 mm` from the x axis (section III),
//!   `b3 = sqrt(2) 0.25 / 19 = 0.0186 rad = 1.07 deg`, the paper's "errors on the order of +/-1 deg".
//! * theta1, theta2 (about y and z): the paper states `+/-0.24 deg` but not the lever arm; the same
//!   formula gives the implied lever arm `d12 = sqrt(2) 0.25 mm / 0.24 deg = 84.4 mm`
//!   ([`TrackerSpec::paper`] uses it, so `b1 = b2 = 0.24 deg`).
//!
//! The error of each angle in each frame is drawn independently from a normal distribution with
//! `sigma = b / coverage`; the default `coverage = 2` reads the paper's "maximum error" as the 95 %
//! interval (an assumption: a Gaussian has no maximum). The noise is added to the angles
//! `[theta1, theta2, theta3]` of the true orientation (contract convention, rad), and `R_vis` is rebuilt
//! from the noisy angles.
//!
//! # Timing
//! Frames are due at `t_k = k / rate` (s); frame k is captured at the first call of
//! [`OpticalTracker::capture`] at or after `t_k`, shows the pose at that instant `t_c` (`t_c = t_k`
//! when the simulation step divides the frame period) and becomes available at `t_c + latency`: a
//! frame delivered at `t` describes the pose at `t - latency`, and the servo must compare it with the
//! reference at `t_c` ([`crate::control::closed_loop`] does). The paper gives neither rate nor
//! latency; the defaults are 20 Hz and no latency (assumptions). Measured on the frictionless model
//! (`tests/control.rs`): with the paper's Kp = 0.95 at 20 Hz the visual servo converges for
//! latencies up to about 10 ms and limit-cycles from about 20 ms, because the lightly damped joint
//! has not settled when the next frame is taken.
//!
//! # Randomness
//! A self-contained xoshiro256++ generator (Blackman & Vigna) seeded through SplitMix64, with
//! Box-Muller normals: the same seed gives the same stream on every platform, with no dependency.

use super::error::{period_index, ControlError};
use crate::geometry::rotation::{angles_from_quaternion, quaternion_from_angles};
use nalgebra::UnitQuaternion;
use std::collections::VecDeque;

/// Parameters of the tracker (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerSpec {
    /// Frame rate (Hz), finite and > 0.
    pub rate: f64,
    /// Delay from capture to delivery (s), finite and >= 0.
    pub latency: f64,
    /// Position error bound of one target (m), finite and >= 0 (0: a perfect tracker).
    pub position_error: f64,
    /// Distance of the furthest target from the x axis (m): the lever arm of theta3, > 0.
    pub roll_lever_arm: f64,
    /// Lever arm of theta1 and theta2 (m), > 0.
    pub tilt_lever_arm: f64,
    /// How many standard deviations the error bound is (dimensionless), > 0.
    pub coverage: f64,
}

/// The paper's target position error (m), section II.F.
pub const PAPER_POSITION_ERROR: f64 = 0.25e-3;
/// The paper's furthest target distance from the x axis (m), section III.
pub const PAPER_ROLL_LEVER_ARM: f64 = 19e-3;
/// The paper's theta1/theta2 error bound (rad), section II.F.
pub const PAPER_TILT_BOUND: f64 = 0.24 * std::f64::consts::PI / 180.0;

impl TrackerSpec {
    /// The paper's tracker: 0.25 mm, 19 mm roll lever arm, the tilt lever arm implied by its 0.24 deg,
    /// coverage 2; rate 20 Hz and no latency (assumed; the paper gives neither).
    pub fn paper() -> TrackerSpec {
        TrackerSpec {
            rate: 20.0,
            latency: 0.0,
            position_error: PAPER_POSITION_ERROR,
            roll_lever_arm: PAPER_ROLL_LEVER_ARM,
            tilt_lever_arm: std::f64::consts::SQRT_2 * PAPER_POSITION_ERROR / PAPER_TILT_BOUND,
            coverage: 2.0,
        }
    }

    /// The error bounds `b = sqrt(2) delta_p / d` of `[theta1, theta2, theta3]` (rad).
    pub fn angle_bounds(&self) -> [f64; 3] {
        let k = std::f64::consts::SQRT_2 * self.position_error;
        [
            k / self.tilt_lever_arm,
            k / self.tilt_lever_arm,
            k / self.roll_lever_arm,
        ]
    }

    /// The standard deviations `b / coverage` of the angle errors (rad).
    pub fn angle_sigmas(&self) -> [f64; 3] {
        self.angle_bounds().map(|b| b / self.coverage)
    }

    /// Checks every parameter, naming the one at fault.
    pub fn validate(&self) -> Result<(), ControlError> {
        let checks = [
            (
                "rate",
                self.rate,
                self.rate > 0.0,
                "must be finite and > 0 Hz",
            ),
            (
                "latency",
                self.latency,
                self.latency >= 0.0,
                "must be finite and >= 0 s",
            ),
            (
                "position_error",
                self.position_error,
                self.position_error >= 0.0,
                "must be finite and >= 0 m",
            ),
            (
                "roll_lever_arm",
                self.roll_lever_arm,
                self.roll_lever_arm > 0.0,
                "must be finite and > 0 m",
            ),
            (
                "tilt_lever_arm",
                self.tilt_lever_arm,
                self.tilt_lever_arm > 0.0,
                "must be finite and > 0 m",
            ),
            (
                "coverage",
                self.coverage,
                self.coverage > 0.0,
                "must be finite and > 0",
            ),
        ];
        for (name, v, ok, reason) in checks {
            if !(v.is_finite() && ok) {
                return Err(ControlError::bad(name, v, reason));
            }
        }
        Ok(())
    }
}

/// One tracker frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Frame number k (from 0).
    pub seq: u64,
    /// Capture time (s): the instant whose pose the frame shows, the first call of
    /// [`OpticalTracker::capture`] at or after the frame's due time `k / rate`.
    pub t_capture: f64,
    /// Delivery time `t_capture + latency` (s).
    pub t_available: f64,
    /// Measured angles `[theta1, theta2, theta3]` (rad).
    pub theta: [f64; 3],
    /// `R_vis` as a unit quaternion (M to F, `w >= 0`).
    pub q: UnitQuaternion<f64>,
}

/// The tracker: a seeded noise stream, a frame clock and a delivery queue.
#[derive(Debug, Clone)]
pub struct OpticalTracker {
    spec: TrackerSpec,
    sigma: [f64; 3],
    rng: Xoshiro256pp,
    next_frame: u64,
    queue: VecDeque<Measurement>,
}

impl OpticalTracker {
    /// A tracker with parameters `spec` and noise seed `seed`.
    pub fn new(spec: TrackerSpec, seed: u64) -> Result<OpticalTracker, ControlError> {
        spec.validate()?;
        Ok(OpticalTracker {
            sigma: spec.angle_sigmas(),
            spec,
            rng: Xoshiro256pp::seed_from_u64(seed),
            next_frame: 0,
            queue: VecDeque::new(),
        })
    }

    /// The parameters.
    pub fn spec(&self) -> &TrackerSpec {
        &self.spec
    }

    /// The capture time of the next frame (s).
    pub fn next_capture_time(&self) -> f64 {
        self.next_frame as f64 / self.spec.rate
    }

    /// A noisy measurement of `q_true`, without timing (advances the noise stream).
    pub fn measure(&mut self, q_true: &UnitQuaternion<f64>) -> ([f64; 3], UnitQuaternion<f64>) {
        let mut theta = angles_from_quaternion(q_true);
        for (th, s) in theta.iter_mut().zip(self.sigma) {
            *th += s * self.rng.normal();
        }
        (theta, quaternion_from_angles(theta))
    }

    /// Offers the true orientation `q_true` at simulation time `time` (s). If a frame is due
    /// (`time >= next capture time`, within 1e-9 of a period) it is captured with `q_true`, stamped
    /// `t_capture = time` (the pose it shows) and `t_available = time + latency`, and queued for delivery;
    /// returns whether a frame was captured. Call it at least once per frame period: if several frames
    /// are overdue, only one is captured (at the first due time) and the others are skipped.
    pub fn capture(
        &mut self,
        time: f64,
        q_true: &UnitQuaternion<f64>,
    ) -> Result<bool, ControlError> {
        if !time.is_finite() {
            return Err(ControlError::NotFinite {
                name: "time".into(),
                value: time,
            });
        }
        let period = 1.0 / self.spec.rate;
        let due = self.next_capture_time();
        if time < due - 1e-9 * period {
            return Ok(false);
        }
        let k_now = period_index(
            (time + 1e-9 * period) * self.spec.rate,
            time,
            "tracker's frame clock",
            period,
        )?;
        let (theta, q) = self.measure(q_true);
        // the frame shows `q_true`, the pose at `time`: stamp it with that instant (which is the
        // due time when the caller's step divides the frame period), so that a frame delivered at
        // `t` describes the pose at `t - latency` and the servo compares it with the reference then
        self.queue.push_back(Measurement {
            seq: self.next_frame,
            t_capture: time,
            t_available: time + self.spec.latency,
            theta,
            q,
        });
        // next frame strictly after `time`
        self.next_frame = k_now.max(self.next_frame) + 1;
        Ok(true)
    }

    /// The frames delivered by `time` (s), oldest first, removed from the queue.
    pub fn deliver(&mut self, time: f64) -> Vec<Measurement> {
        let mut out = Vec::new();
        let period = 1.0 / self.spec.rate;
        while let Some(m) = self.queue.front() {
            if m.t_available <= time + 1e-9 * period {
                out.extend(self.queue.pop_front());
            } else {
                break;
            }
        }
        out
    }
}

/// SplitMix64 (Steele, Lea & Flood): expands a 64-bit seed into generator state.
fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// xoshiro256++ 1.0 (Blackman & Vigna), with Box-Muller normals (the second of each pair is kept).
#[derive(Debug, Clone)]
pub struct Xoshiro256pp {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Xoshiro256pp {
    /// The generator seeded from `seed` through SplitMix64.
    pub fn seed_from_u64(seed: u64) -> Xoshiro256pp {
        let mut x = seed;
        Xoshiro256pp {
            s: [
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
            ],
            spare: None,
        }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform on (0, 1] (53 bits; never 0, so `ln` is finite).
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = self.uniform();
        let u2 = self.uniform();
        let r = (-2.0 * u1.ln()).sqrt();
        let a = 2.0 * std::f64::consts::PI * u2;
        self.spare = Some(r * a.sin());
        r * a.cos()
    }
}
