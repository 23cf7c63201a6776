//! `tendon-joint twin`: an FMU in shadow mode as a long-running service. The FMU follows the
//! rig's measured/tendon stream and publishes twin/state and twin/residual itself; this program
//! steps it, reads theta1..3, meas_theta1..3, meas_age and rig_alive after every step, and prints
//! a summary of the residuals on exit.

use super::fmu::{Readings, ShadowFmu, ShadowSettings};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;
use tendon_joint::Params;

/// Options of `tendon-joint twin`.
#[derive(Args, Clone, Debug)]
pub struct TwinArgs {
    /// The FMU (FMI 2.0, co-simulation) with the rig bridge's variables.
    #[arg(long, default_value = "dist/2.0/TendonJoint.fmu", value_name = "FILE")]
    pub fmu: PathBuf,
    /// How to reach the rig.
    #[command(flatten)]
    pub link: super::session::ClientArgs,
    /// Communication step of the FMU (s).
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub step: f64,
    /// Run this long (wall-clock s). Default: until Ctrl-C. A step may block up to
    /// --rig-timeout more.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// The FMU's rig_timeout (s): how long initialization may take to connect, and how long a
    /// step waits for the rig's samples before holding the last one.
    #[arg(long, default_value_t = 1.0, value_name = "S")]
    pub rig_timeout: f64,
    /// A step counts for the residual statistics when meas_age is below this (s): a
    /// measured sample arrived that recently.
    #[arg(long, default_value_t = 0.1, value_name = "S")]
    pub fresh: f64,
}

/// Residual statistics of one axis (rad).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct AxisStats {
    pub mean: f64,
    pub rms: f64,
    pub max_abs: f64,
}

/// The twin's summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TwinSummary {
    pub fmu: String,
    pub rig_id: String,
    pub steps: u64,
    /// Wall-clock seconds.
    pub duration: f64,
    /// FMU time reached (s).
    pub fmu_time: f64,
    /// Steps whose meas_age was below `fresh_threshold` (the residual statistics are over them).
    pub fresh_steps: u64,
    pub fresh_threshold: f64,
    /// meas_theta - theta per axis (rad), over the fresh steps.
    pub residual: [AxisStats; 3],
    /// Steps after which rig_alive was false.
    pub rig_not_alive_steps: u64,
    pub max_meas_age: f64,
    /// Why the run ended early, if it did.
    pub error: Option<String>,
}

#[derive(Default)]
struct Acc {
    n: u64,
    sum: [f64; 3],
    sq: [f64; 3],
    max: [f64; 3],
}

impl Acc {
    fn add(&mut self, r: &Readings) {
        self.n += 1;
        for i in 0..3 {
            let d = r.meas_theta[i] - r.theta[i];
            self.sum[i] += d;
            self.sq[i] += d * d;
            self.max[i] = self.max[i].max(d.abs());
        }
    }
    fn stats(&self) -> [AxisStats; 3] {
        std::array::from_fn(|i| {
            if self.n == 0 {
                AxisStats::default()
            } else {
                let n = self.n as f64;
                AxisStats {
                    mean: self.sum[i] / n,
                    rms: (self.sq[i] / n).sqrt(),
                    max_abs: self.max[i],
                }
            }
        })
    }
}

/// Run the twin; errors before the first step are returned, errors during the run end it and
/// are reported in the summary.
pub fn run(args: &TwinArgs, params: Option<&Params>) -> Result<TwinSummary, String> {
    if !(args.step.is_finite() && args.step > 0.0) {
        return Err(format!("--step = {}: must be finite and > 0", args.step));
    }
    if !(args.fresh.is_finite() && args.fresh > 0.0) {
        return Err(format!("--fresh = {}: must be finite and > 0", args.fresh));
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d >= 0.0) {
            return Err(format!("--duration = {d}: must be finite and >= 0"));
        }
    }
    let stop = super::session::interrupt_flag();
    let settings = ShadowSettings {
        connect: args.link.connect.clone(),
        config: args
            .link
            .config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        rig_id: args.link.rig_id.clone(),
        rig_timeout: args.rig_timeout,
        parameters: match params {
            Some(p) => modeldescription::plant::physical_parameters(p)
                .map_err(|e| format!("--params: {e}"))?,
            None => Vec::new(),
        },
    };
    let mut fmu = ShadowFmu::open(&args.fmu, &settings)?;
    eprintln!(
        "twin: {} in shadow mode, following rig {} at {}",
        args.fmu.display(),
        args.link.rig_id,
        args.link.connect
    );
    let started = Instant::now();
    let mut s = TwinSummary {
        fmu: args.fmu.display().to_string(),
        rig_id: args.link.rig_id.clone(),
        fresh_threshold: args.fresh,
        ..TwinSummary::default()
    };
    let mut acc = Acc::default();
    loop {
        if stop.load(Ordering::SeqCst) {
            break;
        }
        if args
            .duration
            .is_some_and(|d| started.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        if let Err(e) = fmu.step(args.step) {
            s.error = Some(e);
            break;
        }
        s.steps += 1;
        let r = match fmu.read() {
            Ok(r) => r,
            Err(e) => {
                s.error = Some(e);
                break;
            }
        };
        if !r.rig_alive {
            s.rig_not_alive_steps += 1;
        }
        s.max_meas_age = s.max_meas_age.max(r.meas_age);
        if r.meas_age < args.fresh {
            acc.add(&r);
        }
    }
    s.duration = started.elapsed().as_secs_f64();
    s.fmu_time = fmu.time;
    s.fresh_steps = acc.n;
    s.residual = acc.stats();
    if let Err(e) = fmu.terminate() {
        s.error.get_or_insert(e);
    }
    Ok(s)
}

/// `tendon-joint twin`.
/// `params`: those of `--params` / `--layout`, set in the FMU before it initializes (none: the
/// FMU's own).
pub fn main(args: &TwinArgs, params: Option<&Params>, json: bool) -> Result<(), String> {
    let s = run(args, params)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "twin: {} steps in {:.3} s (FMU time {:.3} s), {} with a fresh measurement (meas_age < {} s)",
            s.steps, s.duration, s.fmu_time, s.fresh_steps, s.fresh_threshold
        );
        for (i, a) in s.residual.iter().enumerate() {
            println!(
                "  residual theta{}: mean {:+.3e} rad, RMS {:.3e} rad, max |.| {:.3e} rad",
                i + 1,
                a.mean,
                a.rms,
                a.max_abs
            );
        }
        println!(
            "  rig_alive false after {} steps; max meas_age {:.3} s",
            s.rig_not_alive_steps, s.max_meas_age
        );
        if let Some(e) = &s.error {
            println!("  stopped early: {e}");
        }
    }
    match s.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
