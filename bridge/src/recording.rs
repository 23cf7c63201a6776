//! Recordings of a rig's keys in MCAP (feature `mcap`), the log format that Foxglove, Rerun and
//! rosbag2 read: one channel per key (its topic is the key expression), JSON message encoding with
//! a JSON Schema per channel, log time = when the recorder received the sample, publish time =
//! the payload's `t` (the publisher's clock), both in ns. Beside them, the rig's and the twin's
//! samples are written again as ROS 2 messages (`sensor_msgs/msg/JointState`, `ros2msg` schema,
//! `cdr` encoding) on the ROS 2 topics of [`crate::ros2`] (`/rig0/joint_states`, ...), so that
//! rosbag2 and Foxglove read them as any ROS 2 bag. Chunks are uncompressed (the crate's
//! compression features are off: nothing here needs them).

use crate::protocol::{
    decode, Fault, JointSample, Keys, Residual, TendonSample, Topic, TwinParams, TwinState,
};
use crate::ros2::{
    encode_cdr, Differentiator, JointState, Ros2Names, Ros2Payload, Ros2Topic, JOINT_STATE,
    JOINT_STATE_DEFINITION,
};
use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::sync::Arc;

/// What went wrong with a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The MCAP writer or reader failed.
    #[error("{0}")]
    Mcap(String),
}

fn mcap_err(e: mcap::McapError) -> RecordingError {
    RecordingError::Mcap(e.to_string())
}

/// The keys a recording holds, with their topics: every key of the rig protocol that carries
/// samples.
pub fn recorded_keys(keys: &Keys) -> Vec<(String, Topic)> {
    vec![
        (keys.cmd_tendon.clone(), Topic::CmdTendon),
        (keys.measured_tendon.clone(), Topic::MeasuredTendon),
        (keys.measured_joint.clone(), Topic::MeasuredJoint),
        (keys.truth_joint.clone(), Topic::TruthJoint),
        (keys.twin_state.clone(), Topic::TwinState),
        (keys.twin_residual.clone(), Topic::TwinResidual),
        (keys.twin_params.clone(), Topic::TwinParams),
        (keys.fault.clone(), Topic::Fault),
    ]
}

const NUMBER: &str = r#"{"type":"number"}"#;

fn array(n: usize, what: &str) -> String {
    format!(
        r#"{{"type":"array","items":{NUMBER},"minItems":{n},"maxItems":{n},"description":"{what}"}}"#
    )
}

