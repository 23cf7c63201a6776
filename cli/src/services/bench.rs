//! `tendon-joint bench-zenoh`: loopback latency of the rig protocol at 1 kHz.
//!
//! (a) cmd/tendon -> measured/joint: an in-process rig in lockstep mode answers every command
//!     with a measured/joint sample carrying the command's t; latency = receipt - send, matched
//!     by t (t = seq / rate).
//! (b) measured/tendon -> twin/state: an FMU in shadow mode (through the fmi importer, in this
//!     process; its zenoh session connects to ours over TCP) follows a 1 kHz measured/tendon
//!     stream; each doStep to t waits for the sample at t, then publishes twin/state at t;
//!     latency = receipt of twin/state(t) - send of measured/tendon(t).
//!
//! Every loop is bounded in count and in time; all endpoints are on 127.0.0.1, scouting off.

use super::fmu::{ShadowFmu, ShadowSettings};
use super::rig::{self, RigArgs};
use super::session::{free_port, session_options};
use clap::Args;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};
use tendon_joint::Params;
use tendon_joint_bridge::link::close;
use tendon_joint_bridge::protocol::decode;
use tendon_joint_bridge::zenoh::Wait;
use tendon_joint_bridge::{
    open, JointSample, Keys, Liveliness, Outbox, Session, TendonSample, Topic, TwinState,
};

/// Options of `tendon-joint bench-zenoh`.
#[derive(Args, Clone, Debug)]
pub struct BenchArgs {
    /// Seconds of each measurement (at --rate samples per second).
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub seconds: f64,
    /// Sample rate (Hz).
    #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
    pub rate: f64,
    /// The FMU (FMI 2.0) for part (b).
    #[arg(long, default_value = "dist/2.0/TendonJoint.fmu", value_name = "FILE")]
    pub fmu: PathBuf,
    /// Skip part (a), the rig round trip.
    #[arg(long)]
    pub skip_rig: bool,
    /// Skip part (b), the FMU twin.
    #[arg(long)]
    pub skip_twin: bool,
}

const RIG: &str = "bench";

/// Arrival times (s since the bench's origin) by sample index, and seq bookkeeping.
struct Arrivals {
    at: Vec<f64>,
    last_seq: Option<u64>,
    seq_gaps: u64,
    malformed: u64,
    out_of_range: u64,
}

