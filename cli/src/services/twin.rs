//! `tendon-joint twin`: an FMU in shadow mode as a long-running service. The FMU follows the
//! rig's measured/tendon stream and publishes twin/state and twin/residual itself; this program
//! steps it, reads theta1..3, meas_theta1..3, meas_age and rig_alive after every step, and prints
//! a summary of the residuals on exit.

use super::fmu::{PreparedFmu, ShadowFmu, ShadowSettings};
use super::recalibrate::{RecalibrateOptions, Recalibrator};
use tendon_joint::calibration::RigParams;

/// A refit's parameters on their way into the twin: the new instance, loaded
/// ([`ShadowFmu::prepare`]), and the steps the running one takes before it hands over (over
/// the time the loading took), or until `deadline`, whichever comes first: from the samples that
/// waited in its inbox those steps take a few milliseconds, but with the rig silent each would
/// wait for rig_timeout.
struct Switch {
    fmu: PreparedFmu,
    summary: super::recalibrate::RefitSummary,
    registration: tendon_joint::geometry::Registration,
    steps_left: u64,
    deadline: Instant,
}

/// Frames of a refit's window closer than this to its first command are left out (s): the fit
/// starts the model at rest there, and the joint's transients settle within a few tens of ms.
const REFIT_SETTLE: f64 = 0.2;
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
    /// Refit the rig's parameters every S seconds (wall clock) from the last --window of its
    /// measured stream, starting from --params (or the FMU's defaults, the prototype), shadow
    /// with the result, and publish it on twin/params (a jump larger than an estimate's standard
    /// error is also a fault).
    #[arg(long, value_name = "S")]
    pub recalibrate: Option<f64>,
    /// The window of a refit (s of rig time). Default: --recalibrate's S.
    #[arg(long, value_name = "S")]
    pub window: Option<f64>,
    /// A refit thins measured/joint to at most this rate (Hz); the fit's time grows with it.
    #[arg(long, default_value_t = 20.0, value_name = "HZ")]
    pub fit_rate: f64,
    /// The protocol the FMU follows the rig with and publishes on: native keys, or ROS 2
    /// (tendon_states and joint_states in, twin/joint_states and twin/residual out; the domain
    /// is ROS_DOMAIN_ID of the environment, 0 when unset).
    #[arg(long, value_enum, default_value_t = super::session::Protocol::Native)]
    pub protocol: super::session::Protocol,
    /// The ROS 2 topics' namespace (with --protocol ros2). Default: /<rig id>.
    #[arg(long, value_name = "NS")]
    pub ros_namespace: Option<String>,
    /// Serve a live view of the rig and the twin on the Foxglove WebSocket protocol at HOST:PORT
    /// (port 0: a free one, printed): the measured and predicted angles as ROS 2 JointState and
    /// the link's orientation of each as a transform (feature `foxglove`).
    #[cfg(feature = "foxglove")]
    #[arg(long, value_name = "HOST:PORT")]
    pub foxglove: Option<String>,
    /// The live view's rate (Hz of FMU time).
    #[cfg(feature = "foxglove")]
    #[arg(long, default_value_t = 50.0, value_name = "HZ")]
    pub foxglove_rate: f64,
    /// Keep these at the values the twin runs in every refit: points, offsets, EA, B, friction,
    /// mc, or one name (O1.e2, h0_3, ...), as `calibrate --fix`; repeatable.
    #[arg(long, value_name = "WHAT")]
    pub fix: Vec<String>,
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
    /// With --recalibrate: every finished refit.
    pub refits: Vec<super::recalibrate::RefitSummary>,
    /// With --recalibrate: the residual statistics of each stretch between two refits (the
    /// first: before the first refit; the last: since the last one), over its fresh steps.
    pub residual_by_refit: Vec<[AxisStats; 3]>,
}

#[derive(Default)]
struct Acc {
    n: u64,
    sum: [f64; 3],
    sq: [f64; 3],
    max: [f64; 3],
}

