//! A zenoh session that never scouts, and typed, counted publishers and subscribers over it.
//!
//! Everything is blocking (zenoh's `Wait`), so callers need no async runtime. Subscribers run
//! their callback on zenoh's threads and hand samples over through an [`Inbox`]: the latest
//! sample with its arrival time, an optional bounded queue, and counts of received, malformed,
//! lost (gaps in `seq`), restarted (`seq` going back, then on by one) and out-of-order samples.

use crate::protocol::{decode, encode, Malformed, Payload, Topic};
use crate::ros2::{
    encode_cdr, gid, Attachment, Differentiator, EntityKind, JointState, Ros2Names, Ros2Payload,
    Ros2Topic, GID_SIZE,
};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use zenoh::bytes::Encoding;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh::{Session, Wait};

/// Publisher QoS of a topic: (congestion control, priority, express).
///
/// - Commands: `Block` (a command is never dropped by zenoh; a gap in `seq` is then a real
///   loss the rig reports), priority `RealTime`, express (sent at once, not batched).
/// - Measurements: `Drop` (a late measurement is worth less than a fresh one; the publisher
///   must never stall the rig's loop), `DataHigh`, not express.
/// - Twin outputs: `Block`, `Data`, not express: the predictions are the twin's product; a
///   shadow run that replays a recorded stream publishes them in bursts, and `Drop` lost a tenth
///   of them (measured). A twin the network cannot keep up with falls behind instead.
///
/// Why measurements and twin outputs are not express: zenoh batches a non-express message only
/// under back-pressure (an idle link sends it at once), but an express one takes a batch of its
/// own, and a link's queue holds two batches per priority. A rig that catches up after being
/// descheduled publishes a burst; as express, every sample past the second waited for a free batch
/// and `Drop` discarded it after 1 ms. The 60 s soak (`scripts/soak.sh --seconds 60 --rig-period
/// 15`) dropped 15 % of measured/* that way, and none as not express, in one sitting.
/// - Faults: `Block`, `InteractiveHigh`: rare, and each one matters.
///
/// Reliability is the link's: TCP and TLS links are reliable.
pub fn qos(topic: Topic) -> (CongestionControl, Priority, bool) {
    match topic {
        Topic::CmdTendon => (CongestionControl::Block, Priority::RealTime, true),
        Topic::MeasuredTendon | Topic::MeasuredJoint | Topic::TruthJoint => {
            (CongestionControl::Drop, Priority::DataHigh, false)
        }
        Topic::TwinState | Topic::TwinResidual | Topic::TwinParams => {
            (CongestionControl::Block, Priority::Data, false)
        }
        Topic::Fault => (CongestionControl::Block, Priority::InteractiveHigh, false),
    }
}

/// An error of the bridge, with the whole explanation in its message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct BridgeError(pub String);

fn err(msg: impl Into<String>) -> BridgeError {
    BridgeError(msg.into())
}

/// Zenoh node mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeMode {
    Peer,
    Client,
    /// Routes between the sessions connected to it (`tendon-joint router`).
    Router,
}

/// How to open a session.
#[derive(Debug, Clone)]
pub struct Options {
    pub mode: NodeMode,
    /// Endpoints to connect to, e.g. `tcp/127.0.0.1:7447`.
    pub connect: Vec<String>,
    /// Endpoints to listen on. Empty: listen nowhere (zenoh's peer default, all interfaces on a
    /// random port, is replaced on purpose).
    pub listen: Vec<String>,
    /// A standard zenoh JSON5 configuration file (TLS, user/password, ACL, ...). Its endpoints
    /// are used unless `connect` / `listen` are given; its scouting settings are overridden.
    pub config_file: Option<PathBuf>,
    /// How long opening may take: connecting to every `connect` endpoint must succeed within it.
    pub timeout: Duration,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            mode: NodeMode::Peer,
            connect: Vec::new(),
            listen: Vec::new(),
            config_file: None,
            timeout: Duration::from_secs(5),
        }
    }
}

/// How often a session tries to connect again to an endpoint it lost (or could not reach yet):
/// every 100 ms at first, then every 200 ms. A connection attempt on a dead endpoint costs one
/// refused TCP handshake; the period bounds how long after a router or rig comes back the
/// session is linked again.
pub const RETRY: &str =
    r#"{"period_init_ms": 100, "period_max_ms": 200, "period_increase_factor": 2.0}"#;

