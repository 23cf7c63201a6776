//! `twin --recalibrate S`: the twin refits its rig's parameters every S seconds from the last
//! window of the rig's stream (measured/tendon, measured/joint), with the same fit as
//! `tendon-joint calibrate` ([`tendon_joint::calibration::calibrate`], eq. 7), in a thread of its
//! own so that the twin keeps stepping; publishes each result on `twin/params`, and a `fault` of
//! kind `recalibration_jump` when an estimate moved by more than its standard error.

use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::thread::JoinHandle;
use std::time::Instant;
use tendon_joint::calibration::{
    calibrate, CalibrationError, CalibrationReport, Estimate, FitOptions, Recording, RigParams,
};
use tendon_joint_bridge::link::close;
use tendon_joint_bridge::{
    Fault, Inbox, JointSample, Keys, Outbox, ParamEstimate, Session, TendonSample, Topic,
    TwinParams,
};

/// How often, and from what, the twin refits.
#[derive(Debug, Clone)]
pub struct RecalibrateOptions {
    /// Wall-clock seconds between the starts of two refits.
    pub every: f64,
    /// The window a refit uses: the last this many seconds of rig time.
    pub window: f64,
    /// measured/joint is thinned to at most this rate for the fit (Hz): its time grows with the
    /// frames.
    pub fit_rate: f64,
    /// Frames of the first this many seconds of the window are left out: the fit starts the
    /// model at rest (the static equilibrium of the window's first command), the rig is moving.
    pub settle: f64,
    /// Unknowns kept at the values the twin runs (`calibrate --fix` names).
    pub fix: Vec<String>,
}

impl RecalibrateOptions {
    /// Checks each option, naming it.
    pub fn validate(&self, params: &RigParams) -> Result<(), String> {
        FitOptions::for_rig(params)
            .fix(&self.fix)
            .map_err(|e| e.to_string())?;
        for (name, v, min) in [
            ("--recalibrate", self.every, 0.0),
            ("--window", self.window, self.settle),
            ("--fit-rate", self.fit_rate, 0.0),
        ] {
            if !(v.is_finite() && v > min) {
                return Err(format!("{name} = {v}: must be finite and > {min}"));
            }
        }
        Ok(())
    }
}

/// One finished refit, as the twin's summary reports it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RefitSummary {
    pub refit: u64,
    /// Wall-clock seconds since the twin started, when the refit finished.
    pub at_s: f64,
    pub frames: usize,
    pub fit_wall_s: f64,
    /// Unknowns the window determined, of all.
    pub determined: usize,
    pub unknowns: usize,
    pub residual_before_deg: [f64; 3],
    pub residual_after_deg: [f64; 3],
    /// Estimates that moved by more than their standard error (each also a `fault`).
    pub jumps: Vec<String>,
}

/// The estimates of a refit that moved from the value the twin ran (the fit's nominal) by more
/// than their standard error, in words; an estimate the window did not determine never counts.
pub fn jumps(estimates: &[Estimate]) -> Vec<String> {
    estimates
        .iter()
        .filter_map(|e| {
            let (v, se) = (e.value?, e.standard_error?);
            ((v - e.nominal).abs() > se).then(|| {
                format!(
                    "{}: {:+.6e} -> {v:+.6e} {} (standard error {se:.2e})",
                    e.name, e.nominal, e.unit
                )
            })
        })
        .collect()
}

/// Runs `fit` on the window `rec`. The fit starts the model at the static equilibrium of the
/// window's first command, which mid-motion the solver may not find: then the window starts
/// [`START_SHIFT`] later (its frames `settle` after that), at most [`START_RETRIES`] times.
fn fit_window<R>(
    mut rec: Recording,
    settle: f64,
    fit: impl Fn(&Recording) -> Result<R, CalibrationError>,
) -> Result<R, CalibrationError> {
    let mut result = fit(&rec);
    for _ in 0..START_RETRIES {
        if !matches!(result, Err(CalibrationError::Statics { .. })) {
            break;
        }
        let from = rec.commands.first().map_or(0.0, |c| c.t) + START_SHIFT;
        rec.commands.retain(|c| c.t >= from);
        rec.frames.retain(|f| f.t >= from + settle);
        result = fit(&rec);
    }
    result
}

/// A finished refit: the FMU's parameters to shadow with (their start values), and its summary.
pub struct Refit {
    pub parameters: Vec<modeldescription::Variable>,
    /// The tracker's registration among them.
    pub registration: tendon_joint::geometry::Registration,
    pub summary: RefitSummary,
}

type FitResult = Result<(CalibrationReport, f64), String>;