impl Acc {
    /// One step's measured angles and the prediction's as the tracker sees it.
    fn add(&mut self, measured: &[f64; 3], predicted: &[f64; 3]) {
        self.n += 1;
        for i in 0..3 {
            let d = measured[i] - predicted[i];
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
    let mut settings = ShadowSettings {
        connect: args.link.connect.clone(),
        config: args
            .link
            .config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        rig_id: args.link.rig_id.clone(),
        rig_timeout: args.rig_timeout,
        protocol: match args.protocol {
            super::session::Protocol::Native => "native".into(),
            super::session::Protocol::Ros2 => "ros2".into(),
        },
        ros_namespace: args.ros_namespace.clone().unwrap_or_default(),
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
    // the tracker's registration the FMU runs with (reg_base_*, reg_marker_*)
    let mut registration = params.map(|p| p.registration).unwrap_or_default();
    // with --recalibrate: the refits, and the residual since the last one
    let mut recal = match args.recalibrate {
        Some(every) => Some(Recalibrator::open(
            &args.link,
            RecalibrateOptions {
                every,
                window: args.window.unwrap_or(every),
                fit_rate: args.fit_rate,
                settle: REFIT_SETTLE,
                fix: args.fix.clone(),
            },
            RigParams::nominal(params.cloned().unwrap_or_else(Params::prototype)),
            started,
        )?),
        None => None,
    };
    let mut since_refit = Acc::default();
    let mut earlier_fmu_time = 0.0;
    // a refit's FMU, loaded, while this one catches up with the rig
    let mut switching: Option<Switch> = None;
    #[cfg(feature = "foxglove")]
    let live = match &args.foxglove {
        Some(addr) => {
            if !(args.foxglove_rate.is_finite() && args.foxglove_rate > 0.0) {
                return Err(format!(
                    "--foxglove-rate = {}: must be finite and > 0",
                    args.foxglove_rate
                ));
            }
            let mut names = tendon_joint_bridge::ros2::Ros2Names::for_rig(&args.link.rig_id);
            if let Some(ns) = &args.ros_namespace {
                names.namespace = ns.clone();
            }
            let view = super::live::LiveView::start(addr, names)?;
            eprintln!("twin: Foxglove live view on ws://{}", {
                let host = addr.rsplit_once(':').map_or("", |h| h.0);
                format!("{host}:{}", view.port)
            });
            Some(view)
        }
        None => None,
    };
    #[cfg(feature = "foxglove")]
    let mut next_view = 0.0;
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
        // the prediction as the tracker sees it (the FMU's twin/residual does the same)
        let seen = registration.seen_outputs(r.theta, r.q).0;
        if r.meas_age < args.fresh {
            acc.add(&r.meas_theta, &seen);
            since_refit.add(&r.meas_theta, &seen);
        }
        #[cfg(feature = "foxglove")]
        if let Some(view) = &live {
            let t = earlier_fmu_time + fmu.time;
            if t >= next_view - 1e-9 {
                view.log(t, r.meas_theta, seen);
                next_view = t + 1.0 / args.foxglove_rate;
            }
        }
        if let Some(p) = switching
            .as_mut()
            .filter(|p| p.steps_left > 0 && Instant::now() < p.deadline)
        {
            p.steps_left -= 1;
        } else if let Some(p) = switching.take() {
            // shadow with the new parameters: a new instance of the FMU (parameters are fixed
            // once it is initialized); twin/state then restarts its seq. It starts where this
            // one is, not at rest: from rest mid-motion its shadowing began with a transient of
            // up to 1.9 deg that took about 0.5 s to die out (docs/calibration.md, "The twin
            // recalibrates itself")
            s.residual_by_refit
                .push(std::mem::take(&mut since_refit).stats());
            s.refits.push(p.summary);
            let new = match fmu.start_state().and_then(|st| p.fmu.start(Some(st))) {
                Ok(f) => f,
                Err(e) => {
                    s.error = Some(format!("starting the FMU with the refit's parameters: {e}"));
                    break;
                }
            };
            earlier_fmu_time += fmu.time;
            let mut old = std::mem::replace(&mut fmu, new);
            if let Err(e) = old.terminate() {
                s.error = Some(e);
                break;
            }
            registration = p.registration;
        } else if let Some(refit) = recal.as_mut().and_then(|rc| rc.poll()) {
            // load the new instance while this one runs, then step this one on over the time
            // that took (its samples wait in its inbox), so that the new one starts from the
            // state at the rig's present, not at the time the refit arrived
            settings.parameters = refit.parameters;
            let loading = Instant::now();
            let prepared = match ShadowFmu::prepare(&args.fmu, &settings) {
                Ok(f) => f,
                Err(e) => {
                    s.error = Some(format!(
                        "reopening the FMU with the refit's parameters: {e}"
                    ));
                    break;
                }
            };
            let took = loading.elapsed();
            switching = Some(Switch {
                fmu: prepared,
                summary: refit.summary,
                registration: refit.registration,
                steps_left: (took.as_secs_f64() / args.step).ceil() as u64,
                deadline: Instant::now() + 2 * took,
            });
        }
    }
    if let Some(p) = switching.take() {
        // the run ended while a refit's instance was loaded: the refit was published, and
        // counts, with nothing shadowed after it
        s.residual_by_refit
            .push(std::mem::take(&mut since_refit).stats());
        s.refits.push(p.summary);
    }
    if let Some(rc) = recal {
        s.residual_by_refit.push(since_refit.stats());
        rc.close();
    }
    #[cfg(feature = "foxglove")]
    if let Some(view) = live {
        view.stop();
    }
    s.duration = started.elapsed().as_secs_f64();
    s.fmu_time = earlier_fmu_time + fmu.time;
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
        for (r, after) in s.refits.iter().zip(s.residual_by_refit.iter().skip(1)) {
            println!(
                "  refit {} at {:.1} s: {} frames in {:.1} s, {} of {} unknowns determined, window residual {:.3} {:.3} {:.3} -> {:.3} {:.3} {:.3} deg; the twin's residual since: RMS {:.3} {:.3} {:.3} deg{}",
                r.refit,
                r.at_s,
                r.frames,
                r.fit_wall_s,
                r.determined,
                r.unknowns,
                r.residual_before_deg[0],
                r.residual_before_deg[1],
                r.residual_before_deg[2],
                r.residual_after_deg[0],
                r.residual_after_deg[1],
                r.residual_after_deg[2],
                after[0].rms.to_degrees(),
                after[1].rms.to_degrees(),
                after[2].rms.to_degrees(),
                if r.jumps.is_empty() {
                    String::new()
                } else {
                    format!("; {} jump(s) reported on fault", r.jumps.len())
                }
            );
        }
        if let Some(e) = &s.error {
            println!("  stopped early: {e}");
        }
    }
    match s.error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
