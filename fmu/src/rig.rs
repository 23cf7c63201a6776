//! The Zenoh rig bridge of the TendonJoint FMU (contracts.md section 5): an optional part of the
//! plant ([`crate::models::plant`]).
//!
//! - `zenoh_mode = off` (the default): nothing here runs and no socket is opened.
//! - `drive`: each doStep publishes its h inputs on `cmd/tendon` (seq, t = the step's start),
//!   integrates the model beside the rig as usual, and reports the rig's latest `measured/joint`
//!   and `measured/tendon` samples in meas_theta1..3, meas_h1..4, meas_age and rig_alive.
//! - `shadow`: the h inputs are ignored. The FMU follows the rig's `measured/tendon` stream in
//!   the rig's time (the first sample received is the FMU's start time), holding each sample
//!   until the next (zero-order hold). A step to t waits up to `rig_timeout` for a sample at or
//!   after t, so a shadow run is a deterministic function of the stream. It publishes
//!   `twin/state` at each step's end and `twin/residual` for each `measured/joint` sample, at
//!   that sample's time (the integration is split there when the sample arrives in time): the
//!   sample minus the prediction as the tracker sees it, through the registration `reg_base_*`
//!   and `reg_marker_*` (twin/state stays in the joint's frames F and M).
//!
//! The session opens at exitInitializationMode and closes at terminate, reset and
//! freeInstance: subscribers undeclared, token withdrawn, links closed. Zenoh keeps a global
//! runtime whose threads outlive a session, so the shared library is linked with `-z nodelete`
//! (fmu/build.rs): an importer's dlclose leaves it mapped instead of unmapping running code.

use crate::error::{BridgeError, FmuResult};
use tendon_joint::{Inputs, Model, State};

/// The bridge mode, from the `zenoh_mode` parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    Off,
    Drive,
    Shadow,
}

impl ZenohMode {
    /// Parse `zenoh_mode`; anything but off, drive or shadow is refused, naming the parameter.
    pub fn parse(s: &str) -> Result<ZenohMode, BridgeError> {
        match s {
            "off" => Ok(ZenohMode::Off),
            "drive" => Ok(ZenohMode::Drive),
            "shadow" => Ok(ZenohMode::Shadow),
            other => Err(BridgeError::Mode(other.to_string())),
        }
    }
}

/// The protocol on the wire, from the `zenoh_protocol` parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireProtocol {
    /// The rig protocol's JSON keys.
    Native,
    /// ROS 2 over Zenoh (rmw_zenoh's wire format).
    Ros2,
}

impl WireProtocol {
    /// Parse `zenoh_protocol`; anything but native or ros2 is refused, naming the parameter.
    pub fn parse(s: &str) -> Result<WireProtocol, BridgeError> {
        match s {
            "native" => Ok(WireProtocol::Native),
            "ros2" => Ok(WireProtocol::Ros2),
            other => Err(BridgeError::Protocol(other.to_string())),
        }
    }
}

/// The bridge parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub mode: ZenohMode,
    pub connect: String,
    pub config: String,
    pub rig_id: String,
    pub realtime: bool,
    /// rig_timeout, s.
    pub timeout: f64,
    pub protocol: WireProtocol,
    /// ros_namespace (empty: /<rig_id>).
    pub ros_namespace: String,
}

impl Settings {
    /// The settings as parameter assignments, for messages.
    pub fn describe(&self) -> String {
        format!(
            "zenoh_mode = {:?}, rig_id = {}, zenoh_connect = {}, zenoh_config = {}, realtime = {}, rig_timeout = {} s, zenoh_protocol = {:?}, ros_namespace = {}",
            self.mode,
            self.rig_id,
            self.connect,
            self.config,
            self.realtime,
            self.timeout,
            self.protocol,
            self.ros_namespace
        )
    }
}

/// The rig's latest measurements, as the FMU outputs them.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measured {
    pub theta: [f64; 3],
    pub h: [f64; 4],
    /// Seconds since the latest sample (either topic), or since the session opened.
    pub age: f64,
    pub alive: bool,
}