/// Endpoints from a comma- or whitespace-separated list; empty entries are dropped.
pub fn parse_endpoints(s: &str) -> Vec<String> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|e| !e.is_empty())
        .map(str::to_string)
        .collect()
}

fn json_list(v: &[String]) -> String {
    serde_json::to_string(v).expect("strings serialize")
}

/// The zenoh configuration of `opts`: the file (if any), then the explicit settings, then
/// scouting (multicast and gossip) forced off whatever the file says.
pub fn config(opts: &Options) -> Result<zenoh::Config, BridgeError> {
    let mut c = match &opts.config_file {
        Some(path) => zenoh::Config::from_file(path).map_err(|e| {
            err(format!(
                "zenoh_config = {}: could not load the zenoh configuration: {e}",
                path.display()
            ))
        })?,
        None => zenoh::Config::default(),
    };
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| err(format!("zenoh configuration {key} = {value}: {e}")))
    };
    if opts.config_file.is_none() {
        let mode = match opts.mode {
            NodeMode::Peer => "\"peer\"",
            NodeMode::Client => "\"client\"",
            NodeMode::Router => "\"router\"",
        };
        set(&mut c, "mode", mode.into())?;
    }
    if !opts.connect.is_empty() || opts.config_file.is_none() {
        set(&mut c, "connect/endpoints", json_list(&opts.connect))?;
    }
    // zenoh's peer default listens on every interface (tcp/[::]:0): only explicit endpoints here,
    // the file's if it names some, else none
    let default_listen = zenoh::Config::default().get_json("listen/endpoints").ok();
    let file_listen = c.get_json("listen/endpoints").ok();
    if !opts.listen.is_empty() || opts.config_file.is_none() || file_listen == default_listen {
        set(&mut c, "listen/endpoints", json_list(&opts.listen))?;
    }
    let ms = opts.timeout.as_millis().max(1) as i64;
    set(&mut c, "connect/timeout_ms", ms.to_string())?;
    // zenoh retries a lost link at 1, 2, 4, 4, ... s, so a session came back up to 4 s after
    // its router or rig did (measured in the soak): RETRY instead, unless the file sets one
    let default_retry = zenoh::Config::default().get_json("connect/retry").ok();
    if c.get_json("connect/retry").ok() == default_retry {
        set(&mut c, "connect/retry", RETRY.into())?;
    }
    set(&mut c, "connect/exit_on_failure", "true".into())?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    Ok(c)
}

/// Open a session: bounded by `opts.timeout`, it fails with a message naming the endpoints when
/// they cannot be reached or refuse the credentials.
pub fn open(opts: &Options) -> Result<Session, BridgeError> {
    let c = config(opts)?;
    let started = Instant::now();
    zenoh::open(c).wait().map_err(|e| {
        err(format!(
            "could not open a zenoh session (connect {:?}, listen {:?}{}) within {:.1} s: {e} (after {:.2} s); check that the rig is running, the endpoint, and the credentials / TLS settings of the configuration",
            opts.connect,
            opts.listen,
            opts.config_file
                .as_ref()
                .map(|p| format!(", config {}", p.display()))
                .unwrap_or_default(),
            opts.timeout.as_secs_f64(),
            started.elapsed().as_secs_f64()
        ))
    })
}

/// Close a session, waiting for its links to close.
pub fn close(session: &Session) -> Result<(), BridgeError> {
    session
        .close()
        .wait()
        .map_err(|e| err(format!("closing the zenoh session failed: {e}")))
}

/// A ROS 2 node on a session (rmw_zenoh's graph): its liveliness token, and the ids of the
/// publishers and subscriptions declared through it. Keep it alive as long as they are.
pub struct Ros2Node {
    session: Session,
    names: Ros2Names,
    name: String,
    zid: String,
    id: u64,
    next_id: u64,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Ros2Node {
    /// Node `name` in the namespace of `names`, announced by its `NN` token.
    pub fn new(session: &Session, names: &Ros2Names, name: &str) -> Result<Ros2Node, BridgeError> {
        names.validate().map_err(err)?;
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(err(format!(
                "ros node name {name:?}: letters, digits and _ only"
            )));
        }
        let zid = session.zid().to_string();
        let token = declare_token(session, &names.node_token(&zid, 0, name))?;
        Ok(Ros2Node {
            session: session.clone(),
            names: names.clone(),
            name: name.to_string(),
            zid,
            id: 0,
            next_id: 1,
            _token: token,
        })
    }

