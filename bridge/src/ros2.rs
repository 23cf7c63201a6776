//! ROS 2 beside the native keys: the rig's topics as `sensor_msgs/msg/JointState` in CDR, in
//! rmw_zenoh's wire format (ROS 2 Jazzy), so that a ROS 2 node on rmw_zenoh_cpp, and rosbag2 or
//! Foxglove reading a recording, see them (docs/protocol.md, "ROS 2").
//!
//! - Payloads: CDR (little endian) with its 4-byte encapsulation header `00 01 00 00`, written
//!   and read by the `cdr-encoding` crate.
//! - Data key expressions: `<domain>/<topic without its leading />/<DDS type name>/<type hash>`,
//!   e.g. `0/rig0/joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13e...`.
//! - Every sample carries an attachment: its sequence number (i64), its source timestamp (i64,
//!   ns) and its publisher's GID (16 bytes), in zenoh's serialization format ([`Attachment`]).
//! - Liveliness tokens under `@ros2_lv` make the node and its publishers and subscriptions visible
//!   to `ros2 topic list` ([`Graph`]).
//!
//! The mapping of the native keys: measured/joint -> `joint_states` (theta1..3), measured/tendon
//! -> `tendon_states` (h1..h4), cmd/tendon <- `tendon_commands` (h1..h4), twin/state ->
//! `twin/joint_states`, twin/residual -> `twin/residual` (dtheta as positions), each under the
//! namespace. Velocities of the angle topics are the backward difference of their positions
//! ([`Differentiator`]): a tracker measures positions only, and the same rule holds for the twin.

use crate::protocol::{
    Fault, JointSample, Malformed, Payload, Residual, TendonSample, Topic, TwinParams, TwinState,
    N_TENDONS,
};
use byteorder::LittleEndian;
use serde::{Deserialize, Serialize};

/// The ROS 2 type of every topic.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// Its DDS name, as rmw_zenoh writes it in key expressions and liveliness tokens.
pub const JOINT_STATE_DDS: &str = "sensor_msgs::msg::dds_::JointState_";
/// Its type hash in ROS 2 Jazzy (REP 2011, RIHS01: SHA-256 of the type description); the tests
/// check it against the `rosbags` package's computation.
pub const JOINT_STATE_HASH: &str =
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
/// The `ros2msg` schema of an MCAP channel of JointState: the message definition followed by
/// those of the types it uses, as rosbag2 writes them.
pub const JOINT_STATE_DEFINITION: &str = "std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// The CDR encapsulation header of a little-endian plain CDR payload.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// The same, big endian (accepted when read).
pub const CDR_BE: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// The stamp of `t` seconds (t >= 0 and below 2^31 s): whole seconds and nanoseconds.
    pub fn from_seconds(t: f64) -> Option<Time> {
        if !(t.is_finite() && t >= 0.0 && t < i32::MAX as f64) {
            return None;
        }
        let ns = (t * 1e9).round() as u64;
        Some(Time {
            sec: (ns / 1_000_000_000) as i32,
            nanosec: (ns % 1_000_000_000) as u32,
        })
    }
    /// Seconds.
    pub fn seconds(&self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// A ROS 2 sample that cannot be taken, naming what is wrong.
pub type Ros2Error = Malformed;

fn bad(key: &str, reason: impl Into<String>) -> Malformed {
    Malformed {
        key: key.to_string(),
        reason: reason.into(),
    }
}

/// The CDR payload of `msg`: the encapsulation header, then the message, little endian.
pub fn encode_cdr(msg: &JointState) -> Vec<u8> {
    let body = cdr_encoding::to_vec::<JointState, LittleEndian>(msg)
        .expect("a JointState always serialises to CDR");
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    out
}

/// A JointState from a CDR payload received on `key`: its encapsulation header (plain CDR, either
/// byte order), the message, every number finite, and the arrays either empty or as long as the
/// names.
pub fn decode_cdr(key: &str, bytes: &[u8]) -> Result<JointState, Ros2Error> {
    if bytes.len() < 4 {
        return Err(bad(
            key,
            format!(
                "{} bytes: shorter than a CDR encapsulation header",
                bytes.len()
            ),
        ));
    }
    let (head, body) = bytes.split_at(4);
    let msg: JointState = match [head[0], head[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<JointState, LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<JointState, byteorder::BigEndian>(body),
        _ => {
            return Err(bad(
                key,
                format!("encapsulation {head:02x?} is not plain CDR (00 00 or 00 01)"),
            ))
        }
    }
    .map(|(m, _)| m)
    .map_err(|e| bad(key, format!("not a sensor_msgs/msg/JointState in CDR: {e}")))?;
    for (field, values) in [
        ("position", &msg.position),
        ("velocity", &msg.velocity),
        ("effort", &msg.effort),
    ] {
        if !values.is_empty() && values.len() != msg.name.len() {
            return Err(bad(
                key,
                format!(
                    "{field} has {} values for {} names",
                    values.len(),
                    msg.name.len()
                ),
            ));
        }
        if let Some((i, x)) = values.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(bad(key, format!("{field}[{i}] = {x} is not finite")));
        }
    }
    Ok(msg)
}

/// The names, domain and namespace of the ROS 2 topics (docs/protocol.md).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Names {
    /// ROS_DOMAIN_ID (0-232, as ROS 2 allows).
    pub domain: u32,
    /// The namespace, `/` or `/a/b` (no trailing slash), in which the topics live.
    pub namespace: String,
    /// The names of the three angles in `joint_states`.
    pub joints: [String; 3],
    /// The names of the actuators in `tendon_states` and `tendon_commands`.
    pub tendons: [String; N_TENDONS],
    /// `header.frame_id` of every message.
    pub frame_id: String,
}