/// When a refit cannot find the static equilibrium its window starts from, it starts the window
/// this much later (s of rig time), at most [`START_RETRIES`] times.
const START_SHIFT: f64 = 0.25;
const START_RETRIES: usize = 4;

/// The stream's window, the refit in flight and the publishers of its results.
pub struct Recalibrator {
    opts: RecalibrateOptions,
    keys: Keys,
    session: Option<Session>,
    tendon: Inbox<TendonSample>,
    joint: Inbox<JointSample>,
    _subscribers: Vec<tendon_joint_bridge::zenoh::pubsub::Subscriber<()>>,
    params_out: Outbox,
    fault_out: Outbox,
    window: Recording,
    /// t of the latest measured/tendon sample taken.
    last_tendon_t: Option<f64>,
    current: RigParams,
    started: Instant,
    last_start: Option<Instant>,
    running: Option<(JoinHandle<()>, Receiver<FitResult>, usize, f64)>,
    refits: u64,
}

impl Recalibrator {
    /// Subscribes to the rig's measurements and declares twin/params and fault on a session of
    /// its own; `params` are those the twin runs now (the first refit starts from them).
    pub fn open(
        link: &super::session::ClientArgs,
        opts: RecalibrateOptions,
        params: RigParams,
        started: Instant,
    ) -> Result<Recalibrator, String> {
        opts.validate(&params)?;
        let keys = link.keys()?;
        let session = link.open()?;
        let tendon = Inbox::new(true);
        let joint = Inbox::new(true);
        let subscribers = vec![
            tendon
                .subscribe(&session, &keys.measured_tendon)
                .map_err(|e| e.to_string())?,
            joint
                .subscribe(&session, &keys.measured_joint)
                .map_err(|e| e.to_string())?,
        ];
        let params_out = Outbox::new(&session, &keys.twin_params, Topic::TwinParams)
            .map_err(|e| e.to_string())?;
        let fault_out =
            Outbox::new(&session, &keys.fault, Topic::Fault).map_err(|e| e.to_string())?;
        Ok(Recalibrator {
            opts,
            keys,
            session: Some(session),
            tendon,
            joint,
            _subscribers: subscribers,
            params_out,
            fault_out,
            window: Recording::default(),
            last_tendon_t: None,
            current: params,
            started,
            last_start: None,
            running: None,
            refits: 0,
        })
    }

    /// Takes what arrived into the window, starts a refit when one is due and none is running,
    /// and returns the refit that finished, if one did. A failed refit is reported and skipped.
    pub fn poll(&mut self) -> Option<Refit> {
        self.take_arrivals();
        let finished = self.finished();
        let due = self
            .last_start
            .is_none_or(|t| t.elapsed().as_secs_f64() >= self.opts.every);
        if self.running.is_none() && due && self.started.elapsed().as_secs_f64() >= self.opts.every
        {
            self.start();
        }
        finished
    }

    fn take_arrivals(&mut self) {
        let w = &mut self.window;
        for s in self.tendon.drain() {
            if self.last_tendon_t.is_some_and(|t| s.t <= t) {
                // the rig restarted (its clock starts again): a new window
                *w = Recording::default();
                self.last_tendon_t = None;
            }
            // measured/tendon samples an actuator that moves between samples: each is held from
            // half-way since the previous one (a centred hold). Held from its own t on, as a
            // recorded command file is, the window's commands would lag the rig's by half a
            // sample period, and the fit would make the joint stiffer and less damped to catch up
            // (measured: EA 7x and B a quarter of the truth's at the rig's default 100 Hz).
            let from = self.last_tendon_t.map_or(s.t, |t| 0.5 * (t + s.t));
            self.last_tendon_t = Some(s.t);
            w.push_command(from, &s.h);
        }
        let step = 1.0 / self.opts.fit_rate;
        for s in self.joint.drain() {
            if w.frames.last().is_none_or(|f| s.t >= f.t + step - 1e-9) {
                w.push_frame(s.t, s.theta);
            }
        }
        // the last `window` s of rig time
        if let Some(end) = w.commands.last().map(|c| c.t) {
            let from = end - self.opts.window;
            let keep = w.commands.partition_point(|c| c.t < from);
            w.commands.drain(..keep);
            let first = w.commands.first().map_or(end, |c| c.t) + self.opts.settle;
            let keep = w.frames.partition_point(|f| f.t < first);
            w.frames.drain(..keep);
        }
    }

    /// The window as a recording the fit can take: frames within the commands' span.
    fn recording(&self) -> Recording {
        let mut rec = self.window.clone();
        let end = rec.commands.last().map_or(f64::NEG_INFINITY, |c| c.t);
        rec.frames.retain(|f| f.t <= end);
        rec.skipped = 0;
        rec
    }

