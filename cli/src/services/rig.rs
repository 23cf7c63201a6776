//! `tendon-joint rig`: a virtual rig that stands in for the physical one in demos and tests.
//!
//! It subscribes to `cmd/tendon`, holds the last accepted command on its actuators and runs the
//! prototype model (with friction, tracker noise and, optionally, layout errors) in a fixed-step
//! loop paced by the wall clock; the commands that came during a step are taken at its end. It
//! publishes `measured/tendon` (the h it holds from t on) and `measured/joint` (the tracker's q
//! and theta of the simulated joint at t) at `--rate` (measured/joint at `--tracker-rate` when
//! given), after each step, and faults on
//! `fault`: watchdog, position and rate limits, malformed payloads, lost commands.
//!
//! With `--lockstep` the model is not paced by the wall clock: each command advances it to the
//! command's t, and both measurements are published at once with that t (benchmarks, tests).

use super::session::{interrupt_flag, session_options};
use super::session::{Protocol, Ros2Args};
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tendon_joint::analysis::sensitivity::{displaced, tangent_basis};
use tendon_joint::calibration::RigParams;
use tendon_joint::control::tracker::{OpticalTracker, TrackerSpec, Xoshiro256pp};
use tendon_joint::geometry::layout::Point;
use tendon_joint::geometry::rotation::angles_from_quaternion;
use tendon_joint::geometry::rotation::quaternion_wxyz;
use tendon_joint::{Friction, Inputs, Layout, Model, Params, State, Vec3};
use tendon_joint_bridge::link::{close, declare_token, Ros2Node};
use tendon_joint_bridge::ros2::Ros2Topic;
use tendon_joint_bridge::{
    open, Fault, Inbox, JointSample, Keys, Outbox, TendonSample, Topic, DEFAULT_RIG,
};

/// Where the rig listens when neither --listen nor --config is given.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";
/// At most this many `malformed` faults per second (the count covers the rest).
const MALFORMED_FAULTS_PER_S: f64 = 10.0;
/// Lockstep: a gap between commands longer than this (s) is not integrated (the clock jumps).
const LOCKSTEP_MAX_GAP: f64 = 1.0;
/// Free-running: more than this many steps behind the wall clock, the model catches up in one
/// step instead of many.
const MAX_CATCH_UP_STEPS: u32 = 50;

/// Options of `tendon-joint rig`.
#[derive(Args, Clone, Debug)]
pub struct RigArgs {
    /// Endpoints to listen on, comma-separated. Default: those of --config, else tcp/127.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINTS")]
    pub listen: Option<String>,
    /// Endpoints to connect to (a router, another peer), comma-separated. Default: none.
    #[arg(long, default_value = "", value_name = "ENDPOINTS")]
    pub connect: String,
    /// A zenoh JSON5 configuration file (TLS, user/password, ACL). Scouting stays off.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Rig id: keys are tendonjoint/<RIG>/...
    #[arg(long, default_value = DEFAULT_RIG, value_name = "RIG")]
    pub rig_id: String,
    /// Publish rate of measured/tendon and measured/joint (Hz), at most 1 / --step.
    #[arg(long, default_value_t = 100.0, value_name = "HZ")]
    pub rate: f64,
    /// The tracker's frame rate (Hz): measured/joint is published at this rate, measured/tendon
    /// at --rate. At most --rate; default --rate. The paper's tracker runs at 20 Hz.
    #[arg(long, value_name = "HZ")]
    pub tracker_rate: Option<f64>,
    /// Model step (s) of the fixed-step loop.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub step: f64,
    /// Run this long (wall-clock s), then exit. Default: until Ctrl-C.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Watchdog deadline (s): no command for longer holds position and publishes a fault. Armed
    /// by the first command.
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    pub watchdog: f64,
    /// Position limit (m): a command with |h_n| above it is rejected.
    #[arg(long, default_value_t = 0.01, value_name = "M")]
    pub pos_limit: f64,
    /// Rate limit (m/s): a command moving some h_n faster than this from the last accepted one
    /// (by the commands' t) is rejected.
    #[arg(long, default_value_t = 0.05, value_name = "M_PER_S")]
    pub rate_limit: f64,
    /// Static friction coefficient mu_s of ball and socket (the prototype-like default 0.3).
    #[arg(long, default_value_t = 0.3)]
    pub mu_s: f64,
    /// Kinetic friction coefficient mu_k (the prototype-like default 0.25; <= mu_s).
    #[arg(long, default_value_t = 0.25)]
    pub mu_k: f64,
    /// Turn the tracker noise off (on by default: the paper's MicronTracker, 0.24 deg tilt and
    /// about 1 deg roll bounds; see control::tracker).
    #[arg(long)]
    pub no_tracker_noise: bool,
    /// Layout error (m): every tendon origin is displaced by this along a random tangent
    /// direction (seeded by --seed), the rig's model differs from the nominal one.
    #[arg(long, default_value_t = 0.0, value_name = "M")]
    pub layout_error: f64,
    /// Seed of the tracker noise and of the layout error.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A hidden truth (a params file: points, actuator offsets, EA, B, friction, link mass, as
    /// `calibrate` writes them): the rig runs it instead of the prototype (--layout, --mu-s,
    /// --mu-k and --layout-error then do not apply) and also publishes its true orientation on
    /// truth/joint (for tests of the calibration and the twin).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Advance the model to each command's t when it arrives and publish both measurements at
    /// once with that t, instead of running on the wall clock (benchmarks, tests).
    #[arg(long)]
    pub lockstep: bool,
    /// Print a JSON summary on exit (commands received, rejected, malformed, faults, ...).
    #[arg(long)]
    pub json_summary: bool,
    /// The protocol of commands and measurements: the native JSON keys, or ROS 2 (node
    /// tendon_rig: joint_states and tendon_states out, tendon_commands in; faults, truth/joint and
    /// the liveliness token stay native).
    #[arg(long, value_enum, default_value_t = Protocol::Native)]
    pub protocol: Protocol,
    /// The ROS 2 topics' names (with --protocol ros2).
    #[command(flatten)]
    pub ros2: Ros2Args,
}