/// The topics of [`Ros2Names`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ros2Topic {
    /// measured/joint: theta1..3, rig -> all.
    JointStates,
    /// measured/tendon: h1..h4, rig -> all.
    TendonStates,
    /// cmd/tendon: h1..h4, driver -> rig.
    TendonCommands,
    /// twin/state: theta1..3 predicted, twin -> all.
    TwinJointStates,
    /// twin/residual: dtheta1..3 as positions, twin -> all.
    TwinResidual,
}

impl Ros2Topic {
    /// Every topic.
    pub const ALL: [Ros2Topic; 5] = [
        Ros2Topic::JointStates,
        Ros2Topic::TendonStates,
        Ros2Topic::TendonCommands,
        Ros2Topic::TwinJointStates,
        Ros2Topic::TwinResidual,
    ];
    /// The topic's name within the namespace.
    pub fn relative(self) -> &'static str {
        match self {
            Ros2Topic::JointStates => "joint_states",
            Ros2Topic::TendonStates => "tendon_states",
            Ros2Topic::TendonCommands => "tendon_commands",
            Ros2Topic::TwinJointStates => "twin/joint_states",
            Ros2Topic::TwinResidual => "twin/residual",
        }
    }
}

/// Largest ROS_DOMAIN_ID ROS 2 accepts.
pub const MAX_DOMAIN: u32 = 232;

impl Ros2Names {
    /// The defaults for rig `rig`: domain 0, namespace `/<rig>`, joints theta1..3, tendons h1..h4,
    /// frame `socket` (F).
    pub fn for_rig(rig: &str) -> Ros2Names {
        Ros2Names {
            domain: 0,
            namespace: format!("/{rig}"),
            joints: ["theta1", "theta2", "theta3"].map(String::from),
            tendons: ["h1", "h2", "h3", "h4"].map(String::from),
            frame_id: "socket".into(),
        }
    }