#[cfg(not(feature = "zenoh"))]
mod live {
    use super::*;

    /// Without the `zenoh` feature there is no bridge: any mode but off is refused.
    pub struct Link;

    impl Link {
        pub fn open(_s: &Settings, _start_time: f64) -> Result<Link, BridgeError> {
            Err(BridgeError::NotBuilt)
        }
        pub fn step(
            &mut self,
            _m: &Model,
            _s: &mut State,
            _i: &mut Inputs,
            _t: f64,
            _dt: f64,
        ) -> FmuResult {
            Ok(())
        }
        pub fn measured(&self) -> Measured {
            Measured::default()
        }
        pub fn take_notes(&mut self) -> Vec<String> {
            Vec::new()
        }
        pub fn close(self) -> Result<(), BridgeError> {
            Ok(())
        }
    }
}

#[cfg(feature = "zenoh")]
mod live {
    use super::*;
    use crate::error::{FmuError, StepSite};
    use std::collections::VecDeque;
    use std::time::{Duration, Instant};
    use tendon_joint::Outputs;
    use tendon_joint_bridge::link::{close, declare_token, parse_endpoints, Ros2Node};
    use tendon_joint_bridge::protocol::rotation_angle;
    use tendon_joint_bridge::ros2::{Ros2Names, Ros2Topic};
    use tendon_joint_bridge::zenoh::{self, Wait};
    use tendon_joint_bridge::{
        open, Inbox, JointSample, Keys, Liveliness, Options, Outbox, Residual, Session,
        TendonSample, Topic, TwinState,
    };

    /// Rig times within this of a step's end count as at the end (float noise of t + dt).
    const TIME_EPS: f64 = 1e-9;

    /// The index of the first queued sample that starts a restarted stream: its seq or t goes
    /// back from the sample before it (the held sample, for the first one). The samples before
    /// it are the old stream's last. Anywhere in the queue, not only at its front: a rig that
    /// restarts at once sends its first samples behind the old stream's last.
    pub(crate) fn restart_index(
        hold: Option<TendonSample>,
        queue: &VecDeque<TendonSample>,
    ) -> Option<usize> {
        let mut prev = hold?;
        for (i, s) in queue.iter().enumerate() {
            if s.seq <= prev.seq || s.t < prev.t {
                return Some(i);
            }
            prev = *s;
        }
        None
    }
    /// Predictions kept for late measured/joint samples (a few seconds at 1 kHz).
    const HISTORY: usize = 4096;

    /// An open bridge.
    pub struct Link {
        mode: ZenohMode,
        realtime: bool,
        timeout: Duration,
        /// Declared last, dropped first: publishers, subscribers, token, then the session.
        cmd: Option<Outbox>,
        twin: Option<Outbox>,
        residual: Option<Outbox>,
        tendon: Inbox<TendonSample>,
        joint: Inbox<JointSample>,
        subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
        /// zenoh_protocol = ros2: the node, and its subscriptions' tokens.
        ros2_tokens: Vec<zenoh::liveliness::LivelinessToken>,
        ros2_node: Option<Ros2Node>,
        alive: Option<Liveliness>,
        token: Option<zenoh::liveliness::LivelinessToken>,
        session: Option<Session>,
        opened: Instant,
        /// Wall-clock pacing origin: (wall time, FMU time).
        pace: Option<(Instant, f64)>,
        // ---- shadow
        start_time: f64,
        /// Rig time of the FMU's start time (set by the first sample, reset at a rig restart).
        anchor: Option<f64>,
        /// The sample being held and the last seq seen.
        hold: Option<TendonSample>,
        /// Joint samples not yet compared, each with the number of the rig stream it belongs to.
        pending_joint: VecDeque<(u64, JointSample)>,
        /// Restarts of the rig's measured/tendon stream followed so far (the stream's number).
        tendon_stream: u64,
        /// Restarts seen in the measured/joint stream, and its last seq.
        joint_stream: u64,
        last_joint_seq: Option<u64>,
        /// (FMU time, theta, q) of recent predictions, for late joint samples.
        history: VecDeque<(f64, [f64; 3], [f64; 4])>,
        waiting: bool,
        notes: Vec<String>,
    }