impl RigArgs {
    /// The defaults, listening on `listen` (for the in-process rig of the benchmark).
    pub fn with_listen(listen: &str) -> RigArgs {
        RigArgs {
            listen: Some(listen.to_string()),
            connect: String::new(),
            config: None,
            rig_id: DEFAULT_RIG.into(),
            rate: 100.0,
            tracker_rate: None,
            step: 1e-3,
            duration: None,
            watchdog: 0.5,
            pos_limit: 0.01,
            rate_limit: 0.05,
            mu_s: 0.3,
            mu_k: 0.25,
            no_tracker_noise: false,
            layout_error: 0.0,
            seed: 1,
            truth: None,
            lockstep: false,
            json_summary: false,
            protocol: Protocol::Native,
            ros2: Ros2Args::default(),
        }
    }

    fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be finite and > 0"))
            }
        };
        pos("--rate", self.rate)?;
        if let Some(r) = self.tracker_rate {
            pos("--tracker-rate", r)?;
            if r > self.rate * (1.0 + 1e-9) {
                return Err(format!(
                    "--tracker-rate = {r} Hz is faster than --rate = {} Hz: measured/joint goes out with measured/tendon, at most as often",
                    self.rate
                ));
            }
        }
        pos("--step", self.step)?;
        pos("--watchdog", self.watchdog)?;
        pos("--pos-limit", self.pos_limit)?;
        pos("--rate-limit", self.rate_limit)?;
        if let Some(d) = self.duration {
            if !(d.is_finite() && d >= 0.0) {
                return Err(format!("--duration = {d}: must be finite and >= 0"));
            }
        }
        if !(self.layout_error.is_finite() && self.layout_error >= 0.0) {
            return Err(format!(
                "--layout-error = {}: must be finite and >= 0 m",
                self.layout_error
            ));
        }
        if self.rate * self.step > 1.0 + 1e-9 && !self.lockstep {
            return Err(format!(
                "--rate = {} Hz is faster than the model step --step = {} s allows (at most {} Hz)",
                self.rate,
                self.step,
                1.0 / self.step
            ));
        }
        Ok(())
    }
}