    /// Checks the names as ROS 2 does for a namespace and topic names: the namespace `/` or
    /// `/` followed by chunks of letters, digits and `_` separated by single `/`, no chunk
    /// starting with a digit; the domain at most [`MAX_DOMAIN`]; joint and tendon names distinct
    /// and non-empty.
    pub fn validate(&self) -> Result<(), String> {
        if self.domain > MAX_DOMAIN {
            return Err(format!(
                "ros_domain = {}: ROS 2 domains are 0-{MAX_DOMAIN}",
                self.domain
            ));
        }
        let ns = &self.namespace;
        let chunks_ok = ns == "/"
            || (ns.starts_with('/')
                && ns[1..].split('/').all(|c| {
                    !c.is_empty()
                        && c.chars().all(|x| x.is_ascii_alphanumeric() || x == '_')
                        && !c.starts_with(|x: char| x.is_ascii_digit())
                }));
        if !chunks_ok {
            return Err(format!(
                "ros_namespace = {ns:?}: a ROS 2 namespace is / or /a/b, of letters, digits and _, \
                 no chunk starting with a digit, no trailing /"
            ));
        }
        let names: Vec<&String> = self.joints.iter().chain(&self.tendons).collect();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() || names[..i].contains(n) {
                return Err(format!(
                    "ros joint and tendon names must be non-empty and distinct: {names:?}"
                ));
            }
        }
        Ok(())
    }

    /// The topic's fully qualified name, `/<namespace>/<topic>`.
    pub fn topic(&self, t: Ros2Topic) -> String {
        if self.namespace == "/" {
            format!("/{}", t.relative())
        } else {
            format!("{}/{}", self.namespace, t.relative())
        }
    }

    /// The data key expression of topic `t` (rmw_zenoh):
    /// `<domain>/<fully qualified name without its leading />/<DDS type>/<type hash>`.
    pub fn key(&self, t: Ros2Topic) -> String {
        format!(
            "{}/{}/{JOINT_STATE_DDS}/{JOINT_STATE_HASH}",
            self.domain,
            &self.topic(t)[1..]
        )
    }

    fn message(&self, t: f64, names: &[String], position: &[f64]) -> JointState {
        JointState {
            header: Header {
                stamp: Time::from_seconds(t).unwrap_or_default(),
                frame_id: self.frame_id.clone(),
            },
            name: names.to_vec(),
            position: position.to_vec(),
            velocity: Vec::new(),
            effort: Vec::new(),
        }
    }

    /// `joint_states` of a measured/joint sample, with the velocities of `velocity` when known.
    pub fn joint_states(&self, s: &JointSample, velocity: Option<[f64; 3]>) -> JointState {
        let mut m = self.message(s.t, &self.joints, &s.theta);
        m.velocity = velocity.map(|v| v.to_vec()).unwrap_or_default();
        m
    }

    /// `tendon_states` or `tendon_commands` of a tendon sample (no efforts: the rig measures no
    /// tensions).
    pub fn tendon_states(&self, s: &TendonSample) -> JointState {
        self.message(s.t, &self.tendons, &s.h)
    }

    /// `twin/joint_states` of a twin/state sample.
    pub fn twin_joint_states(&self, s: &TwinState, velocity: Option<[f64; 3]>) -> JointState {
        let mut m = self.message(s.t, &self.joints, &s.theta);
        m.velocity = velocity.map(|v| v.to_vec()).unwrap_or_default();
        m
    }

    /// `twin/residual` of a twin/residual sample: dtheta as positions.
    pub fn twin_residual(&self, s: &Residual) -> JointState {
        self.message(s.t, &self.joints, &s.dtheta)
    }

    /// The tendon sample (cmd/tendon or measured/tendon) of a `tendon_commands` or
    /// `tendon_states` message received on `key` with attachment `a`: seq from the attachment's
    /// sequence number, t from the stamp, positions by name ([`Ros2Names::tendon_command`]).
    pub fn tendon_sample(
        &self,
        key: &str,
        m: &JointState,
        a: &Attachment,
    ) -> Result<TendonSample, Ros2Error> {
        let (t, h) = self.tendon_command(key, m)?;
        Ok(TendonSample {
            seq: a.seq(key)?,
            t,
            h,
        })
    }

    /// The measured/joint sample of a `joint_states` message received on `key` with attachment
    /// `a`: the angles by name (every one named, each once), seq and t as
    /// [`Ros2Names::tendon_sample`], and q from the angles by `quaternion` (the model library's
    /// convention, which this crate does not hold).
    pub fn joint_sample(
        &self,
        key: &str,
        m: &JointState,
        a: &Attachment,
        quaternion: impl Fn([f64; 3]) -> [f64; 4],
    ) -> Result<JointSample, Ros2Error> {
        let theta = by_name(key, m, &self.joints, "angle")?;
        Ok(JointSample {
            seq: a.seq(key)?,
            t: m.header.stamp.seconds(),
            q: quaternion(theta),
            theta,
        })
    }

    /// The actuator positions of a `tendon_commands` message received on `key`, by name (any
    /// order; every tendon named once, with a position), and its stamp (s).
    pub fn tendon_command(&self, key: &str, m: &JointState) -> Result<(f64, [f64; 4]), Ros2Error> {
        let h = by_name(key, m, &self.tendons, "tendon")?;
        Ok((m.header.stamp.seconds(), h))
    }
}