/// The JSON Schema of a topic's payload (docs/protocol.md).
pub fn json_schema(topic: Topic) -> (&'static str, String) {
    let head = r#""seq":{"type":"integer","minimum":0,"description":"+1 per sample of its publisher"},"t":{"type":"number","description":"s, the publisher's clock"}"#;
    let (name, fields, required): (&str, String, &str) = match topic {
        Topic::CmdTendon | Topic::MeasuredTendon => (
            "tendonjoint.TendonSample",
            format!(r#""h":{}"#, array(4, "actuator positions h_n (m), a pull positive")),
            r#"["seq","t","h"]"#,
        ),
        Topic::MeasuredJoint | Topic::TruthJoint => (
            "tendonjoint.JointSample",
            format!(
                r#""q":{},"theta":{}"#,
                array(4, "orientation M to F, unit quaternion [w, x, y, z]"),
                array(3, "[theta1, theta2, theta3] (rad), R = Rz(theta2) Ry(theta1) Rx(theta3)")
            ),
            r#"["seq","t","q","theta"]"#,
        ),
        Topic::TwinState => (
            "tendonjoint.TwinState",
            format!(
                r#""theta":{},"omega":{},"q":{},"tension":{},"L":{}"#,
                array(3, "rad"),
                array(3, "rad/s, in F"),
                array(4, "[w, x, y, z]"),
                array(4, "N"),
                array(4, "arc lengths (m)")
            ),
            r#"["seq","t","theta","omega","q","tension","L"]"#,
        ),
        Topic::TwinResidual => (
            "tendonjoint.Residual",
            format!(
                r#""dtheta":{},"angle":{{"type":"number","description":"rad, in [0, pi]"}}"#,
                array(3, "measured minus predicted (rad)")
            ),
            r#"["seq","t","dtheta","angle"]"#,
        ),
        Topic::TwinParams => (
            "tendonjoint.TwinParams",
            format!(
                r#""refit":{{"type":"integer","minimum":1}},"frames":{{"type":"integer","minimum":0}},"values":{{"type":"object","additionalProperties":{NUMBER},"description":"the TendonJoint FMU's parameters the twin runs, by name (SI; Booleans 0 / 1)"}},"estimates":{{"type":"array","items":{{"type":"object","properties":{{"name":{{"type":"string"}},"unit":{{"type":"string"}},"previous":{NUMBER},"value":{{"type":["number","null"]}},"standard_error":{{"type":["number","null"]}}}},"required":["name","unit","previous","value","standard_error"]}}}},"residual_before_deg":{},"residual_after_deg":{}"#,
                array(3, "the window's residual RMS before the refit (deg)"),
                array(3, "after it (deg)")
            ),
            r#"["seq","t","refit","frames","values","estimates","residual_before_deg","residual_after_deg"]"#,
        ),
        Topic::Fault => (
            "tendonjoint.Fault",
            r#""kind":{"type":"string"},"key":{"type":"string"},"detail":{"type":"string"},"count":{"type":"integer","minimum":0}"#.to_string(),
            r#"["seq","t","kind","key","detail","count"]"#,
        ),
    };
    (
        name,
        format!(
            r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{name}","type":"object","properties":{{{head},{fields}}},"required":{required}}}"#
        ),
    )
}

/// `t` (s) of a payload of `topic` on `key`, when it is valid (decodes, numbers finite).
pub fn payload_time(topic: Topic, key: &str, bytes: &[u8]) -> Option<f64> {
    match topic {
        Topic::CmdTendon | Topic::MeasuredTendon => {
            decode::<TendonSample>(key, bytes).ok().map(|p| p.t)
        }
        Topic::MeasuredJoint | Topic::TruthJoint => {
            decode::<JointSample>(key, bytes).ok().map(|p| p.t)
        }
        Topic::TwinState => decode::<TwinState>(key, bytes).ok().map(|p| p.t),
        Topic::TwinResidual => decode::<Residual>(key, bytes).ok().map(|p| p.t),
        Topic::TwinParams => decode::<TwinParams>(key, bytes).ok().map(|p| p.t),
        Topic::Fault => decode::<Fault>(key, bytes).ok().map(|p| p.t),
    }
}

/// The ROS 2 message of a valid native payload of `topic` on `key` (None if it has no ROS 2
/// topic or does not decode); the angle topics' velocities come from `diff`.
pub fn ros2_message(
    names: &Ros2Names,
    topic: Topic,
    key: &str,
    bytes: &[u8],
    diff: &mut Differentiator,
) -> Option<JointState> {
    fn of<T: Ros2Payload>(
        key: &str,
        bytes: &[u8],
        names: &Ros2Names,
        diff: &mut Differentiator,
    ) -> Option<JointState> {
        decode::<T>(key, bytes)
            .ok()
            .and_then(|p| p.joint_state(names, diff))
    }
    match topic {
        Topic::MeasuredJoint => of::<JointSample>(key, bytes, names, diff),
        Topic::MeasuredTendon | Topic::CmdTendon => of::<TendonSample>(key, bytes, names, diff),
        Topic::TwinState => of::<TwinState>(key, bytes, names, diff),
        Topic::TwinResidual => of::<Residual>(key, bytes, names, diff),
        Topic::TruthJoint | Topic::TwinParams | Topic::Fault => None,
    }
}

/// Counts of a recording.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RecordCounts {
    /// Messages written, per key.
    pub written: BTreeMap<String, u64>,
    /// Samples not written because they were not valid payloads of their key (or had t < 0,
    /// which an MCAP publish time cannot hold), per key.
    pub malformed: BTreeMap<String, u64>,
}