    /// The names the node speaks with.
    pub fn names(&self) -> &Ros2Names {
        &self.names
    }

    /// Declares the liveliness token of a new entity of `kind` on `topic`; its text.
    fn entity(
        &mut self,
        kind: EntityKind,
        topic: Ros2Topic,
    ) -> Result<(String, zenoh::liveliness::LivelinessToken), BridgeError> {
        let eid = self.next_id;
        self.next_id += 1;
        let key = self
            .names
            .entity_token(&self.zid, self.id, eid, kind, &self.name, topic);
        let token = declare_token(&self.session, &key)?;
        Ok((key, token))
    }
}

/// How an [`Outbox`] writes its samples.
enum Wire {
    /// The rig protocol's JSON.
    Json,
    /// A ROS 2 topic: the payload's JointState in CDR, with rmw_zenoh's attachment.
    Ros2(Box<Ros2Wire>),
}

/// What a ROS 2 [`Outbox`] needs besides its publisher.
struct Ros2Wire {
    names: Ros2Names,
    gid: [u8; GID_SIZE],
    diff: Differentiator,
    _token: zenoh::liveliness::LivelinessToken,
}

/// A publisher of one topic that numbers its samples (`seq` from 0, +1 per sample): the rig
/// protocol's JSON key, or its ROS 2 topic ([`Outbox::ros2`]).
pub struct Outbox {
    publisher: zenoh::pubsub::Publisher<'static>,
    key: String,
    next_seq: u64,
    wire: Wire,
}

fn unix_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i64)
}

impl Outbox {
    /// A publisher of ROS 2 topic `topic` of `node`: its key expression, its `MP` token, the
    /// QoS of its native topic. A sample's attachment carries seq + 1 (rmw_zenoh counts from 1).
    pub fn ros2(node: &mut Ros2Node, topic: Ros2Topic) -> Result<Outbox, BridgeError> {
        let key = node.names.key(topic);
        let (cc, prio, express) = qos(topic.native());
        let publisher = node
            .session
            .declare_publisher(key.clone())
            .congestion_control(cc)
            .priority(prio)
            .express(express)
            .wait()
            .map_err(|e| err(format!("declaring a publisher on {key}: {e}")))?;
        let (token_key, token) = node.entity(EntityKind::Publisher, topic)?;
        Ok(Outbox {
            publisher,
            key,
            next_seq: 0,
            wire: Wire::Ros2(Box::new(Ros2Wire {
                names: node.names.clone(),
                gid: gid(&token_key),
                diff: Differentiator::default(),
                _token: token,
            })),
        })
    }

    /// Declare a publisher on `key` with the QoS of `topic`.
    pub fn new(session: &Session, key: &str, topic: Topic) -> Result<Outbox, BridgeError> {
        let (cc, prio, express) = qos(topic);
        let publisher = session
            .declare_publisher(key.to_string())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(cc)
            .priority(prio)
            .express(express)
            .wait()
            .map_err(|e| err(format!("declaring a publisher on {key}: {e}")))?;
        Ok(Outbox {
            publisher,
            key: key.to_string(),
            next_seq: 0,
            wire: Wire::Json,
        })
    }

    /// The seq the next sample gets.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The key published on.
    pub fn key(&self) -> &str {
        &self.key
    }

    /// Publish the sample `make(seq)`; seq advances only when the sample was handed to zenoh.
    /// On a ROS 2 topic, the sample goes out as its JointState (a payload without one is an
    /// error); a non-finite number is refused either way, naming it.
    pub fn publish<T: Ros2Payload>(
        &mut self,
        make: impl FnOnce(u64) -> T,
    ) -> Result<u64, BridgeError> {
        let seq = self.next_seq;
        let p = make(seq);
        let bytes = encode(&self.key, &p).map_err(|e| err(e.to_string()))?;
        let put = match &mut self.wire {
            Wire::Json => self.publisher.put(bytes),
            Wire::Ros2(w) => {
                let Ros2Wire {
                    names, gid, diff, ..
                } = &mut **w;
                let msg = p.joint_state(names, diff).ok_or_else(|| {
                    err(format!("{}: this payload has no ROS 2 message", self.key))
                })?;
                let attachment = Attachment {
                    sequence_number: seq as i64 + 1,
                    source_timestamp: unix_ns(),
                    gid: *gid,
                };
                self.publisher
                    .put(encode_cdr(&msg))
                    .attachment(attachment.encode())
            }
        };
        put.wait()
            .map_err(|e| err(format!("publishing on {}: {e}", self.key)))?;
        self.next_seq += 1;
        Ok(seq)
    }