impl Arrivals {
    fn new(n: usize) -> Arrivals {
        Arrivals {
            at: vec![f64::NAN; n],
            last_seq: None,
            seq_gaps: 0,
            malformed: 0,
            out_of_range: 0,
        }
    }
    fn record(&mut self, seq: u64, t: f64, rate: f64, now: f64) {
        if let Some(l) = self.last_seq {
            if seq > l + 1 {
                self.seq_gaps += seq - l - 1;
            }
        }
        self.last_seq = Some(seq);
        let k = (t * rate).round();
        if k >= 0.0 && (k as usize) < self.at.len() {
            let slot = &mut self.at[k as usize];
            if slot.is_nan() {
                *slot = now;
            }
        } else {
            self.out_of_range += 1;
        }
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The latency report of sent/arrived times (s), over the indices in `range`.
fn report(sent: &[f64], arr: &Arrivals, range: std::ops::Range<usize>) -> Value {
    let mut lat: Vec<f64> = range
        .clone()
        .filter(|&k| !sent[k].is_nan() && !arr.at[k].is_nan())
        .map(|k| (arr.at[k] - sent[k]) * 1e6)
        .collect();
    let expected = range.filter(|&k| !sent[k].is_nan()).count();
    let received = lat.len();
    let p = percentiles(&mut lat);
    json!({
        "sent": expected,
        "received": received,
        "lost": expected - received,
        "seq_gaps": arr.seq_gaps,
        "malformed": arr.malformed,
        "p50_us": p.map(|p| p.0),
        "p99_us": p.map(|p| p.1),
        "max_us": p.map(|p| p.2),
    })
}

fn h_at(t: f64) -> [f64; 4] {
    // a 1 mm, 0.5 Hz sine on tendons 1/3 (6.3 mm/s: well inside the rig's rate limit)
    let a = 1e-3 * (std::f64::consts::PI * t).sin();
    [a, 0.0, -a, 0.0]
}

fn subscribe_arrivals<T: tendon_joint_bridge::protocol::Payload + 'static>(
    session: &Session,
    key: &str,
    arrivals: Arc<Mutex<Arrivals>>,
    origin: Instant,
    rate: f64,
) -> Result<tendon_joint_bridge::zenoh::pubsub::Subscriber<()>, String> {
    let k = key.to_string();
    session
        .declare_subscriber(key.to_string())
        .callback(move |sample| {
            let now = origin.elapsed().as_secs_f64();
            let bytes = sample.payload().to_bytes();
            let mut a = lock(&arrivals);
            match decode::<T>(&k, &bytes) {
                Ok(p) => a.record(p.seq(), p.time(), rate, now),
                Err(_) => a.malformed += 1,
            }
        })
        .wait()
        .map_err(|e| format!("subscribing to {key}: {e}"))
}

/// Publish `n` samples at `rate` from `origin`, recording send times; bounded by `limit`.
fn paced_publish(
    out: &mut Outbox,
    n: usize,
    rate: f64,
    origin: Instant,
    limit: Duration,
    sent: &mut [f64],
    pb: &indicatif::ProgressBar,
) -> Result<(), String> {
    let start = Instant::now();
    for (k, slot) in sent.iter_mut().enumerate().take(n) {
        if start.elapsed() > limit {
            break;
        }
        let due = start + Duration::from_secs_f64(k as f64 / rate);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let t = k as f64 / rate;
        *slot = origin.elapsed().as_secs_f64();
        out.publish(|seq| TendonSample { seq, t, h: h_at(t) })
            .map_err(|e| e.to_string())?;
        if k % 100 == 0 {
            pb.set_position(k as u64);
        }
    }
    pb.set_position(n as u64);
    Ok(())
}

/// Wait until every sent sample in `range` has arrived, at most `timeout`.
fn settle(
    sent: &[f64],
    arrivals: &Mutex<Arrivals>,
    range: std::ops::Range<usize>,
    timeout: Duration,
) {
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline {
        let a = lock(arrivals);
        if range.clone().all(|k| sent[k].is_nan() || !a.at[k].is_nan()) {
            return;
        }
        drop(a);
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// (a) cmd/tendon -> measured/joint through an in-process lockstep rig.
fn rig_round_trip(args: &BenchArgs, n: usize) -> Result<Value, String> {
    let keys = Keys::new(RIG).expect("valid rig id");
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let mut rargs = RigArgs::with_listen(&endpoint);
    rargs.rig_id = RIG.into();
    rargs.lockstep = true;
    rargs.watchdog = 1.0;
    rargs.duration = Some(args.seconds + 30.0);
    let stop = Arc::new(AtomicBool::new(false));
    let (tx, rx) = mpsc::channel();
    let rig_stop = stop.clone();
    let rig_thread = std::thread::spawn(move || {
        rig::run(&rargs, Params::prototype(), rig_stop, |line| {
            let _ = tx.send(line.to_string());
        })
    });
    let ready = rx.recv_timeout(Duration::from_secs(15));
    let result = (|| -> Result<Value, String> {
        ready.map_err(|_| "the in-process rig did not become ready within 15 s".to_string())?;
        let session = open(&session_options(
            &endpoint,
            "",
            &None,
            Duration::from_secs(5),
        ))
        .map_err(|e| e.to_string())?;
        let r = (|| -> Result<Value, String> {
            let origin = Instant::now();
            let arrivals = Arc::new(Mutex::new(Arrivals::new(n)));
            let sub = subscribe_arrivals::<JointSample>(
                &session,
                &keys.measured_joint,
                arrivals.clone(),
                origin,
                args.rate,
            )?;
            let alive = Liveliness::watch(&session, &keys.alive_rig).map_err(|e| e.to_string())?;
            if !alive.wait_alive(Duration::from_secs(5)) {
                return Err("the rig's liveliness token did not appear within 5 s".into());
            }
            let mut out = Outbox::new(&session, &keys.cmd_tendon, Topic::CmdTendon)
                .map_err(|e| e.to_string())?;
            // let the subscription reach the rig
            std::thread::sleep(Duration::from_millis(200));
            let mut sent = vec![f64::NAN; n];
            let pb =
                tendon_joint_cli::progress::bar(n as u64, "cmd/tendon -> measured/joint", false);
            paced_publish(
                &mut out,
                n,
                args.rate,
                origin,
                Duration::from_secs_f64(args.seconds + 10.0),
                &mut sent,
                &pb,
            )?;
            pb.finish_and_clear();
            settle(&sent, &arrivals, 0..n, Duration::from_secs(2));
            drop(sub);
            let a = lock(&arrivals);
            Ok(report(&sent, &a, 0..n))
        })();
        let _ = close(&session);
        r
    })();
    stop.store(true, Ordering::SeqCst);
    let summary = rig_thread
        .join()
        .map_err(|_| "the in-process rig panicked".to_string())?;
    let mut v = result?;
    let s = summary?;
    v["rig"] = serde_json::to_value(&s).map_err(|e| e.to_string())?;
    Ok(v)
}

/// (b) measured/tendon -> twin/state through an FMU in shadow mode.
fn twin_round_trip(args: &BenchArgs, n: usize) -> Result<Value, String> {
    let keys = Keys::new(RIG).expect("valid rig id");
    let port = free_port()?;
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let session = open(&session_options(
        "",
        &endpoint,
        &None,
        Duration::from_secs(5),
    ))
    .map_err(|e| e.to_string())?;
    let r = (|| -> Result<Value, String> {
        let origin = Instant::now();
        let arrivals = Arc::new(Mutex::new(Arrivals::new(n)));
        let sub = subscribe_arrivals::<TwinState>(
            &session,
            &keys.twin_state,
            arrivals.clone(),
            origin,
            args.rate,
        )?;
        let alive = Liveliness::watch(&session, &keys.alive_twin).map_err(|e| e.to_string())?;
        let mut out = Outbox::new(&session, &keys.measured_tendon, Topic::MeasuredTendon)
            .map_err(|e| e.to_string())?;
        let rig_timeout = 5.0;
        let mut fmu = ShadowFmu::open(
            &args.fmu,
            &ShadowSettings {
                connect: endpoint.clone(),
                config: String::new(),
                rig_id: RIG.into(),
                rig_timeout,
                protocol: "native".into(),
                ros_namespace: String::new(),
                parameters: Vec::new(),
            },
        )?;
        if !alive.wait_alive(Duration::from_secs(5)) {
            return Err("the twin's liveliness token did not appear within 5 s".into());
        }
        std::thread::sleep(Duration::from_millis(200));
        let rate = args.rate;
        let seconds = args.seconds;
        let publisher = std::thread::spawn(move || {
            let mut sent = vec![f64::NAN; n];
            let pb =
                tendon_joint_cli::progress::bar(n as u64, "measured/tendon -> twin/state", false);
            let r = paced_publish(
                &mut out,
                n,
                rate,
                origin,
                Duration::from_secs_f64(seconds + 10.0),
                &mut sent,
                &pb,
            );
            pb.finish_and_clear();
            r.map(|_| sent)
        });
        // the FMU's steps end at t = k / rate, k = 1 .. n-1; each waits for sample k
        let limit = Duration::from_secs_f64(args.seconds + 20.0);
        let started = Instant::now();
        let mut step_error = None;
        for _ in 1..n {
            if started.elapsed() > limit {
                step_error = Some(format!("the FMU loop hit its time limit ({limit:?})"));
                break;
            }
            if let Err(e) = fmu.step(1.0 / rate) {
                step_error = Some(e);
                break;
            }
        }
        let sent = publisher
            .join()
            .map_err(|_| "the publisher thread panicked".to_string())??;
        settle(&sent, &arrivals, 1..n, Duration::from_secs(2));
        let _ = fmu.terminate();
        drop(fmu);
        drop(sub);
        let a = lock(&arrivals);
        let mut v = report(&sent, &a, 1..n);
        v["fmu"] = json!(args.fmu.display().to_string());
        v["fmu_steps_error"] = json!(step_error);
        Ok(v)
    })();
    let _ = close(&session);
    r
}

/// `tendon-joint bench-zenoh`: prints JSON.
pub fn main(args: &BenchArgs) -> Result<(), String> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0) {
        return Err(format!(
            "--seconds = {}: must be in (0, 3600]",
            args.seconds
        ));
    }
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 10_000.0) {
        return Err(format!("--rate = {}: must be in (0, 10000] Hz", args.rate));
    }
    let n = ((args.seconds * args.rate).round() as usize).max(2);
    let mut out = json!({
        "rate_hz": args.rate,
        "seconds": args.seconds,
        "samples": n,
        "endpoints": "tcp/127.0.0.1, scouting off",
    });
    let mut failed = Vec::new();
    if !args.skip_rig {
        out["cmd_tendon_to_measured_joint"] = match rig_round_trip(args, n) {
            Ok(v) => v,
            Err(e) => {
                failed.push(format!("(a) rig round trip: {e}"));
                json!({ "error": e })
            }
        };
    }
    if !args.skip_twin {
        out["measured_tendon_to_twin_state"] = match twin_round_trip(args, n) {
            Ok(v) => v,
            Err(e) => {
                failed.push(format!("(b) twin: {e}"));
                json!({ "error": e })
            }
        };
    }
    println!(
        "{}",
        serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
    );
    if failed.is_empty() {
        Ok(())
    } else {
        Err(failed.join("; "))
    }
}

/// Percentiles of `v` (sorted in place): p50, p99, max; `None` when empty.
pub fn percentiles(v: &mut [f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Some((at(0.5), at(0.99), v[v.len() - 1]))
}