/// The ROS 2 topic a native key's samples are also written on, if any.
pub fn ros2_topic(topic: Topic) -> Option<Ros2Topic> {
    match topic {
        Topic::MeasuredJoint => Some(Ros2Topic::JointStates),
        Topic::MeasuredTendon => Some(Ros2Topic::TendonStates),
        Topic::CmdTendon => Some(Ros2Topic::TendonCommands),
        Topic::TwinState => Some(Ros2Topic::TwinJointStates),
        Topic::TwinResidual => Some(Ros2Topic::TwinResidual),
        Topic::TruthJoint | Topic::TwinParams | Topic::Fault => None,
    }
}

/// Writes the samples of a rig's keys into an MCAP file.
pub struct McapRecorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    channels: Vec<(String, Topic, u16)>,
    /// The ROS 2 channels: topic, name, channel id, the velocities' differentiator.
    ros2: Vec<(Ros2Topic, String, u16, Differentiator)>,
    names: Ros2Names,
    sequence: u32,
    counts: RecordCounts,
}

impl<W: Write + Seek> McapRecorder<W> {
    /// A recorder of `keys` writing to `w`: a schema and a channel per key of [`recorded_keys`],
    /// and the ROS 2 channels named by `names`.
    pub fn new(w: W, keys: &Keys, names: &Ros2Names) -> Result<Self, RecordingError> {
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("tendon-joint ", env!("CARGO_PKG_VERSION")))
            .create(w)
            .map_err(mcap_err)?;
        let mut channels = Vec::new();
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for (key, topic) in recorded_keys(keys) {
            let (name, schema) = json_schema(topic);
            let id = match schemas.get(name) {
                Some(id) => *id,
                None => {
                    let id = writer
                        .add_schema(name, "jsonschema", schema.as_bytes())
                        .map_err(mcap_err)?;
                    schemas.insert(name, id);
                    id
                }
            };
            let channel = writer
                .add_channel(id, &key, "json", &BTreeMap::new())
                .map_err(mcap_err)?;
            channels.push((key, topic, channel));
        }
        let schema = writer
            .add_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.as_bytes())
            .map_err(mcap_err)?;
        let mut ros2 = Vec::new();
        for t in Ros2Topic::ALL {
            let name = names.topic(t);
            let channel = writer
                .add_channel(schema, &name, "cdr", &BTreeMap::new())
                .map_err(mcap_err)?;
            ros2.push((t, name, channel, Differentiator::default()));
        }
        Ok(McapRecorder {
            writer,
            channels,
            ros2,
            names: names.clone(),
            sequence: 0,
            counts: RecordCounts::default(),
        })
    }

    /// Records one sample received on `key` at `log_time` (ns since the Unix epoch). Returns
    /// whether it was written: a key that is not recorded is ignored, an invalid payload is
    /// counted in [`RecordCounts::malformed`].
    pub fn record(
        &mut self,
        key: &str,
        bytes: &[u8],
        log_time: u64,
    ) -> Result<bool, RecordingError> {
        let Some((k, topic, channel)) = self.channels.iter().find(|c| c.0 == key) else {
            return Ok(false);
        };
        // t in [0, 1.8e10 s]: an MCAP publish time is u64 ns
        let Some(t) =
            payload_time(*topic, key, bytes).filter(|t| *t >= 0.0 && *t * 1e9 < u64::MAX as f64)
        else {
            *self.counts.malformed.entry(k.clone()).or_default() += 1;
            return Ok(false);
        };
        let header = mcap::records::MessageHeader {
            channel_id: *channel,
            sequence: self.sequence,
            log_time,
            publish_time: (t * 1e9).round() as u64,
        };
        self.writer
            .write_to_known_channel(&header, bytes)
            .map_err(mcap_err)?;
        self.sequence = self.sequence.wrapping_add(1);
        *self.counts.written.entry(k.clone()).or_default() += 1;
        let topic = *topic;
        if let Some(rt) = ros2_topic(topic) {
            let key = k.clone();
            let slot = self
                .ros2
                .iter_mut()
                .find(|r| r.0 == rt)
                .expect("a channel per ROS 2 topic");
            let msg = ros2_message(&self.names, topic, &key, bytes, &mut slot.3)
                .expect("the payload decoded above");
            let header = mcap::records::MessageHeader {
                channel_id: slot.2,
                sequence: self.sequence,
                ..header
            };
            self.writer
                .write_to_known_channel(&header, &encode_cdr(&msg))
                .map_err(mcap_err)?;
            self.sequence = self.sequence.wrapping_add(1);
            *self.counts.written.entry(slot.1.clone()).or_default() += 1;
        }
        Ok(true)
    }

    /// Records one ROS 2 message of `topic` as it came off the wire (CDR), received at
    /// `log_time` (ns), on its ROS 2 channel alone: for the topics whose native payload a
    /// JointState cannot give back (twin/joint_states, twin/residual). A message that is not a
    /// valid JointState is counted in [`RecordCounts::malformed`] under the topic's name.
    pub fn record_ros2(
        &mut self,
        topic: Ros2Topic,
        cdr: &[u8],
        log_time: u64,
    ) -> Result<bool, RecordingError> {
        let slot = self
            .ros2
            .iter()
            .find(|r| r.0 == topic)
            .expect("a channel per ROS 2 topic");
        let Ok(m) = crate::ros2::decode_cdr(&slot.1, cdr) else {
            *self.counts.malformed.entry(slot.1.clone()).or_default() += 1;
            return Ok(false);
        };
        let stamp = m.header.stamp;
        // a stamp before the epoch has no publish time in MCAP (u64 ns): malformed, as a native
        // payload with t < 0 is
        let Ok(sec) = u64::try_from(stamp.sec) else {
            *self.counts.malformed.entry(slot.1.clone()).or_default() += 1;
            return Ok(false);
        };
        let publish_time = sec * 1_000_000_000 + u64::from(stamp.nanosec);
        let header = mcap::records::MessageHeader {
            channel_id: slot.2,
            sequence: self.sequence,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, cdr)
            .map_err(mcap_err)?;
        self.sequence = self.sequence.wrapping_add(1);
        *self.counts.written.entry(slot.1.clone()).or_default() += 1;
        Ok(true)
    }

    /// The counts so far.
    pub fn counts(&self) -> &RecordCounts {
        &self.counts
    }

    /// Writes the summary and the footer.
    pub fn finish(mut self) -> Result<RecordCounts, RecordingError> {
        self.writer.finish().map_err(mcap_err)?;
        Ok(self.counts)
    }
}

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    /// The channel's topic (the key expression), shared by the channel's messages.
    pub topic: Arc<str>,
    /// When it was received (ns since the Unix epoch).
    pub log_time: u64,
    /// The payload's `t` (ns).
    pub publish_time: u64,
    /// The payload.
    pub data: Vec<u8>,
}

