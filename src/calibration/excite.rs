//! An excitation for calibration: a command trajectory in tendon space that moves the joint through
//! its workspace on all three axes while the pretension varies, so that the unknowns of
//! [`super::unknowns`] show in the tracker's angles.
//!
//! The reference is a multisine per axis (three incommensurate frequencies each, seeded phases,
//! weights summing to 1, so `|theta_i| <= amplitude_i`), faded in and out over `ramp` seconds so
//! that the rig starts and ends at rest at home. Each sample is the open-loop command of eqs. 1-2,
//! 9-10 with the minimum tension `t_min(t)` swept between two levels (co-contraction: the poses
//! stay, the tensions change, which separates the stiffness from the geometry) and the nominal
//! gravity torque balanced at the reference pose. Every sample must be inside the force-closure
//! workspace (eq. 8: the pretension problem is feasible there) and within the rig's position and
//! rate limits; a trajectory that is not is refused with the limit, the tendon and the time, never
//! clamped.

use super::error::CalibrationError;
use super::recording::CommandSample;
use crate::control::open_loop::{Distribution, OpenLoop};
use crate::control::tracker::Xoshiro256pp;
use crate::geometry::rotation::rotation_from_angles;
use crate::Model;
use std::f64::consts::PI;

/// The reference's frequencies (Hz) per axis: incommensurate, 0.07 to 0.53 Hz (periods from 1.9 s
/// to 14 s, so a 60 s recording sees each several times).
const FREQUENCIES: [[f64; 3]; 3] = [[0.11, 0.29, 0.53], [0.13, 0.31, 0.47], [0.07, 0.23, 0.41]];
/// The weights of the three sines of an axis (they sum to 1).
const WEIGHTS: [f64; 3] = [0.5, 0.3, 0.2];
/// The pretension sweep's frequency (Hz).
const PRETENSION_FREQUENCY: f64 = 0.037;

/// The default amplitude of theta1 and theta2 (deg): with [`DEFAULT_ROLL_DEG`] and 15 to 25 N,
/// the largest h stays 12 % inside the virtual rig's 10 mm limit (8.8 mm).
pub const DEFAULT_TILT_DEG: f64 = 30.0;
/// The default amplitude of theta3 (deg).
pub const DEFAULT_ROLL_DEG: f64 = 20.0;

/// Options of [`excite`] (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExciteOptions {
    /// Length of the trajectory (s), > 2 ramp.
    pub duration: f64,
    /// Command period (s): the rig's step.
    pub dt: f64,
    /// Amplitude of theta1 and theta2 (rad).
    pub tilt: f64,
    /// Amplitude of theta3 (rad).
    pub roll: f64,
    /// The minimum tension swept between these two (N), `0 < low <= high`.
    pub pretension: [f64; 2],
    /// Fade in and out (s).
    pub ramp: f64,
    /// The rig's position limit: every `|h_n|` at most this (m).
    pub pos_limit: f64,
    /// The rig's rate limit: every `|dh_n/dt|` at most this (m/s).
    pub rate_limit: f64,
    /// Seed of the sines' phases.
    pub seed: u64,
}

impl Default for ExciteOptions {
    /// 60 s at 1 ms, 30 deg of tilt, 20 deg of roll, 15 to 25 N of pretension, 2 s ramps, the
    /// virtual rig's default limits (10 mm, 50 mm/s). The pretension keeps every tendon of the
    /// calibration's acceptance truths (offsets up to +/-0.5 mm, which are worth several newtons)
    /// taut: at 3 to 8 N, 14 of 30 of them went slack. The amplitudes (15 and 10 deg until
    /// 2026-12-24) bring the points within 0.1 mm RMS at the paper's 20 Hz tracker
    /// (docs/calibration.md, "The excitation").
    fn default() -> Self {
        ExciteOptions {
            duration: 60.0,
            dt: 1e-3,
            tilt: DEFAULT_TILT_DEG.to_radians(),
            roll: DEFAULT_ROLL_DEG.to_radians(),
            pretension: [15.0, 25.0],
            ramp: 2.0,
            pos_limit: 0.01,
            rate_limit: 0.05,
            seed: 1,
        }
    }
}