    fn start(&mut self) {
        self.last_start = Some(Instant::now());
        let rec = self.recording();
        if rec.frames.len() < 10 || rec.commands.len() < 2 {
            eprintln!(
                "twin: refit skipped: the window holds {} frames and {} commands",
                rec.frames.len(),
                rec.commands.len()
            );
            return;
        }
        let frames = rec.frames.len();
        let t_end = rec.frames.last().map_or(0.0, |f| f.t);
        eprintln!(
            "twin: refit {} started: {} frames and {} commands, rig time {:.3} to {t_end:.3} s",
            self.refits + 1,
            frames,
            rec.commands.len(),
            rec.commands.first().map_or(0.0, |c| c.t)
        );
        let nominal = self.current.clone();
        let fix = self.opts.fix.clone();
        let (tx, rx) = channel();
        let settle = self.opts.settle;
        let handle = std::thread::spawn(move || {
            let started = Instant::now();
            let mut opts = FitOptions::for_rig(&nominal);
            let result = opts
                .fix(&fix)
                .and_then(|_| fit_window(rec, settle, |r| calibrate(r, &nominal, &opts)))
                .map(|r| (r, started.elapsed().as_secs_f64()))
                .map_err(|e| e.to_string());
            let _ = tx.send(result);
        });
        self.running = Some((handle, rx, frames, t_end));
    }