const MAGIC: &[u8] = b"\x89MCAP0\r\n";
/// The opcode of a chunk, whose records are nested.
const CHUNK: u8 = 0x06;

/// Walks the records of an MCAP file (and the records nested in its uncompressed chunks) and
/// checks that each fits in what contains it, so that a corrupted length is an error naming its
/// byte offset before the `mcap` crate reads the file: the crate's reader (0.26) panics on some
/// lengths (found by the `recordings` fuzz target: a record whose length runs past the end).
fn check_layout(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err("not an MCAP file (no magic at its start)".into());
    }
    let finished = bytes.len() >= 2 * MAGIC.len() && &bytes[bytes.len() - MAGIC.len()..] == MAGIC;
    let to = if finished {
        bytes.len() - MAGIC.len()
    } else {
        bytes.len()
    };
    walk_records(bytes, MAGIC.len(), to)?;
    if !finished {
        return Err(format!(
            "truncated after byte {}: its records are whole but its end (footer and magic) is missing, the recording was not finished",
            bytes.len()
        ));
    }
    Ok(())
}

/// The little-endian u64 at `at` in `b`, if it is all there.
fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    b.get(at..at.checked_add(8)?)
        .map(|x| u64::from_le_bytes(x.try_into().expect("8 bytes")))
}