/// What the rig did, printed with --json-summary.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub rig_id: String,
    pub lockstep: bool,
    /// Wall-clock seconds the rig ran.
    pub duration: f64,
    /// Rig time at exit (s).
    pub rig_time: f64,
    /// Valid (decoded) commands.
    pub commands_received: u64,
    pub commands_accepted: u64,
    pub commands_rejected: u64,
    pub rejected_position_limit: u64,
    pub rejected_rate_limit: u64,
    /// Payloads on cmd/tendon that failed to decode (bad JSON, lengths, non-finite numbers).
    pub malformed: u64,
    /// Commands that went back in seq while the driver's stream went on as before (replayed or
    /// out of order): ignored, never held.
    pub out_of_order: u64,
    /// Commands missing by seq.
    pub lost: u64,
    /// Times the command seq went back (the driver restarted).
    pub restarts: u64,
    pub watchdog_trips: u64,
    /// Faults published, by any kind.
    pub faults: u64,
    pub samples_measured_tendon: u64,
    pub samples_measured_joint: u64,
    /// Model steps that failed (the state was held).
    pub model_errors: u64,
    /// The actuator positions held at exit (m).
    pub h: [f64; 4],
}

/// The rig's model: `--truth`'s (with its actuator offsets), else `params` (`--params`, or the
/// prototype on `--layout`) with the friction and layout error of the options.
pub fn rig_model(args: &RigArgs, params: Params) -> Result<Model, String> {
    if let Some(path) = &args.truth {
        if args.layout_error != 0.0 {
            return Err(
                "--truth and --layout-error: the truth already says where the points are".into(),
            );
        }
        let truth = RigParams::load(path).map_err(|e| format!("--truth: {e}"))?;
        let model = truth
            .model()
            .map_err(|e| format!("--truth {}: {e}", path.display()))?;
        if model.n_tendons() != 4 {
            return Err(format!(
                "--truth {}: the rig protocol carries 4 actuator positions; the truth has {} tendons",
                path.display(),
                model.n_tendons()
            ));
        }
        return Ok(model);
    }
    if params.layout.len() != 4 {
        return Err(format!(
            "the rig protocol carries 4 actuator positions; the layout has {} tendons",
            params.layout.len()
        ));
    }
    let layout =
        perturbed(&params.layout, args.layout_error, args.seed).map_err(|e| e.to_string())?;
    Model::new(Params {
        layout,
        friction: Friction {
            mu_static: args.mu_s,
            mu_kinetic: args.mu_k,
        },
        ..params
    })
    .map_err(|e| format!("rig model: {e} (check --mu-s / --mu-k / --layout-error)"))
}

/// `layout` with each origin displaced by `error` (m) along a random unit tangent, seeded.
pub fn perturbed(
    layout: &Layout,
    error: f64,
    seed: u64,
) -> Result<Layout, tendon_joint::LayoutError> {
    if error == 0.0 {
        return Ok(layout.clone());
    }
    // a stream of its own, not the tracker's
    let mut rng = Xoshiro256pp::seed_from_u64(seed ^ 0x6c61_796f_7574_6572);
    let mut l = layout.clone();
    for n in 0..layout.len() {
        let (e1, e2) = tangent_basis(&l.origins()[n]);
        let a = 2.0 * std::f64::consts::PI * rng.uniform();
        let d: Vec3 = e1 * a.cos() + e2 * a.sin();
        l = displaced(&l, n, Point::Origin, &d, error)?;
    }
    Ok(l)
}

struct Rig<'a> {
    args: &'a RigArgs,
    keys: Keys,
    model: Model,
    state: State,
    /// The positions the actuators hold (what the encoders read and measured/tendon publishes;
    /// the model adds its actuator offsets).
    inputs: Inputs,
    tracker: Option<OpticalTracker>,
    /// Rig time (s) from which the next measured/joint is due (--tracker-rate).
    next_frame: f64,
    /// truth/joint, with --truth.
    truth_out: Option<Outbox>,
    started: Instant,
    tendon_out: Outbox,
    joint_out: Outbox,
    fault_out: Outbox,
    cmd: Inbox<TendonSample>,
    /// The last accepted command and the rig time it was accepted at.
    accepted: Option<(TendonSample, f64)>,
    last_seq: Option<u64>,
    /// Wall time of the last valid command (the watchdog is armed once there is one).
    last_cmd_wall: Option<Instant>,
    tripped: bool,
    /// Malformed and out-of-order commands reported on `fault` so far, and when last.
    reported: [u64; 2],
    last_counted_fault: [Option<Instant>; 2],
    summary: Summary,
}