    /// The ROS 2 names of the bridge: ros_namespace (empty: /<rig_id>), the domain of the
    /// environment's ROS_DOMAIN_ID (0 when unset), as a ROS 2 program takes it.
    fn ros2_names(s: &Settings) -> Result<Ros2Names, BridgeError> {
        let mut names = Ros2Names::for_rig(&s.rig_id);
        if !s.ros_namespace.is_empty() {
            names.namespace = s.ros_namespace.clone();
        }
        if let Ok(d) = std::env::var("ROS_DOMAIN_ID") {
            names.domain = d.trim().parse().map_err(|_| {
                BridgeError::Ros2Names(format!(
                    "ROS_DOMAIN_ID = {d:?} in the environment is not a domain id (0-232)"
                ))
            })?;
        }
        names
            .validate()
            .map_err(|e| BridgeError::Ros2Names(e.replace("ros_domain", "ROS_DOMAIN_ID")))?;
        Ok(names)
    }

    /// q (w, x, y, z) of the contract's angles, for the joint_states the bridge decodes.
    fn quaternion_of(theta: [f64; 3]) -> [f64; 4] {
        tendon_joint::geometry::rotation::quaternion_wxyz(
            &tendon_joint::geometry::rotation::quaternion_from_angles(theta),
        )
    }

    fn bridge_err(e: tendon_joint_bridge::BridgeError) -> FmuError {
        FmuError::Bridge(BridgeError::Zenoh(e))
    }

    impl Link {
        /// Open the session of `s` (bounded by rig_timeout): publishers, subscribers, tokens.
        pub fn open(s: &Settings, start_time: f64) -> Result<Link, BridgeError> {
            let keys = Keys::new(&s.rig_id).map_err(BridgeError::RigId)?;
            if !(s.timeout.is_finite() && s.timeout > 0.0) {
                return Err(BridgeError::Timeout(s.timeout));
            }
            let timeout = Duration::from_secs_f64(s.timeout);
            let connect = parse_endpoints(&s.connect);
            if connect.is_empty() && s.config.is_empty() {
                return Err(BridgeError::NowhereToConnect);
            }
            let opts = Options {
                connect,
                config_file: (!s.config.is_empty()).then(|| s.config.clone().into()),
                timeout,
                ..Options::default()
            };
            let session = open(&opts)?;
            let tendon = Inbox::new(s.mode == ZenohMode::Shadow);
            let joint = Inbox::new(s.mode == ZenohMode::Shadow);
            let mut subscribers = Vec::new();
            let mut link = Link {
                mode: s.mode,
                realtime: s.realtime,
                timeout,
                cmd: None,
                twin: None,
                residual: None,
                tendon: tendon.clone(),
                joint: joint.clone(),
                subscribers: Vec::new(),
                ros2_tokens: Vec::new(),
                ros2_node: None,
                alive: None,
                token: None,
                session: None,
                opened: Instant::now(),
                pace: None,
                start_time,
                anchor: None,
                hold: None,
                pending_joint: VecDeque::new(),
                tendon_stream: 0,
                joint_stream: 0,
                last_joint_seq: None,
                history: VecDeque::new(),
                waiting: false,
                notes: Vec::new(),
            };
            let declared = (|| -> Result<(), BridgeError> {
                link.alive = Some(Liveliness::watch(&session, &keys.alive_rig)?);
                if s.protocol == WireProtocol::Ros2 {
                    return link.declare_ros2(s, &session, &mut subscribers, &keys);
                }
                subscribers.push(tendon.subscribe(&session, &keys.measured_tendon)?);
                subscribers.push(joint.subscribe(&session, &keys.measured_joint)?);
                match s.mode {
                    ZenohMode::Drive => {
                        link.cmd = Some(Outbox::new(&session, &keys.cmd_tendon, Topic::CmdTendon)?);
                        link.token = Some(declare_token(&session, &keys.alive_driver)?);
                    }
                    ZenohMode::Shadow => {
                        link.twin =
                            Some(Outbox::new(&session, &keys.twin_state, Topic::TwinState)?);
                        link.residual = Some(Outbox::new(
                            &session,
                            &keys.twin_residual,
                            Topic::TwinResidual,
                        )?);
                        link.token = Some(declare_token(&session, &keys.alive_twin)?);
                    }
                    ZenohMode::Off => unreachable!("no link is opened in mode off"),
                }
                Ok(())
            })();
            link.subscribers = subscribers;
            link.session = Some(session);
            if let Err(e) = declared {
                let _ = link.close();
                return Err(e);
            }
            link.notes.push(format!(
                "zenoh bridge open in {:?} mode for rig {} (connect {:?})",
                s.mode, keys.rig, opts.connect
            ));
            Ok(link)
        }