    fn finished(&mut self) -> Option<Refit> {
        let (_, rx, _, _) = self.running.as_ref()?;
        let result = match rx.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return None,
            Err(TryRecvError::Disconnected) => {
                Err("the refit's thread ended without a result".into())
            }
        };
        let (handle, _, frames, t_end) = self.running.take().expect("checked above");
        let _ = handle.join();
        let (report, wall) = match result {
            Ok(r) => r,
            Err(e) => {
                self.fault(
                    "recalibration_failed",
                    format!("the refit failed: {e}"),
                    t_end,
                );
                return None;
            }
        };
        self.refits += 1;
        let jumps = jumps(&report.estimates);
        if !jumps.is_empty() {
            let detail = format!(
                "refit {}: {} estimate(s) moved by more than their standard error: {}",
                self.refits,
                jumps.len(),
                jumps.join("; ")
            );
            self.fault("recalibration_jump", detail, t_end);
        }
        let parameters = match modeldescription::plant::physical_parameters(&report.rig.params) {
            Ok(p) => p,
            Err(e) => {
                self.fault(
                    "recalibration_failed",
                    format!("the refit's parameters: {e}"),
                    t_end,
                );
                return None;
            }
        };
        self.publish(&report, &parameters, frames, t_end);
        self.current = report.rig.clone();
        let summary = RefitSummary {
            refit: self.refits,
            at_s: self.started.elapsed().as_secs_f64(),
            frames,
            fit_wall_s: wall,
            determined: report
                .estimates
                .iter()
                .filter(|e| e.value.is_some())
                .count(),
            unknowns: report.estimates.len(),
            residual_before_deg: report.residual_before_deg,
            residual_after_deg: report.residual_after_deg,
            jumps,
        };
        Some(Refit {
            parameters,
            registration: report.rig.params.registration,
            summary,
        })
    }

    fn publish(
        &mut self,
        report: &CalibrationReport,
        parameters: &[modeldescription::Variable],
        frames: usize,
        t: f64,
    ) {
        let values = parameters
            .iter()
            .filter_map(|v| match v.start {
                Some(modeldescription::Start::Real(x)) => Some((v.name.clone(), x)),
                Some(modeldescription::Start::Boolean(b)) => {
                    Some((v.name.clone(), f64::from(u8::from(b))))
                }
                _ => None,
            })
            .collect();
        let estimates = report
            .estimates
            .iter()
            .map(|e| ParamEstimate {
                name: e.name.clone(),
                unit: e.unit.to_string(),
                previous: e.nominal,
                value: e.value,
                standard_error: e.standard_error,
            })
            .collect();
        let refit = self.refits;
        if let Err(e) = self.params_out.publish(|seq| TwinParams {
            seq,
            t,
            refit,
            frames: frames as u64,
            values,
            estimates,
            residual_before_deg: report.residual_before_deg,
            residual_after_deg: report.residual_after_deg,
        }) {
            eprintln!("twin: could not publish twin/params: {e}");
        }
    }

    fn fault(&mut self, kind: &str, detail: String, t: f64) {
        eprintln!("twin: {kind}: {detail}");
        let key = self.keys.twin_params.clone();
        let count = self.refits;
        if let Err(e) = self.fault_out.publish(|seq| Fault {
            seq,
            t,
            kind: kind.to_string(),
            key,
            detail,
            count,
        }) {
            eprintln!("twin: could not publish a fault: {e}");
        }
    }

    /// Closes the session; a refit in flight is abandoned (its thread ends with the process).
    pub fn close(mut self) {
        if let Some(s) = self.session.take() {
            let _ = close(&s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimate(name: &str, nominal: f64, value: Option<f64>, se: Option<f64>) -> Estimate {
        Estimate {
            name: name.into(),
            unit: "m",
            nominal,
            value,
            standard_error: se,
            relative_error: 0.1,
            data_relative_error: 0.1,
        }
    }

    #[test]
    fn a_jump_is_a_move_beyond_the_standard_error_of_a_determined_estimate() {
        let e = [
            estimate("O1.e1", 0.0, Some(3e-4), Some(1e-4)),
            estimate("O1.e2", 0.0, Some(-3e-4), Some(1e-4)),
            estimate("h0_1", 1e-4, Some(1.5e-4), Some(1e-4)),
            estimate("EA", 6000.0, None, None),
        ];
        let j = jumps(&e);
        assert_eq!(j.len(), 2, "{j:?}");
        assert!(
            j[0].starts_with("O1.e1: ") && j[1].starts_with("O1.e2: "),
            "{j:?}"
        );
        assert!(jumps(&e[2..]).is_empty());
    }

    #[test]
    fn a_window_whose_start_has_no_equilibrium_starts_later() {
        let mut rec = Recording::default();
        for k in 0..400 {
            let t = k as f64 * 0.01;
            rec.push_command(t, &[0.0; 4]);
            rec.push_frame(t, [0.0; 3]);
        }
        let statics = |t: f64| CalibrationError::Statics {
            time: t,
            message: "the starting equilibrium: no convergence".into(),
        };
        // the equilibrium is found from t = 0.6 s on: the third shift
        let starts = std::cell::RefCell::new(Vec::new());
        let r = fit_window(rec.clone(), 0.2, |w| {
            let (c0, f0) = (w.commands[0].t, w.frames[0].t);
            starts.borrow_mut().push((c0, f0));
            if c0 < 0.6 {
                Err(statics(c0))
            } else {
                Ok(c0)
            }
        });
        assert!((r.unwrap() - 0.75).abs() < 1e-9);
        let s = starts.into_inner();
        assert_eq!(s.len(), 4, "{s:?}");
        for (k, (c0, f0)) in s.iter().enumerate().skip(1) {
            assert!((c0 - START_SHIFT * k as f64).abs() < 1e-9, "{s:?}");
            assert!(*f0 >= c0 + 0.2 - 1e-9, "{s:?}");
        }
        // never found: the last error, after START_RETRIES shifts; other errors: at once
        let calls = std::cell::Cell::new(0);
        let e = fit_window(rec.clone(), 0.2, |w| -> Result<(), _> {
            calls.set(calls.get() + 1);
            Err(statics(w.commands[0].t))
        });
        assert!(matches!(e, Err(CalibrationError::Statics { .. })));
        assert_eq!(calls.get(), START_RETRIES + 1);
        calls.set(0);
        let e = fit_window(rec, 0.2, |_| -> Result<(), _> {
            calls.set(calls.get() + 1);
            Err(CalibrationError::option("x", "y"))
        });
        assert!(e.is_err() && calls.get() == 1);
    }

    #[test]
    fn the_options_are_checked_by_name() {
        let ok = RecalibrateOptions {
            every: 10.0,
            window: 10.0,
            fit_rate: 20.0,
            settle: 0.2,
            fix: vec!["EA".into(), "mc".into()],
        };
        let rig = RigParams::prototype();
        assert!(ok.validate(&rig).is_ok());
        for (bad, name) in [
            (
                RecalibrateOptions {
                    every: 0.0,
                    ..ok.clone()
                },
                "--recalibrate",
            ),
            (
                RecalibrateOptions {
                    window: 0.1,
                    ..ok.clone()
                },
                "--window",
            ),
            (
                RecalibrateOptions {
                    fit_rate: f64::NAN,
                    ..ok.clone()
                },
                "--fit-rate",
            ),
            (
                RecalibrateOptions {
                    fix: vec!["E A".into()],
                    ..ok.clone()
                },
                "--fix: E A",
            ),
        ] {
            let e = bad.validate(&rig).unwrap_err();
            assert!(e.contains(name), "{e}");
        }
    }
}