impl Rig<'_> {
    fn rig_time(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn fault(&mut self, kind: &str, detail: String, count: u64) {
        let t = if self.args.lockstep {
            self.state.time
        } else {
            self.rig_time()
        };
        let key = self.keys.cmd_tendon.clone();
        let kind = kind.to_string();
        match self.fault_out.publish(|seq| Fault {
            seq,
            t,
            kind: kind.clone(),
            key,
            detail: detail.clone(),
            count,
        }) {
            Ok(_) => self.summary.faults += 1,
            Err(e) => eprintln!(
                "rig {}: could not publish a fault ({kind}: {detail}): {e}",
                self.keys.rig
            ),
        }
    }

    /// One decoded command: seq bookkeeping, watchdog, limits, then hold it (or not).
    fn command(&mut self, c: TendonSample) {
        self.summary.commands_received += 1;
        let now = if self.args.lockstep {
            self.state.time
        } else {
            self.rig_time()
        };
        let mut restarted = false;
        if let Some(last) = self.last_seq {
            if c.seq > last + 1 {
                let missing = c.seq - last - 1;
                self.summary.lost += missing;
                let total = self.summary.lost;
                self.fault(
                    "lost",
                    format!(
                        "command seq {last} -> {}: {missing} command(s) missing ({total} so far)",
                        c.seq
                    ),
                    total,
                );
            } else if c.seq <= last {
                restarted = true;
                self.summary.restarts += 1;
                let n = self.summary.restarts;
                self.fault(
                    "restart",
                    format!(
                        "command seq went back {last} -> {}: the driver restarted",
                        c.seq
                    ),
                    n,
                );
            }
        }
        self.last_seq = Some(c.seq);
        self.last_cmd_wall = Some(Instant::now());
        if self.tripped {
            self.tripped = false;
            let trips = self.summary.watchdog_trips;
            self.fault(
                "watchdog_cleared",
                format!("commands resumed (seq {}); following them again", c.seq),
                trips,
            );
        }
        // position limit
        let lim = self.args.pos_limit;
        if let Some((n, v)) = c.h.iter().enumerate().find(|(_, v)| v.abs() > lim) {
            self.summary.commands_rejected += 1;
            self.summary.rejected_position_limit += 1;
            let count = self.summary.rejected_position_limit;
            let detail = format!(
                "tendon {}: h{} = {v} m exceeds the position limit {lim} m; command seq {} rejected, holding h = {:?}",
                n + 1,
                n + 1,
                c.seq,
                self.inputs.h
            );
            self.fault("position_limit", detail, count);
            return;
        }
        // rate limit, against the last accepted command (the first one has no reference)
        if let Some((prev, at)) = self.accepted {
            let dt_cmd = c.t - prev.t;
            let dt = if dt_cmd > 0.0 && !restarted {
                dt_cmd
            } else {
                (now - at).max(1e-9)
            };
            let rlim = self.args.rate_limit;
            let worst = (0..4)
                .map(|n| (n, (c.h[n] - prev.h[n]).abs() / dt))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .expect("4 tendons");
            if worst.1 > rlim {
                self.summary.commands_rejected += 1;
                self.summary.rejected_rate_limit += 1;
                let count = self.summary.rejected_rate_limit;
                let n = worst.0;
                let detail = format!(
                    "tendon {}: h{} moves {} -> {} m in {dt} s, {} m/s exceeds the rate limit {rlim} m/s; command seq {} rejected",
                    n + 1,
                    n + 1,
                    prev.h[n],
                    c.h[n],
                    worst.1,
                    c.seq
                );
                self.fault("rate_limit", detail, count);
                return;
            }
        }
        let candidate = Inputs {
            h: c.h.to_vec(),
            tau_ext: Vec3::zeros(),
        };
        if let Err(e) = self.model.check_inputs(&candidate) {
            self.summary.commands_rejected += 1;
            self.summary.rejected_position_limit += 1;
            let count = self.summary.rejected_position_limit;
            self.fault(
                "position_limit",
                format!("command seq {} rejected by the model: {e}", c.seq),
                count,
            );
            return;
        }
        self.inputs = candidate;
        self.accepted = Some((c, now));
        self.summary.commands_accepted += 1;
    }

    /// Report malformed and out-of-order commands counted since the last report, each kind at
    /// most 10 times per second.
    fn report_malformed(&mut self, force: bool) {
        let counts = self.cmd.counts();
        self.summary.malformed = counts.malformed;
        self.summary.out_of_order = counts.out_of_order;
        let kinds = [
            ("malformed", counts.malformed),
            ("out_of_order", counts.out_of_order),
        ];
        for (k, (kind, total)) in kinds.into_iter().enumerate() {
            if total == self.reported[k] {
                continue;
            }
            let due = self.last_counted_fault[k].is_none_or(|t| {
                t.elapsed() >= Duration::from_secs_f64(1.0 / MALFORMED_FAULTS_PER_S)
            });
            if !(due || force) {
                continue;
            }
            let new = total - self.reported[k];
            self.reported[k] = total;
            self.last_counted_fault[k] = Some(Instant::now());
            let detail = if k == 0 {
                format!(
                    "{new} malformed command payload(s) ignored ({total} so far); last: {}",
                    counts.last_error.clone().unwrap_or_default()
                )
            } else {
                format!("{new} replayed or out-of-order command(s) ignored ({total} so far)")
            };
            self.fault(kind, detail, total);
        }
    }

    fn check_watchdog(&mut self) {
        if self.tripped {
            return;
        }
        if let Some(last) = self.last_cmd_wall {
            let quiet = last.elapsed().as_secs_f64();
            if quiet > self.args.watchdog {
                self.tripped = true;
                self.summary.watchdog_trips += 1;
                let n = self.summary.watchdog_trips;
                let detail = format!(
                    "no command for {quiet:.3} s (deadline {} s); holding h = {:?}",
                    self.args.watchdog, self.inputs.h
                );
                self.fault("watchdog", detail, n);
            }
        }
    }

    /// Advance the model by `dt` with the held h; a failing step is reported and skipped.
    fn advance(&mut self, dt: f64) {
        let to = self.state.time + dt;
        if let Err(e) = self.model.step(&mut self.state, dt, &self.inputs) {
            self.summary.model_errors += 1;
            let n = self.summary.model_errors;
            if n <= 10 || n.is_power_of_two() {
                self.fault(
                    "model",
                    format!(
                        "the rig model's step at t = {} s failed: {e}; state held",
                        self.state.time
                    ),
                    n,
                );
            }
        }
        self.state.time = to;
    }

    /// Publish measured/tendon (and truth/joint) at rig time `t`, and measured/joint when a
    /// tracker frame is due (--tracker-rate).
    fn publish(&mut self, t: f64) {
        let h: [f64; 4] = std::array::from_fn(|n| self.inputs.h[n]);
        match self.tendon_out.publish(|seq| TendonSample { seq, t, h }) {
            Ok(_) => self.summary.samples_measured_tendon += 1,
            Err(e) => eprintln!("rig {}: {e}", self.keys.rig),
        }
        if let Some(out) = &mut self.truth_out {
            let (q, theta) = (
                quaternion_wxyz(&self.state.q),
                angles_from_quaternion(&self.state.q),
            );
            if let Err(e) = out.publish(|seq| JointSample { seq, t, q, theta }) {
                eprintln!("rig {}: {e}", self.keys.rig);
            }
        }
        if let Some(rate) = self.args.tracker_rate {
            if t < self.next_frame - 1e-9 {
                return;
            }
            // frames on the tracker's own clock (k / rate), a missed one not made up
            self.next_frame += 1.0 / rate;
            if self.next_frame <= t {
                self.next_frame = t + 1.0 / rate;
            }
        }
        // the tracker sees the joint through its registration (the identity unless the params
        // or the truth give one); truth/joint stays in F and M
        let seen = self.model.params().registration.seen(&self.state.q);
        let (theta, q) = match &mut self.tracker {
            Some(tr) => {
                let (theta, q) = tr.measure(&seen);
                (theta, quaternion_wxyz(&q))
            }
            None => (angles_from_quaternion(&seen), quaternion_wxyz(&seen)),
        };
        match self
            .joint_out
            .publish(|seq| JointSample { seq, t, q, theta })
        {
            Ok(_) => self.summary.samples_measured_joint += 1,
            Err(e) => eprintln!("rig {}: {e}", self.keys.rig),
        }
    }

    fn lockstep_command(&mut self, c: TendonSample) {
        let gap = c.t - self.state.time;
        if gap > 1e-12 {
            if gap <= LOCKSTEP_MAX_GAP {
                self.advance(gap);
            } else {
                self.advance(LOCKSTEP_MAX_GAP);
            }
            self.state.time = c.t;
        }
        self.command(c);
        self.publish(c.t);
    }
}