        /// zenoh_protocol = ros2: a node (tendon_twin in shadow mode, tendon_driver in drive
        /// mode) that subscribes tendon_states and joint_states and publishes twin/joint_states
        /// and twin/residual, or tendon_commands. The liveliness tokens alive/* stay native.
        fn declare_ros2(
            &mut self,
            s: &Settings,
            session: &Session,
            subscribers: &mut Vec<zenoh::pubsub::Subscriber<()>>,
            keys: &Keys,
        ) -> Result<(), BridgeError> {
            let names = ros2_names(s)?;
            let name = match s.mode {
                ZenohMode::Drive => "tendon_driver",
                _ => "tendon_twin",
            };
            let mut node = Ros2Node::new(session, &names, name)?;
            let n = names.clone();
            let (sub, token) = self.tendon.subscribe_ros2(
                &mut node,
                Ros2Topic::TendonStates,
                move |k, m, a| n.tendon_sample(k, m, a),
            )?;
            subscribers.push(sub);
            self.ros2_tokens.push(token);
            let n = names.clone();
            let (sub, token) =
                self.joint
                    .subscribe_ros2(&mut node, Ros2Topic::JointStates, move |k, m, a| {
                        n.joint_sample(k, m, a, quaternion_of)
                    })?;
            subscribers.push(sub);
            self.ros2_tokens.push(token);
            match s.mode {
                ZenohMode::Drive => {
                    self.cmd = Some(Outbox::ros2(&mut node, Ros2Topic::TendonCommands)?);
                    self.token = Some(declare_token(session, &keys.alive_driver)?);
                }
                ZenohMode::Shadow => {
                    self.twin = Some(Outbox::ros2(&mut node, Ros2Topic::TwinJointStates)?);
                    self.residual = Some(Outbox::ros2(&mut node, Ros2Topic::TwinResidual)?);
                    self.token = Some(declare_token(session, &keys.alive_twin)?);
                }
                ZenohMode::Off => unreachable!("no link is opened in mode off"),
            }
            self.ros2_node = Some(node);
            Ok(())
        }

        /// Messages for the log since the last call.
        pub fn take_notes(&mut self) -> Vec<String> {
            std::mem::take(&mut self.notes)
        }

        /// The rig's latest measurements.
        pub fn measured(&self) -> Measured {
            let j = self.joint.latest();
            let t = self.tendon.latest();
            let newest = [j.as_ref().map(|x| x.1), t.as_ref().map(|x| x.1)]
                .into_iter()
                .flatten()
                .max()
                .unwrap_or(self.opened);
            Measured {
                theta: j.map(|x| x.0.theta).unwrap_or_default(),
                h: match self.mode {
                    // shadow: the sample the model holds (what it follows)
                    ZenohMode::Shadow => self
                        .hold
                        .map(|s| s.h)
                        .or(t.map(|x| x.0.h))
                        .unwrap_or_default(),
                    _ => t.map(|x| x.0.h).unwrap_or_default(),
                },
                age: newest.elapsed().as_secs_f64(),
                alive: self.alive.as_ref().map(|a| a.alive()).unwrap_or(false),
            }
        }