/// The end of `len` bytes from `start`, when it is within `limit`.
fn span_end(start: usize, len: u64, limit: usize) -> Option<usize> {
    usize::try_from(len)
        .ok()
        .and_then(|l| start.checked_add(l))
        .filter(|e| *e <= limit)
}

/// Checks the records in `bytes[from..to]` (and those nested in uncompressed chunks); offsets
/// are reported from the file's start.
fn walk_records(bytes: &[u8], from: usize, to: usize) -> Result<(), String> {
    let mut at = from;
    while at < to {
        let opcode = bytes[at];
        let len = u64_at(&bytes[..to], at + 1)
            .ok_or_else(|| format!("broken at byte {at}: a record header runs past its end"))?;
        let body = at + 9;
        let end = span_end(body, len, to).ok_or_else(|| {
            format!(
                "broken at byte {at} of {}: a record (opcode {opcode:#04x}) of {len} bytes runs past the end of its {}",
                bytes.len(),
                if from == MAGIC.len() { "file" } else { "chunk" }
            )
        })?;
        if opcode == CHUNK && from != MAGIC.len() {
            // the format has messages in chunks, never chunks: a file of chunks within chunks
            // would have this walk recurse until the stack overflows
            return Err(format!("broken at byte {at}: a chunk inside a chunk"));
        }
        if opcode == CHUNK {
            // start, end, uncompressed size (u64 each), crc (u32), compression (u32 + bytes),
            // records (u64 + bytes)
            let chunk = &bytes[..end];
            let header = || format!("broken at byte {at}: a chunk header runs past its end");
            let clen = chunk
                .get(body + 28..body + 32)
                .map(|x| u32::from_le_bytes(x.try_into().expect("4 bytes")) as usize)
                .ok_or_else(header)?;
            let rec_len_at = body + 32 + clen;
            let rlen = u64_at(chunk, rec_len_at).ok_or_else(header)?;
            let rend = span_end(rec_len_at + 8, rlen, end).ok_or_else(|| {
                format!("broken at byte {at}: a chunk's records run past the chunk")
            })?;
            if clen == 0 {
                // uncompressed: its records are checked like the file's
                walk_records(bytes, rec_len_at + 8, rend)?;
            }
        }
        at = end;
    }
    Ok(())
}