/// The positions of `m` in the order of `names`: one position per name, every one of `names`
/// present once and no other (`what` names them in the errors).
fn by_name<const N: usize>(
    key: &str,
    m: &JointState,
    names: &[String; N],
    what: &str,
) -> Result<[f64; N], Ros2Error> {
    if m.position.len() != m.name.len() {
        return Err(bad(
            key,
            format!(
                "{} positions for {} names: one position per {what} is needed",
                m.position.len(),
                m.name.len()
            ),
        ));
    }
    let mut x = [f64::NAN; N];
    for (name, v) in m.name.iter().zip(&m.position) {
        let Some(i) = names.iter().position(|n| n == name) else {
            return Err(bad(
                key,
                format!("name {name:?} is not a {what} ({names:?})"),
            ));
        };
        if !x[i].is_nan() {
            return Err(bad(key, format!("{what} {name:?} is named twice")));
        }
        x[i] = *v;
    }
    if let Some(i) = x.iter().position(|v| v.is_nan()) {
        return Err(bad(key, format!("{what} {:?} has no position", names[i])));
    }
    Ok(x)
}

/// A payload of the rig protocol as the JointState of its ROS 2 topic (None for those that have
/// none: faults and twin/params); the angle topics take their velocities from `diff`.
pub trait Ros2Payload: Payload {
    fn joint_state(&self, names: &Ros2Names, diff: &mut Differentiator) -> Option<JointState>;
}

impl Ros2Payload for JointSample {
    fn joint_state(&self, names: &Ros2Names, diff: &mut Differentiator) -> Option<JointState> {
        let v = diff.next(self.t, self.theta);
        Some(names.joint_states(self, v))
    }
}

impl Ros2Payload for TendonSample {
    fn joint_state(&self, names: &Ros2Names, _: &mut Differentiator) -> Option<JointState> {
        Some(names.tendon_states(self))
    }
}

impl Ros2Payload for TwinState {
    fn joint_state(&self, names: &Ros2Names, diff: &mut Differentiator) -> Option<JointState> {
        let v = diff.next(self.t, self.theta);
        Some(names.twin_joint_states(self, v))
    }
}

impl Ros2Payload for Residual {
    fn joint_state(&self, names: &Ros2Names, _: &mut Differentiator) -> Option<JointState> {
        Some(names.twin_residual(self))
    }
}

impl Ros2Payload for Fault {
    fn joint_state(&self, _: &Ros2Names, _: &mut Differentiator) -> Option<JointState> {
        None
    }
}