        /// One doStep from t by dt.
        pub fn step(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &mut Inputs,
            t: f64,
            dt: f64,
        ) -> FmuResult {
            match self.mode {
                ZenohMode::Drive => {
                    let h: [f64; 4] = std::array::from_fn(|k| inputs.h[k]);
                    self.cmd
                        .as_mut()
                        .expect("drive mode has a command publisher")
                        .publish(|seq| TendonSample { seq, t, h })
                        .map_err(bridge_err)?;
                    model
                        .step(sim, dt, inputs)
                        .map_err(FmuError::step_failed(t, dt, sim, inputs))?;
                }
                ZenohMode::Shadow => self.shadow_step(model, sim, inputs, t, dt)?,
                ZenohMode::Off => unreachable!("no link is opened in mode off"),
            }
            if self.realtime {
                self.pace_to(t + dt);
            }
            Ok(())
        }

        /// Sleep until the wall clock has advanced as far as FMU time since pacing began.
        fn pace_to(&mut self, t_end: f64) {
            let (wall0, t0) = *self.pace.get_or_insert((Instant::now(), t_end));
            let due = wall0 + Duration::from_secs_f64((t_end - t0).max(0.0));
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            } else if now - due > Duration::from_millis(100) {
                // more than 100 ms behind: do not race to catch up, start pacing afresh
                self.notes.push(format!(
                    "realtime: {:.3} s behind the wall clock at t = {t_end} s; pacing restarts",
                    (now - due).as_secs_f64()
                ));
                self.pace = Some((now, t_end));
            }
        }

        fn rig_time(&self, fmu_t: f64) -> f64 {
            self.anchor.unwrap_or(0.0) + (fmu_t - self.start_time)
        }

        fn fmu_time(&self, rig_t: f64) -> f64 {
            self.start_time + (rig_t - self.anchor.unwrap_or(0.0))
        }

        /// Integrate to FMU time `to` (nothing if already within TIME_EPS of it). `step`: the
        /// communication step (t, dt) when `to` is its end, so that a step with no split
        /// integrates over exactly dt, as in off mode (bit-identical to an offline run).
        fn advance(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &Inputs,
            to: f64,
            step: Option<(f64, f64)>,
        ) -> FmuResult<Outputs> {
            let d = match step {
                Some((t, dt)) if sim.time == t => dt,
                _ => to - sim.time,
            };
            if d > TIME_EPS {
                let from = sim.time;
                model.step(sim, d, inputs).map_err(|source| {
                    FmuError::Bridge(BridgeError::ShadowStep {
                        from,
                        to,
                        source,
                        site: StepSite::new(sim, inputs),
                    })
                })?;
            }
            let o = model.outputs(sim, inputs);
            if self.history.len() >= HISTORY {
                self.history.pop_front();
            }
            self.history.push_back((sim.time, o.theta, o.q));
            Ok(o)
        }

        /// twin/residual: the sample `j` minus the prediction (`theta`, `q` in F and M) as the
        /// tracker sees it through `model`'s registration.
        fn publish_residual(
            &mut self,
            model: &Model,
            j: &JointSample,
            theta: [f64; 3],
            q: [f64; 4],
        ) -> FmuResult {
            let (theta, q) = model.params().registration.seen_outputs(theta, q);
            let dtheta = std::array::from_fn(|i| j.theta[i] - theta[i]);
            let angle = rotation_angle(j.q, q);
            let t = j.t;
            self.residual
                .as_mut()
                .expect("shadow mode has a residual publisher")
                .publish(|seq| Residual {
                    seq,
                    t,
                    dtheta,
                    angle,
                })
                .map_err(bridge_err)?;
            Ok(())
        }