/// Every message of an MCAP file, in file order. A file that is truncated or corrupted is an
/// error saying where it broke: the byte offset of a record that does not fit, or after how
/// many messages (and which log time) the reader stopped.
pub fn read_mcap(bytes: &[u8]) -> Result<Vec<RecordedMessage>, RecordingError> {
    check_layout(bytes).map_err(RecordingError::Mcap)?;
    // chunk CRCs checked: a flipped byte in a chunk is an error, not a changed sample
    let options = mcap::read::Options::ValidateChunkCrcs.into();
    let stream = mcap::MessageStream::new_with_options(bytes, options).map_err(|e| {
        RecordingError::Mcap(format!("not an MCAP file, or its start is damaged: {e}"))
    })?;
    let mut out: Vec<RecordedMessage> = Vec::new();
    // one topic string per channel, shared by its messages (a copy per message of a 1 MB topic
    // took 3.9 GB for 4,000 messages)
    let mut topics: HashMap<u16, Arc<str>> = HashMap::new();
    for m in stream {
        let m = m.map_err(|e| {
            RecordingError::Mcap(format!(
                "broken after {} messages{}: {e}",
                out.len(),
                out.last()
                    .map(|l| format!(" (the last at log time {} ns)", l.log_time))
                    .unwrap_or_default()
            ))
        })?;
        let topic = topics
            .entry(m.channel.id)
            .or_insert_with(|| Arc::from(m.channel.topic.as_str()))
            .clone();
        out.push(RecordedMessage {
            topic,
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.into_owned(),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An uncompressed chunk record holding `records`.
    fn chunk(records: &[u8]) -> Vec<u8> {
        let mut body = vec![0u8; 8 + 8 + 8 + 4];
        body.extend_from_slice(&0u32.to_le_bytes()); // compression: "" (none)
        body.extend_from_slice(&(records.len() as u64).to_le_bytes());
        body.extend_from_slice(records);
        let mut out = vec![CHUNK];
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// A finished recording of one measured/tendon sample at t = 0.125 s.
    fn one_sample() -> Vec<u8> {
        let keys = Keys::new("rig0").unwrap();
        let path = std::env::temp_dir().join(format!("tj-one-sample-{}.mcap", std::process::id()));
        let file = std::fs::File::create(&path).unwrap();
        let mut w = McapRecorder::new(file, &keys, &Ros2Names::for_rig("rig0")).unwrap();
        let sample = TendonSample {
            seq: 0,
            t: 0.125,
            h: [0.0; 4],
        };
        let payload = serde_json::to_vec(&sample).unwrap();
        assert!(w.record(&keys.measured_tendon, &payload, 1).unwrap());
        w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        bytes
    }

    #[test]
    fn a_chunk_inside_a_chunk_is_refused_where_it_starts() {
        let mut nested = chunk(&[]);
        for _ in 0..3 {
            nested = chunk(&nested);
        }
        let file = [MAGIC, &nested, MAGIC].concat();
        let e = read_mcap(&file).unwrap_err().to_string();
        // the first nested chunk's header: magic, the outer chunk's opcode, length and fields
        let at = MAGIC.len() + 9 + 8 + 8 + 8 + 4 + 4 + 8;
        assert_eq!(e, format!("broken at byte {at}: a chunk inside a chunk"));
    }

    #[test]
    fn a_changed_byte_in_a_chunk_fails_its_crc() {
        let good = one_sample();
        assert_eq!(read_mcap(&good).unwrap().len(), 2); // the native and the ROS 2 channel
        let at = good
            .windows(5)
            .position(|w| w == b"0.125")
            .expect("the sample's t in the chunk");
        let mut bad = good.clone();
        bad[at + 2] = b'9';
        let e = read_mcap(&bad).unwrap_err().to_string();
        assert!(e.contains("CRC"), "{e}");
    }

    #[test]
    fn a_ros2_stamp_before_the_epoch_is_malformed_not_time_zero() {
        let keys = Keys::new("rig0").unwrap();
        let names = Ros2Names::for_rig("rig0");
        let mut w = McapRecorder::new(std::io::Cursor::new(Vec::new()), &keys, &names).unwrap();
        let state = |sec| JointState {
            header: crate::ros2::Header {
                stamp: crate::ros2::Time { sec, nanosec: 7 },
                frame_id: "socket".into(),
            },
            name: ["theta1", "theta2", "theta3"].map(String::from).to_vec(),
            position: vec![0.0; 3],
            velocity: vec![],
            effort: vec![],
        };
        let topic = Ros2Topic::TwinJointStates;
        assert!(w.record_ros2(topic, &encode_cdr(&state(5)), 1).unwrap());
        assert!(!w.record_ros2(topic, &encode_cdr(&state(-5)), 2).unwrap());
        assert_eq!(w.counts().malformed.values().sum::<u64>(), 1);
    }
}