/// The rig's ROS 2 node name (`--protocol ros2`).
pub const ROS2_NODE: &str = "tendon_rig";

/// Run the rig until `stop` is raised or `args.duration` has passed; `ready` gets the ready line
/// once the session, subscriber, publishers and token are declared.
pub fn run(
    args: &RigArgs,
    params: Params,
    stop: Arc<AtomicBool>,
    ready: impl FnOnce(&str),
) -> Result<Summary, String> {
    args.validate()?;
    let keys = Keys::new(&args.rig_id).map_err(|e| format!("--rig-id: {e}"))?;
    let model = rig_model(args, params)?;
    let tracker = if args.no_tracker_noise {
        None
    } else {
        Some(OpticalTracker::new(TrackerSpec::paper(), args.seed).map_err(|e| e.to_string())?)
    };
    let listen = match (&args.listen, &args.config) {
        (Some(l), _) => l.clone(),
        (None, Some(_)) => String::new(),
        (None, None) => DEFAULT_LISTEN.to_string(),
    };
    let opts = session_options(&args.connect, &listen, &args.config, Duration::from_secs(5));
    let session = open(&opts).map_err(|e| e.to_string())?;
    let result = (|| -> Result<Summary, String> {
        let mut node = match args.protocol {
            Protocol::Native => None,
            Protocol::Ros2 => Some(
                Ros2Node::new(&session, &args.ros2.names(&keys.rig)?, ROS2_NODE)
                    .map_err(|e| e.to_string())?,
            ),
        };
        let cmd = Inbox::<TendonSample>::new(true);
        let (subscriber, _cmd_token) = match &mut node {
            None => (
                cmd.subscribe(&session, &keys.cmd_tendon)
                    .map_err(|e| e.to_string())?,
                None,
            ),
            Some(node) => {
                let names = node.names().clone();
                let (sub, token) = cmd
                    .subscribe_ros2(node, Ros2Topic::TendonCommands, move |key, m, a| {
                        names.tendon_sample(key, m, a)
                    })
                    .map_err(|e| e.to_string())?;
                (sub, Some(token))
            }
        };
        let (tendon_out, joint_out) = match &mut node {
            None => (
                Outbox::new(&session, &keys.measured_tendon, Topic::MeasuredTendon),
                Outbox::new(&session, &keys.measured_joint, Topic::MeasuredJoint),
            ),
            Some(node) => (
                Outbox::ros2(node, Ros2Topic::TendonStates),
                Outbox::ros2(node, Ros2Topic::JointStates),
            ),
        };
        let (tendon_out, joint_out) = (
            tendon_out.map_err(|e| e.to_string())?,
            joint_out.map_err(|e| e.to_string())?,
        );
        let fault_out =
            Outbox::new(&session, &keys.fault, Topic::Fault).map_err(|e| e.to_string())?;
        let truth_out = match &args.truth {
            Some(_) => Some(
                Outbox::new(&session, &keys.truth_joint, Topic::TruthJoint)
                    .map_err(|e| e.to_string())?,
            ),
            None => None,
        };
        let token = declare_token(&session, &keys.alive_rig).map_err(|e| e.to_string())?;
        let n = model.n_tendons();
        let state = model.initial_state([0.0; 3], Vec3::zeros());
        let mut rig = Rig {
            args,
            keys: keys.clone(),
            model,
            state,
            inputs: Inputs::zeros(n),
            tracker,
            next_frame: 0.0,
            truth_out,
            started: Instant::now(),
            tendon_out,
            joint_out,
            fault_out,
            cmd,
            accepted: None,
            last_seq: None,
            last_cmd_wall: None,
            tripped: false,
            reported: [0; 2],
            last_counted_fault: [None; 2],
            summary: Summary {
                rig_id: keys.rig.clone(),
                lockstep: args.lockstep,
                ..Summary::default()
            },
        };
        let where_ = match (&args.config, listen.is_empty()) {
            (_, false) => listen.clone(),
            (Some(p), true) => format!("the endpoints of {}", p.display()),
            (None, true) => format!("no endpoint (connected to {:?})", opts.connect),
        };
        ready(&format!(
            "rig {} listening on {}{}{}",
            keys.rig,
            where_,
            if args.lockstep { " (lockstep)" } else { "" },
            match &node {
                Some(n) => format!(
                    " (ROS 2, domain {}, {})",
                    n.names().domain,
                    n.names().namespace
                ),
                None => String::new(),
            }
        ));
        let deadline = args.duration.map(Duration::from_secs_f64);
        let period = 1.0 / args.rate;
        let mut next_pub = 0.0;
        loop {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let elapsed = rig.started.elapsed();
            if deadline.is_some_and(|d| elapsed >= d) {
                break;
            }
            if args.lockstep {
                rig.cmd
                    .wait_for(Duration::from_millis(10), |q| !q.is_empty());
                for c in rig.cmd.drain() {
                    rig.lockstep_command(c);
                }
            } else {
                // fixed steps up to the wall clock. The commands that came are taken at each
                // step's end, before publishing: measured/tendon at t is then what the actuators
                // hold from t on, as in lockstep and as `calibrate` and the twin read it (taken
                // before the step, they were held over the step that ended at the t published,
                // one step early, which the fit read as dynamics)
                let now = rig.rig_time();
                let mut steps = 0;
                while rig.state.time + args.step <= now + 1e-12 {
                    if steps >= MAX_CATCH_UP_STEPS {
                        let behind = now - rig.state.time;
                        rig.advance(behind);
                        break;
                    }
                    rig.advance(args.step);
                    steps += 1;
                    for c in rig.cmd.drain() {
                        rig.command(c);
                    }
                    // published after the step: the pose at t and the positions held from t on
                    if rig.state.time >= next_pub - 1e-9 {
                        let t = rig.state.time;
                        rig.publish(t);
                        next_pub += period;
                        if next_pub < rig.state.time {
                            next_pub = rig.state.time + period;
                        }
                    }
                }
                // wait for the next step (the commands wait for its end)
                let due = rig.started + Duration::from_secs_f64(rig.state.time + args.step);
                let wait = due.saturating_duration_since(Instant::now());
                if !wait.is_zero() {
                    std::thread::sleep(wait);
                }
            }
            rig.report_malformed(false);
            rig.check_watchdog();
        }
        // the last counts, then withdraw
        for c in rig.cmd.drain() {
            if args.lockstep {
                rig.lockstep_command(c);
            } else {
                rig.command(c);
            }
        }
        rig.report_malformed(true);
        let counts = rig.cmd.counts();
        rig.summary.malformed = counts.malformed;
        rig.summary.out_of_order = counts.out_of_order;
        rig.summary.duration = rig.started.elapsed().as_secs_f64();
        rig.summary.rig_time = rig.state.time;
        rig.summary.h = std::array::from_fn(|n| rig.inputs.h[n]);
        let summary = rig.summary.clone();
        drop(rig);
        drop(subscriber);
        drop(token);
        Ok(summary)
    })();
    let closed = close(&session);
    let summary = result?;
    closed.map_err(|e| e.to_string())?;
    Ok(summary)
}

/// `tendon-joint rig`.
pub fn main(args: &RigArgs, params: Params) -> Result<(), String> {
    let stop = interrupt_flag();
    let summary = run(args, params, stop, |line| {
        println!("{line}");
        let _ = std::io::stdout().flush();
    })?;
    if args.json_summary {
        println!(
            "{}",
            serde_json::to_string(&summary).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "rig {} stopped after {:.3} s: {} commands ({} accepted, {} rejected), {} malformed, {} lost, {} watchdog trips, {} faults, {} + {} samples published",
            summary.rig_id,
            summary.duration,
            summary.commands_received,
            summary.commands_accepted,
            summary.commands_rejected,
            summary.malformed,
            summary.lost,
            summary.watchdog_trips,
            summary.faults,
            summary.samples_measured_tendon,
            summary.samples_measured_joint
        );
    }
    Ok(())
}