        /// The prediction recorded nearest to FMU time `t` (late joint samples).
        fn prediction_near(&self, t: f64) -> Option<([f64; 3], [f64; 4])> {
            self.history
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))
                .map(|e| (e.1, e.2))
        }

        fn shadow_step(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &mut Inputs,
            t: f64,
            dt: f64,
        ) -> FmuResult {
            // the first sample anchors the rig's time to the FMU's start time
            if self.anchor.is_none() {
                if !self.tendon.wait_for(self.timeout, |q| !q.is_empty()) {
                    self.note_wait(t, "no measured/tendon sample has arrived yet");
                    return self.hold_through(model, sim, inputs, t, dt);
                }
                let s0 = self.tendon.pop_front().expect("waited for a sample");
                self.anchor = Some(s0.t - (t - self.start_time));
                self.hold = Some(s0);
                inputs.h.copy_from_slice(&s0.h);
            }
            self.shadow_samples(model, sim, inputs, t, dt)
        }

        fn note_wait(&mut self, t: f64, why: &str) {
            if !self.waiting {
                self.notes.push(format!(
                    "shadow: {why} after waiting {:.3} s (rig_timeout) at t = {t} s; holding the last sample",
                    self.timeout.as_secs_f64()
                ));
            }
            self.waiting = true;
        }

        fn hold_through(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &Inputs,
            t: f64,
            dt: f64,
        ) -> FmuResult {
            let to = t + dt;
            let o = self.advance(model, sim, inputs, to, Some((t, dt)))?;
            self.publish_state(sim, &o)
        }

        fn publish_state(&mut self, sim: &State, o: &Outputs) -> FmuResult {
            let t = self.rig_time(sim.time);
            let omega = [o.omega[0], o.omega[1], o.omega[2]];
            let tension: [f64; 4] = std::array::from_fn(|k| o.tensions[k]);
            let arc_length: [f64; 4] = std::array::from_fn(|k| o.arc_lengths[k]);
            self.twin
                .as_mut()
                .expect("shadow mode has a state publisher")
                .publish(move |seq| TwinState {
                    seq,
                    t,
                    theta: o.theta,
                    omega,
                    q: o.q,
                    tension,
                    arc_length,
                })
                .map_err(bridge_err)?;
            Ok(())
        }

        fn shadow_samples(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &mut Inputs,
            t: f64,
            dt: f64,
        ) -> FmuResult {
            let end = t + dt;
            let mut waited_out = false;
            for _ in 0..2 {
                let hold = self.hold;
                let target = self.rig_time(end);
                // wait for a sample at or after the step's end (then every sample before it is
                // known) or for a restart
                let ready = |q: &VecDeque<TendonSample>| {
                    q.iter().any(|s| s.t >= target - TIME_EPS) || restart_index(hold, q).is_some()
                };
                waited_out = !self.tendon.wait_for(self.timeout, ready);
                let Some(first) = self.tendon.peek(|q| restart_index(hold, q)) else {
                    break;
                };
                // the old stream's last samples are all there will be of it: the last one
                // takes effect now, then the restarted stream's first
                if let Some(last) = self.tendon.pop_n(first).pop() {
                    inputs.h.copy_from_slice(&last.h);
                    self.hold = Some(last);
                }
                let prev = self.hold.expect("a restart follows a held sample");
                let s0 = self.tendon.pop_front().expect("the restart is queued");
                self.notes.push(format!(
                    "shadow: the rig's stream restarted (seq {} -> {}, t {} -> {}); its time is re-anchored at t = {} s",
                    prev.seq, s0.seq, prev.t, s0.t, sim.time
                ));
                self.anchor = Some(s0.t - (sim.time - self.start_time));
                self.tendon_stream += 1;
                // the old stream's joint samples cannot be placed in the new stream's time
                let stream = self.tendon_stream;
                self.pending_joint.retain(|(n, _)| *n >= stream);
                inputs.h.copy_from_slice(&s0.h);
                self.hold = Some(s0);
                if waited_out {
                    break;
                }
            }
            let target = self.rig_time(end);
            if waited_out {
                let why = format!(
                    "no measured/tendon sample at or after rig time {target} s has arrived"
                );
                self.note_wait(end, &why);
            } else if self.waiting {
                self.notes.push(format!(
                    "shadow: measured/tendon samples are back at t = {end} s"
                ));
                self.waiting = false;
            }
            // samples before the step's end take effect within it; one at the end takes effect
            // from the end on (held over the next step, as a master holds an input)
            let samples = self.tendon.pop_while(|s| s.t < target - TIME_EPS);
            for j in self.joint.drain() {
                // the joint stream restarts with the tendon stream (one rig publishes both)
                if self.last_joint_seq.is_some_and(|last| j.seq <= last) {
                    self.joint_stream += 1;
                }
                self.last_joint_seq = Some(j.seq);
                if self.joint_stream >= self.tendon_stream {
                    self.pending_joint.push_back((self.joint_stream, j));
                }
            }
            for s in samples {
                let at = self.fmu_time(s.t).max(sim.time).min(end);
                self.compare_joints_until(model, sim, inputs, at, (t, dt))?;
                self.advance(model, sim, inputs, at, None)?;
                inputs.h.copy_from_slice(&s.h);
                self.hold = Some(s);
            }
            self.compare_joints_until(model, sim, inputs, end, (t, dt))?;
            let o = self.advance(model, sim, inputs, end, Some((t, dt)))?;
            self.publish_state(sim, &o)
        }

        /// Residuals for the pending joint samples at FMU times up to `until`: at the sample's
        /// time (the integration is split there) or, for a sample older than the current state,
        /// against the nearest recorded prediction.
        fn compare_joints_until(
            &mut self,
            model: &Model,
            sim: &mut State,
            inputs: &Inputs,
            until: f64,
            step: (f64, f64),
        ) -> FmuResult {
            while let Some((stream, j)) = self.pending_joint.front().copied() {
                let at = self.fmu_time(j.t);
                // a sample of a restarted stream the tendon stream has not followed yet waits
                if stream > self.tendon_stream || at > until + TIME_EPS {
                    break;
                }
                self.pending_joint.pop_front();
                if at >= sim.time - TIME_EPS {
                    // at the step's end: integrate exactly the step, as without the split
                    let end = step.0 + step.1;
                    let whole = ((at - end).abs() <= TIME_EPS).then_some(step);
                    let o = self.advance(model, sim, inputs, at, whole)?;
                    self.publish_residual(model, &j, o.theta, o.q)?;
                } else if let Some((theta, q)) = self.prediction_near(at) {
                    self.publish_residual(model, &j, theta, q)?;
                }
            }
            Ok(())
        }

        /// Close: publishers and subscribers undeclared, token withdrawn, session closed.
        pub fn close(mut self) -> Result<(), BridgeError> {
            self.cmd = None;
            self.twin = None;
            self.residual = None;
            for s in self.subscribers.drain(..) {
                let _ = s.undeclare().wait();
            }
            for t in self.ros2_tokens.drain(..) {
                let _ = t.undeclare().wait();
            }
            self.ros2_node = None;
            self.alive = None;
            if let Some(t) = self.token.take() {
                let _ = t.undeclare().wait();
            }
            match self.session.take() {
                Some(s) => Ok(close(&s)?),
                None => Ok(()),
            }
        }
    }

    impl Drop for Link {
        fn drop(&mut self) {
            if let Some(s) = self.session.take() {
                let _ = close(&s);
            }
        }
    }
}