    /// Publish raw bytes (tests of malformed input).
    pub fn publish_raw(&self, bytes: Vec<u8>) -> Result<(), BridgeError> {
        self.publisher
            .put(bytes)
            .wait()
            .map_err(|e| err(format!("publishing on {}: {e}", self.key)))
    }
}

/// What an [`Inbox`] has seen.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Counts {
    /// Valid samples.
    pub received: u64,
    /// Payloads that failed to decode (ignored).
    pub malformed: u64,
    /// Samples missing by `seq` (gaps).
    pub lost: u64,
    /// Times `seq` went back and the stream went on from there (the publisher restarted).
    pub restarts: u64,
    /// Samples that went back in `seq` while the stream went on after them as before (replayed
    /// or out of order): ignored.
    pub out_of_order: u64,
    /// Samples dropped because the queue was full.
    pub overflow: u64,
    /// The last decoding error.
    pub last_error: Option<String>,
}

struct InboxState<T> {
    latest: Option<(T, Instant)>,
    queue: VecDeque<T>,
    last_seq: Option<u64>,
    /// A sample whose seq went back, held until the next sample says whether the publisher
    /// restarted (the next one is seq + 1) or it was a stray (the stream goes on as before).
    candidate: Option<T>,
    counts: Counts,
}

/// What a sample is, given the last seq and a sample that went back before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// Goes on from `last` (possibly after a gap).
    Next,
    /// Goes back: a restart or a stray, which the next sample tells.
    Back,
    /// Goes on by one from the candidate: the publisher restarted.
    Restart,
}

fn order(last: Option<u64>, candidate: Option<u64>, seq: u64) -> Order {
    match (last, candidate) {
        (_, Some(c)) if seq == c.wrapping_add(1) => Order::Restart,
        (Some(last), _) if seq <= last => Order::Back,
        _ => Order::Next,
    }
}

struct InboxShared<T> {
    state: Mutex<InboxState<T>>,
    cond: Condvar,
    queue_limit: usize,
}

/// Samples of one topic as they arrive, shared between zenoh's callback and the consumer.
pub struct Inbox<T> {
    shared: Arc<InboxShared<T>>,
}

impl<T> Clone for Inbox<T> {
    fn clone(&self) -> Self {
        Inbox {
            shared: self.shared.clone(),
        }
    }
}