impl Ros2Payload for TwinParams {
    fn joint_state(&self, _: &Ros2Names, _: &mut Differentiator) -> Option<JointState> {
        None
    }
}

impl Ros2Topic {
    /// The native topic whose QoS (congestion control, priority, express) it is published with.
    pub fn native(self) -> Topic {
        match self {
            Ros2Topic::JointStates => Topic::MeasuredJoint,
            Ros2Topic::TendonStates => Topic::MeasuredTendon,
            Ros2Topic::TendonCommands => Topic::CmdTendon,
            Ros2Topic::TwinJointStates => Topic::TwinState,
            Ros2Topic::TwinResidual => Topic::TwinResidual,
        }
    }
}

/// The kinds of rmw_zenoh's liveliness tokens this crate declares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntityKind {
    /// `NN`: a node.
    Node,
    /// `MP`: a publisher.
    Publisher,
    /// `MS`: a subscription.
    Subscription,
}

impl EntityKind {
    fn code(self) -> &'static str {
        match self {
            EntityKind::Node => "NN",
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
        }
    }
}

/// rmw_zenoh's QoS field of a token for reliable, volatile, keep-last 10 (a field is empty where
/// it is rmw_zenoh's default; deadline, lifespan and liveliness are the defaults).
pub const QOS_RELIABLE_VOLATILE_KEEP_LAST_10: &str = "::,10:,:,:,,";

/// A name as a token's chunk: every `/` becomes `%` (rmw_zenoh's `mangle_name`).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

impl Ros2Names {
    /// The liveliness token of node `node` (session `zid`, node id `nid`):
    /// `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/%/<namespace>/<node>` (the enclave `/`).
    pub fn node_token(&self, zid: &str, nid: u64, node: &str) -> String {
        format!(
            "@ros2_lv/{}/{zid}/{nid}/{nid}/{}/%/{}/{node}",
            self.domain,
            EntityKind::Node.code(),
            mangle(&self.namespace)
        )
    }

    /// The liveliness token of entity `eid` (a publisher or subscription of `topic`) of node
    /// `nid`: the node's fields, then the topic, type, type hash and QoS.
    pub fn entity_token(
        &self,
        zid: &str,
        nid: u64,
        eid: u64,
        kind: EntityKind,
        node: &str,
        topic: Ros2Topic,
    ) -> String {
        format!(
            "@ros2_lv/{}/{zid}/{nid}/{eid}/{}/%/{}/{node}/{}/{JOINT_STATE_DDS}/{JOINT_STATE_HASH}/{QOS_RELIABLE_VOLATILE_KEEP_LAST_10}",
            self.domain,
            kind.code(),
            mangle(&self.namespace),
            mangle(&self.topic(topic)),
        )
    }
}

/// The GID of the entity whose liveliness token is `token`: XXH3-128 of the token's text, low
/// 64 bits first, little endian (rmw_zenoh's `hash` of an entity).
pub fn gid(token: &str) -> [u8; GID_SIZE] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// Velocities as the backward difference of successive positions of one publisher (rad/s):
/// `None` for the first sample and when time does not advance.
#[derive(Debug, Clone, Default)]
pub struct Differentiator {
    last: Option<(f64, [f64; 3])>,
}

impl Differentiator {
    /// The velocity at `(t, x)`, and remember it.
    pub fn next(&mut self, t: f64, x: [f64; 3]) -> Option<[f64; 3]> {
        let v = self
            .last
            .filter(|(t0, _)| t > *t0)
            .map(|(t0, x0)| [0, 1, 2].map(|i| (x[i] - x0[i]) / (t - t0)));
        self.last = Some((t, x));
        v
    }
}