pub use live::Link;

#[cfg(all(test, feature = "zenoh"))]
mod tests {
    use super::live::restart_index;
    use std::collections::VecDeque;
    use tendon_joint_bridge::TendonSample;

    fn s(seq: u64, t: f64) -> TendonSample {
        TendonSample {
            seq,
            t,
            h: [0.0; 4],
        }
    }

    #[test]
    fn a_restart_is_found_behind_the_old_streams_last_samples() {
        let hold = Some(s(100, 0.1));
        let going_on: VecDeque<_> = [s(101, 0.101), s(102, 0.102)].into();
        assert_eq!(restart_index(hold, &going_on), None);
        // the rig restarted at once: its first samples queue behind the old stream's last one
        let behind: VecDeque<_> = [s(101, 0.101), s(0, 0.001), s(1, 0.002)].into();
        assert_eq!(restart_index(hold, &behind), Some(1));
        let at_front: VecDeque<_> = [s(0, 0.001)].into();
        assert_eq!(restart_index(hold, &at_front), Some(0));
        // time going back is a restart too; nothing held, nothing to restart from
        let clock: VecDeque<_> = [s(101, 0.05)].into();
        assert_eq!(restart_index(hold, &clock), Some(0));
        assert_eq!(restart_index(None, &behind), None);
    }
}