/// Queue bound of an [`Inbox`] (a minute at 1 kHz); more is counted as overflow.
pub const QUEUE_LIMIT: usize = 60_000;

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // a panic in another holder does not make the counts unusable
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl<T: Payload + Clone + Send + 'static> Inbox<T> {
    /// An empty inbox; `queued`: keep every sample in a queue (else only the latest).
    pub fn new(queued: bool) -> Inbox<T> {
        Inbox {
            shared: Arc::new(InboxShared {
                state: Mutex::new(InboxState {
                    latest: None,
                    queue: VecDeque::new(),
                    last_seq: None,
                    candidate: None,
                    counts: Counts::default(),
                }),
                cond: Condvar::new(),
                queue_limit: if queued { QUEUE_LIMIT } else { 0 },
            }),
        }
    }

    /// Take one payload (what the subscriber callback calls). A sample whose seq goes back is
    /// held until the next one: if that one goes on by one from it, the publisher restarted and
    /// both are taken; otherwise it was replayed or out of order, and is counted and dropped (a
    /// restarted publisher's first sample thus arrives with its second).
    pub fn deliver(&self, key: &str, bytes: &[u8]) {
        self.deliver_decoded(decode::<T>(key, bytes));
    }

    /// Take one sample already decoded (or refused, which is counted as malformed), as
    /// [`Inbox::deliver`] does.
    pub fn deliver_decoded(&self, decoded: Result<T, Malformed>) {
        let mut s = lock(&self.shared.state);
        let p = match decoded {
            Err(e) => {
                s.counts.malformed += 1;
                s.counts.last_error = Some(e.to_string());
                return;
            }
            Ok(p) => p,
        };
        let seq = p.seq();
        match order(s.last_seq, s.candidate.as_ref().map(|c| c.seq()), seq) {
            Order::Back => {
                if s.candidate.replace(p).is_some() {
                    s.counts.out_of_order += 1;
                }
                return;
            }
            Order::Restart => {
                let first = s.candidate.take().expect("a restart follows a candidate");
                s.counts.restarts += 1;
                self.accept(&mut s, first);
            }
            Order::Next => {
                if s.candidate.take().is_some() {
                    s.counts.out_of_order += 1;
                }
                if let Some(last) = s.last_seq {
                    s.counts.lost += seq.saturating_sub(last + 1);
                }
            }
        }
        s.last_seq = Some(seq);
        self.accept(&mut s, p);
        drop(s);
        self.shared.cond.notify_all();
    }

    fn accept(&self, s: &mut InboxState<T>, p: T) {
        s.counts.received += 1;
        if self.shared.queue_limit > 0 {
            if s.queue.len() >= self.shared.queue_limit {
                s.counts.overflow += 1;
            } else {
                s.queue.push_back(p.clone());
            }
        }
        s.latest = Some((p, Instant::now()));
    }

    /// Subscribe this inbox to `key`. Keep the returned subscriber alive as long as samples
    /// should arrive.
    pub fn subscribe(
        &self,
        session: &Session,
        key: &str,
    ) -> Result<zenoh::pubsub::Subscriber<()>, BridgeError> {
        let inbox = self.clone();
        let k = key.to_string();
        session
            .declare_subscriber(key.to_string())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                inbox.deliver(&k, &bytes);
            })
            .wait()
            .map_err(|e| err(format!("declaring a subscriber on {key}: {e}")))
    }

    /// Subscribe this inbox to ROS 2 topic `topic` of `node` (and declare its `MS` token): each
    /// sample's attachment and CDR JointState are checked, then `convert` makes the payload from
    /// the message and its attachment; a sample refused anywhere is counted as malformed.
    pub fn subscribe_ros2(
        &self,
        node: &mut Ros2Node,
        topic: Ros2Topic,
        convert: impl Fn(&str, &JointState, &Attachment) -> Result<T, Malformed> + Send + Sync + 'static,
    ) -> Result<
        (
            zenoh::pubsub::Subscriber<()>,
            zenoh::liveliness::LivelinessToken,
        ),
        BridgeError,
    > {
        let inbox = self.clone();
        let key = node.names.key(topic);
        // the topic with any type and hash: a sample of another type or type hash (which
        // rmw_zenoh would never deliver) is counted and reported instead of going unseen
        let any_type = format!(
            "{}/{}/*/*",
            node.names.domain,
            &node.names.topic(topic)[1..]
        );
        let k = key.clone();
        let subscriber = node
            .session
            .declare_subscriber(any_type)
            .callback(move |sample| {
                let on = sample.key_expr().as_str();
                if on != k {
                    inbox.deliver_decoded(Err(Malformed {
                        key: on.to_string(),
                        reason: format!(
                            "another type or type hash than {}",
                            k.split('/').rev().take(2).collect::<Vec<_>>().join(" of ")
                        ),
                    }));
                    return;
                }
                let bytes = sample.payload().to_bytes();
                let attachment = sample.attachment().map(|a| a.to_bytes());
                let decoded = Attachment::decode(&k, attachment.as_deref()).and_then(|a| {
                    let m = crate::ros2::decode_cdr(&k, &bytes)?;
                    convert(&k, &m, &a)
                });
                inbox.deliver_decoded(decoded);
            })
            .wait()
            .map_err(|e| err(format!("declaring a subscriber on {key}: {e}")))?;
        let (_, token) = node.entity(EntityKind::Subscription, topic)?;
        Ok((subscriber, token))
    }

    /// The latest sample and when it arrived.
    pub fn latest(&self) -> Option<(T, Instant)> {
        lock(&self.shared.state).latest.clone()
    }

    /// The counts so far.
    pub fn counts(&self) -> Counts {
        lock(&self.shared.state).counts.clone()
    }

    /// Take every queued sample.
    pub fn drain(&self) -> Vec<T> {
        lock(&self.shared.state).queue.drain(..).collect()
    }

    /// Wait until `ready(queue)` holds or `timeout` passes; returns whether it holds. The queue
    /// is not consumed.
    pub fn wait_for(&self, timeout: Duration, ready: impl Fn(&VecDeque<T>) -> bool) -> bool {
        let deadline = Instant::now() + timeout;
        let mut s = lock(&self.shared.state);
        loop {
            if ready(&s.queue) {
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            s = self
                .shared
                .cond
                .wait_timeout(s, deadline - now)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }

    /// `look(queue)`, with the queue locked (it is not consumed).
    pub fn peek<R>(&self, look: impl FnOnce(&VecDeque<T>) -> R) -> R {
        look(&lock(&self.shared.state).queue)
    }

    /// Remove and return the `n` oldest queued samples (fewer if fewer are queued).
    pub fn pop_n(&self, n: usize) -> Vec<T> {
        let mut s = lock(&self.shared.state);
        let n = n.min(s.queue.len());
        s.queue.drain(..n).collect()
    }

    /// The oldest queued sample, left in the queue.
    pub fn front(&self) -> Option<T> {
        lock(&self.shared.state).queue.front().cloned()
    }

    /// Remove and return the oldest queued sample.
    pub fn pop_front(&self) -> Option<T> {
        lock(&self.shared.state).queue.pop_front()
    }

    /// Remove and return the queued samples for which `take` holds, from the front, stopping
    /// at the first for which it does not.
    pub fn pop_while(&self, take: impl Fn(&T) -> bool) -> Vec<T> {
        let mut s = lock(&self.shared.state);
        let mut out = Vec::new();
        while let Some(front) = s.queue.front() {
            if !take(front) {
                break;
            }
            out.push(s.queue.pop_front().expect("front exists"));
        }
        out
    }
}

/// Liveliness of a token key: true while a token is declared somewhere.
pub struct Liveliness {
    alive: Arc<AtomicBool>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Liveliness {
    /// Watch `key` (history on: a token already declared counts at once).
    pub fn watch(session: &Session, key: &str) -> Result<Liveliness, BridgeError> {
        let alive = Arc::new(AtomicBool::new(false));
        let a = alive.clone();
        let subscriber = session
            .liveliness()
            .declare_subscriber(key.to_string())
            .history(true)
            .callback(move |s| a.store(s.kind() == SampleKind::Put, Ordering::SeqCst))
            .wait()
            .map_err(|e| err(format!("declaring a liveliness subscriber on {key}: {e}")))?;
        Ok(Liveliness {
            alive,
            _subscriber: subscriber,
        })
    }

    /// Whether the token is alive now.
    pub fn alive(&self) -> bool {
        self.alive.load(Ordering::SeqCst)
    }

    /// Wait until alive or `timeout`.
    pub fn wait_alive(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while !self.alive() {
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        true
    }
}

/// Declare the liveliness token `key`; it lives until dropped (or the session closes).
pub fn declare_token(
    session: &Session,
    key: &str,
) -> Result<zenoh::liveliness::LivelinessToken, BridgeError> {
    session
        .liveliness()
        .declare_token(key.to_string())
        .wait()
        .map_err(|e| err(format!("declaring the liveliness token {key}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::TendonSample;

    fn sample(seq: u64) -> Vec<u8> {
        format!(r#"{{"seq":{seq},"t":{},"h":[0,0,0,0]}}"#, seq as f64 * 1e-3).into_bytes()
    }

    #[test]
    fn inbox_counts_gaps_restarts_and_malformed() {
        let inbox = Inbox::<TendonSample>::new(true);
        for s in [0, 1, 2, 5, 6] {
            inbox.deliver("k", &sample(s));
        }
        inbox.deliver("k", b"{bad");
        // the publisher restarts: 0 is held until 1 shows that the stream goes on from it
        inbox.deliver("k", &sample(0));
        assert_eq!(inbox.counts().received, 5);
        inbox.deliver("k", &sample(1));
        let c = inbox.counts();
        assert_eq!(c.received, 7);
        assert_eq!(c.lost, 2);
        assert_eq!(c.restarts, 1);
        assert_eq!(c.out_of_order, 0);
        assert_eq!(c.malformed, 1);
        assert!(c.last_error.unwrap().starts_with("k: "));
        let first = inbox.pop_while(|s| s.seq < 3);
        assert_eq!(first.iter().map(|s| s.seq).collect::<Vec<_>>(), [0, 1, 2]);
        assert_eq!(
            inbox.pop_n(2).iter().map(|s| s.seq).collect::<Vec<_>>(),
            [5, 6]
        );
        assert_eq!(inbox.peek(|q| q.len()), 2);
        assert_eq!(inbox.drain().len(), 2);
        assert!(!inbox.wait_for(Duration::from_millis(5), |q| !q.is_empty()));
    }

    #[test]
    fn replayed_and_out_of_order_samples_are_counted_and_dropped() {
        let inbox = Inbox::<TendonSample>::new(true);
        // 10 and 12 replayed into a stream at 50..: neither goes on by one, both are strays;
        // 20 then 30 neither; the stream's own samples arrive without a gap counted
        for s in [48, 49, 50, 10, 51, 52, 20, 30, 53, 12, 54] {
            inbox.deliver("k", &sample(s));
        }
        let c = inbox.counts();
        assert_eq!(c.out_of_order, 4, "{c:?}");
        assert_eq!(c.restarts, 0);
        assert_eq!(c.lost, 0);
        assert_eq!(
            inbox.drain().iter().map(|s| s.seq).collect::<Vec<_>>(),
            [48, 49, 50, 51, 52, 53, 54]
        );
        assert_eq!(inbox.latest().unwrap().0.seq, 54);
    }

    #[test]
    fn config_never_scouts_and_replaces_the_default_listener() {
        let c = config(&Options {
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Options::default()
        })
        .unwrap();
        let json: serde_json::Value = serde_json::from_str(&format!("{c}")).unwrap();
        assert_eq!(json["scouting"]["multicast"]["enabled"], false);
        assert_eq!(json["scouting"]["gossip"]["enabled"], false);
        assert_eq!(json["connect"]["endpoints"][0], "tcp/127.0.0.1:7447");
        assert_eq!(json["listen"]["endpoints"], serde_json::json!([]));
        assert_eq!(json["connect"]["exit_on_failure"], true);
        assert_eq!(json["connect"]["retry"]["period_max_ms"], 200);
        assert_eq!(
            parse_endpoints(" tcp/a:1, tcp/b:2 ,,"),
            ["tcp/a:1", "tcp/b:2"]
        );
    }

    #[test]
    fn a_config_file_without_listeners_does_not_listen_everywhere() {
        let dir = std::env::temp_dir().join(format!("tj-bridge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("auth.json5");
        std::fs::write(
            &path,
            r#"{ transport: { auth: { usrpwd: { user: "u", password: "p" } } } }"#,
        )
        .unwrap();
        let c = config(&Options {
            config_file: Some(path.clone()),
            connect: vec!["tcp/127.0.0.1:7447".into()],
            ..Options::default()
        })
        .unwrap();
        // zenoh's default would listen on every interface; the bridge listens nowhere instead
        assert_eq!(c.get_json("listen/endpoints").unwrap(), "[]");
        assert_eq!(
            serde_json::from_str::<serde_json::Value>(&c.get_json("connect/retry").unwrap())
                .unwrap()["period_init_ms"],
            100
        );
        std::fs::write(
            &path,
            r#"{ listen: { endpoints: ["tcp/127.0.0.1:17447"] }, connect: { retry: { period_init_ms: 500 } } }"#,
        )
        .unwrap();
        let c = config(&Options {
            config_file: Some(path),
            ..Options::default()
        })
        .unwrap();
        assert!(c
            .get_json("listen/endpoints")
            .unwrap()
            .contains("tcp/127.0.0.1:17447"));
        // a retry period the file sets is the file's
        assert!(c.get_json("connect/retry").unwrap().contains("500"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_bad_config_file_is_named() {
        let e = config(&Options {
            config_file: Some("/nonexistent/zenoh.json5".into()),
            ..Options::default()
        })
        .unwrap_err();
        assert!(
            e.0.contains("zenoh_config = /nonexistent/zenoh.json5"),
            "{e}"
        );
    }
}