impl ExciteOptions {
    fn validate(&self) -> Result<(), CalibrationError> {
        let check = |name: &str, v: f64, ok: bool, what: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(CalibrationError::option(name, format!("{v}: {what}")))
            }
        };
        check("--dt", self.dt, self.dt > 0.0, "must be > 0 s")?;
        check("--ramp", self.ramp, self.ramp >= 0.0, "must be >= 0 s")?;
        check(
            "--duration",
            self.duration,
            self.duration > 2.0 * self.ramp && self.duration / self.dt <= 1e7,
            "must exceed two ramps, with at most 1e7 commands",
        )?;
        check(
            "--tilt",
            self.tilt,
            self.tilt >= 0.0 && self.tilt < 1.5,
            "must be in [0, 1.5) rad",
        )?;
        check(
            "--roll",
            self.roll,
            self.roll >= 0.0 && self.roll < 1.5,
            "must be in [0, 1.5) rad",
        )?;
        let [lo, hi] = self.pretension;
        check("--pretension (low)", lo, lo > 0.0, "must be > 0 N")?;
        check(
            "--pretension (high)",
            hi,
            hi >= lo,
            "must be >= the low level",
        )?;
        check(
            "--pos-limit",
            self.pos_limit,
            self.pos_limit > 0.0,
            "must be > 0 m",
        )?;
        check(
            "--rate-limit",
            self.rate_limit,
            self.rate_limit > 0.0,
            "must be > 0 m/s",
        )
    }
}

/// The excitation's reference angles (rad) and minimum tension (N) at time `t` (s).
pub fn reference(opts: &ExciteOptions, t: f64) -> ([f64; 3], f64) {
    let mut rng = Xoshiro256pp::seed_from_u64(opts.seed);
    let mut phase = || 2.0 * PI * rng.uniform();
    let fade = {
        let s = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        };
        if opts.ramp > 0.0 {
            s(t / opts.ramp) * s((opts.duration - t) / opts.ramp)
        } else {
            1.0
        }
    };
    let amp = [opts.tilt, opts.tilt, opts.roll];
    let mut theta = [0.0; 3];
    for (axis, th) in theta.iter_mut().enumerate() {
        let mut v = 0.0;
        for (f, w) in FREQUENCIES[axis].iter().zip(WEIGHTS) {
            v += w * (2.0 * PI * f * t + phase()).sin();
        }
        *th = fade * amp[axis] * v;
    }
    let [lo, hi] = opts.pretension;
    let sweep = 0.5 * (1.0 - (2.0 * PI * PRETENSION_FREQUENCY * t + phase()).cos());
    (theta, lo + (hi - lo) * sweep)
}

/// The excitation's commands for `model` (the rig's nominal model), one per `dt`.
pub fn excite(model: &Model, opts: &ExciteOptions) -> Result<Vec<CommandSample>, CalibrationError> {
    opts.validate()?;
    let p = model.params();
    let steps = (opts.duration / opts.dt).round() as usize;
    let mut out: Vec<CommandSample> = Vec::with_capacity(steps + 1);
    for k in 0..=steps {
        let t = k as f64 * opts.dt;
        let (theta, t_min) = reference(opts, t);
        let rot = rotation_from_angles(theta);
        // the gravity torque the tendons balance: A t + tau_g = 0
        let load = (rot * p.com).cross(&(p.gravity * p.link_mass));
        let cmd = OpenLoop::new(t_min, Distribution::MinPretension)
            .and_then(|c| c.command(model, theta, &load))
            .map_err(|e| CalibrationError::Statics {
                time: t,
                message: format!(
                    "{e} (outside the force-closure workspace? reduce --tilt or --roll)"
                ),
            })?;
        for (n, h) in cmd.h.iter().enumerate() {
            if h.abs() > opts.pos_limit {
                return Err(CalibrationError::option(
                    "--pos-limit",
                    format!(
                        "h{} = {h:.6} m at t = {t:.3} s exceeds {} m: reduce --tilt, --roll or --pretension",
                        n + 1,
                        opts.pos_limit
                    ),
                ));
            }
            if let Some(prev) = out.last() {
                let rate = (h - prev.h[n]).abs() / opts.dt;
                if rate > opts.rate_limit {
                    return Err(CalibrationError::option(
                        "--rate-limit",
                        format!(
                            "h{} moves at {rate:.4} m/s at t = {t:.3} s, above {} m/s: lengthen --ramp or reduce the amplitudes",
                            n + 1,
                            opts.rate_limit
                        ),
                    ));
                }
            }
        }
        out.push(CommandSample { t, h: cmd.h });
    }
    Ok(out)
}