/// The attachment of every rmw_zenoh sample: sequence number, source timestamp (ns since the
/// Unix epoch) and the publisher's GID, serialised in zenoh's format: two little-endian i64, then
/// the GID as a sequence (its LEB128 length, 16, then the bytes): 33 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    pub sequence_number: i64,
    pub source_timestamp: i64,
    pub gid: [u8; GID_SIZE],
}

/// Bytes of a GID (RMW_GID_STORAGE_SIZE in Jazzy).
pub const GID_SIZE: usize = 16;

impl Attachment {
    /// The serialised attachment.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(33);
        out.extend_from_slice(&self.sequence_number.to_le_bytes());
        out.extend_from_slice(&self.source_timestamp.to_le_bytes());
        out.push(GID_SIZE as u8);
        out.extend_from_slice(&self.gid);
        out
    }
    /// The sequence number as a protocol seq (received on `key`; a negative one is refused).
    pub fn seq(&self, key: &str) -> Result<u64, Ros2Error> {
        u64::try_from(self.sequence_number).map_err(|_| {
            bad(
                key,
                format!("attachment sequence number {} < 0", self.sequence_number),
            )
        })
    }

    /// The attachment of a sample received on `key`; a missing or malformed one is an error.
    pub fn decode(key: &str, bytes: Option<&[u8]>) -> Result<Attachment, Ros2Error> {
        let b = bytes.ok_or_else(|| bad(key, "no attachment: rmw_zenoh samples carry one"))?;
        if b.len() != 33 || b[16] != GID_SIZE as u8 {
            return Err(bad(
                key,
                format!(
                    "attachment of {} bytes: rmw_zenoh's is 33 (i64 sequence number, i64 source \
                     timestamp, a 16-byte GID)",
                    b.len()
                ),
            ));
        }
        let i64_at = |at: usize| i64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"));
        Ok(Attachment {
            sequence_number: i64_at(0),
            source_timestamp: i64_at(8),
            gid: b[17..33].try_into().expect("16 bytes"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names() -> Ros2Names {
        Ros2Names::for_rig("rig0")
    }

    #[test]
    fn keys_are_rmw_zenohs() {
        let n = names();
        assert_eq!(n.topic(Ros2Topic::JointStates), "/rig0/joint_states");
        assert_eq!(
            n.key(Ros2Topic::TwinJointStates),
            format!(
                "0/rig0/twin/joint_states/sensor_msgs::msg::dds_::JointState_/{JOINT_STATE_HASH}"
            )
        );
        let root = Ros2Names {
            namespace: "/".into(),
            domain: 7,
            ..names()
        };
        assert!(root
            .key(Ros2Topic::TendonCommands)
            .starts_with("7/tendon_commands/"));
        n.validate().unwrap();
        for ns in ["", "rig0", "/rig0/", "/a//b", "/9a", "/a b", "/a*"] {
            let e = Ros2Names {
                namespace: ns.into(),
                ..names()
            }
            .validate()
            .unwrap_err();
            assert!(e.contains("ros_namespace"), "{e}");
        }
        let e = Ros2Names {
            domain: 233,
            ..names()
        }
        .validate()
        .unwrap_err();
        assert!(e.contains("ros_domain"), "{e}");
    }

    #[test]
    fn cdr_round_trips_and_has_its_header() {
        let s = JointSample {
            seq: 3,
            t: 12.25,
            q: [1.0, 0.0, 0.0, 0.0],
            theta: [0.1, -0.2, 0.3],
        };
        let m = names().joint_states(&s, Some([1.0, 2.0, 3.0]));
        let b = encode_cdr(&m);
        assert_eq!(b[..4], CDR_LE);
        // the header's stamp first: sec 12, nanosec 250_000_000
        assert_eq!(b[4..8], 12i32.to_le_bytes());
        assert_eq!(b[8..12], 250_000_000u32.to_le_bytes());
        assert_eq!(decode_cdr("k", &b).unwrap(), m);
    }

    #[test]
    fn malformed_cdr_is_an_error_naming_the_key() {
        let m = names().tendon_states(&TendonSample {
            seq: 0,
            t: 1.0,
            h: [1e-3, 0.0, 0.0, -1e-3],
        });
        let good = encode_cdr(&m);
        for n in 0..good.len() {
            // every truncation is refused or decodes to something valid, never panics
            if let Ok(m) = decode_cdr("k", &good[..n]) {
                assert!(m.position.len() == m.name.len() || m.position.is_empty());
            }
        }
        let e = decode_cdr("the/key", b"{\"seq\":1}").unwrap_err();
        assert_eq!(e.key, "the/key");
        assert!(e.reason.contains("encapsulation"), "{e}");
        let mut nan = m.clone();
        nan.position[2] = f64::NAN;
        let e = decode_cdr("k", &encode_cdr(&nan)).unwrap_err();
        assert!(e.reason.contains("position[2]"), "{e}");
        let mut short = m;
        short.position.pop();
        let e = decode_cdr("k", &encode_cdr(&short)).unwrap_err();
        assert!(e.reason.contains("3 values for 4 names"), "{e}");
    }

    #[test]
    fn commands_are_taken_by_name() {
        let n = names();
        let mut m = n.tendon_states(&TendonSample {
            seq: 0,
            t: 2.0,
            h: [1.0, 2.0, 3.0, 4.0],
        });
        m.name.reverse();
        let (t, h) = n.tendon_command("k", &m).unwrap();
        assert_eq!((t, h), (2.0, [4.0, 3.0, 2.0, 1.0]));
        m.name[0] = "h9".into();
        assert!(n.tendon_command("k", &m).unwrap_err().reason.contains("h9"));
        m.name[0] = "h2".into();
        assert!(n
            .tendon_command("k", &m)
            .unwrap_err()
            .reason
            .contains("twice"));
    }

    #[test]
    fn attachments_are_33_bytes_and_refused_otherwise() {
        let a = Attachment {
            sequence_number: 42,
            source_timestamp: 1_700_000_000_123_456_789,
            gid: [7; 16],
        };
        let b = a.encode();
        assert_eq!(b.len(), 33);
        assert_eq!(b[16], 0x10);
        assert_eq!(Attachment::decode("k", Some(&b)).unwrap(), a);
        assert!(Attachment::decode("k", None)
            .unwrap_err()
            .reason
            .contains("no attachment"));
        assert!(Attachment::decode("k", Some(&b[..32])).is_err());
    }

    #[test]
    fn tokens_are_rmw_zenohs() {
        let n = names();
        assert_eq!(
            n.node_token("a1b2", 0, "tendon_rig"),
            "@ros2_lv/0/a1b2/0/0/NN/%/%rig0/tendon_rig"
        );
        let t = n.entity_token(
            "a1b2",
            0,
            1,
            EntityKind::Publisher,
            "tendon_rig",
            Ros2Topic::JointStates,
        );
        assert_eq!(
            t,
            format!("@ros2_lv/0/a1b2/0/1/MP/%/%rig0/tendon_rig/%rig0%joint_states/sensor_msgs::msg::dds_::JointState_/{JOINT_STATE_HASH}/::,10:,:,:,,")
        );
        // XXH3-128 of the empty string (the reference value of the xxHash test vectors)
        assert_eq!(
            u128::from_le_bytes(gid("")),
            0x99aa06d3014798d86001c324468d497f
        );
        assert_ne!(gid(&t), gid(&t.replace("MP", "MS")));
    }

    #[test]
    fn velocities_are_backward_differences() {
        let mut d = Differentiator::default();
        assert_eq!(d.next(1.0, [0.0; 3]), None);
        assert_eq!(d.next(1.5, [1.0, -1.0, 0.5]), Some([2.0, -2.0, 1.0]));
        assert_eq!(d.next(1.5, [2.0, 0.0, 0.0]), None);
    }
}
