//! `tendon-joint replay run.mcap`: republishes a recording's rig streams (measured/tendon,
//! measured/joint and a virtual rig's truth/joint) on Zenoh in their own timing, or faster, so
//! that a twin (`twin`, the FMU in shadow mode) or a recorder runs on recorded data as on the live
//! rig. The samples go out at their payload's `t` (the rig's clock), shifted to start now and
//! divided by `--speed`; natively as the recorded JSON bytes, byte for byte, or with `--protocol
//! ros2` as their ROS 2 JointState (a ROS 2 node `tendon_replay`). The replay declares the rig's
//! liveliness token while it runs. Commands (cmd/tendon) and the twin's own keys are not
//! replayed: a replay drives no rig and does not answer for a twin.

use super::session::{due, interrupt_flag, Protocol, Ros2Args};
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};
use tendon_joint_bridge::link::{close, declare_token, Ros2Node};
use tendon_joint_bridge::protocol::decode;
use tendon_joint_bridge::recording::read_mcap;
use tendon_joint_bridge::ros2::Ros2Topic;
use tendon_joint_bridge::{JointSample, Outbox, TendonSample, Topic};

/// Options of `tendon-joint replay`.
#[derive(Args, Clone, Debug)]
pub struct ReplayArgs {
    /// The recording (MCAP, as `record` writes it).
    pub recording: PathBuf,
    /// Where to publish: the endpoints of a router or of the twin's peer, and the rig id whose
    /// keys the recording holds.
    #[command(flatten)]
    pub link: super::session::ClientArgs,
    /// Endpoints to listen on as well (a twin may connect here, as to a rig), comma-separated.
    #[arg(long, default_value = "", value_name = "ENDPOINTS")]
    pub listen: String,
    /// Playback speed: 1 is the recording's own timing, 10 ten times faster.
    #[arg(long, default_value_t = 1.0, value_name = "X")]
    pub speed: f64,
    /// Wait this long (wall-clock s) after declaring the publishers before the first sample, so
    /// that subscribers find the routes.
    #[arg(long, default_value_t = 0.5, value_name = "S")]
    pub lead: f64,
    /// The protocol to publish in: the native keys, or ROS 2.
    #[arg(long, value_enum, default_value_t = Protocol::Native)]
    pub protocol: Protocol,
    /// The ROS 2 topics' names (with --protocol ros2).
    #[command(flatten)]
    pub ros2: Ros2Args,
}

/// What `replay` prints on exit (JSON).
#[derive(Debug, Default, serde::Serialize)]
pub struct ReplaySummary {
    pub recording: String,
    /// Samples published, per key (native) or ROS 2 topic.
    pub published: std::collections::BTreeMap<String, u64>,
    /// Samples of the replayed keys that are not valid payloads (skipped).
    pub skipped: u64,
    /// Rig time of the first and last sample replayed (s).
    pub t_first: Option<f64>,
    pub t_last: Option<f64>,
    /// Wall-clock seconds the replay took, and the largest lateness of a sample (s).
    pub duration: f64,
    pub max_late: f64,
}

/// One sample to replay: rig time, which stream, the recorded bytes.
struct Item {
    t: f64,
    stream: usize,
    bytes: Vec<u8>,
}

/// Replays the recording, then prints the summary.
pub fn main(args: &ReplayArgs) -> Result<(), String> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        return Err(format!("--speed = {}: must be finite and > 0", args.speed));
    }
    if !(args.lead.is_finite() && args.lead >= 0.0) {
        return Err(format!("--lead = {}: must be finite and >= 0 s", args.lead));
    }
    let keys = args.link.keys()?;
    let name = args.recording.display().to_string();
    let bytes = std::fs::read(&args.recording).map_err(|e| format!("{name}: {e}"))?;
    let messages = read_mcap(&bytes).map_err(|e| format!("{name}: {e}"))?;
    let streams = [
        (keys.measured_tendon.clone(), Topic::MeasuredTendon),
        (keys.measured_joint.clone(), Topic::MeasuredJoint),
        (keys.truth_joint.clone(), Topic::TruthJoint),
    ];
    let mut summary = ReplaySummary {
        recording: name.clone(),
        ..ReplaySummary::default()
    };
    let mut items = Vec::new();
    for m in messages {
        let Some(stream) = streams.iter().position(|(k, _)| **k == *m.topic) else {
            continue;
        };
        let t = match streams[stream].1 {
            Topic::MeasuredTendon => decode::<TendonSample>(&m.topic, &m.data).map(|p| p.t),
            _ => decode::<JointSample>(&m.topic, &m.data).map(|p| p.t),
        };
        match t {
            Ok(t) => items.push(Item {
                t,
                stream,
                bytes: m.data,
            }),
            Err(_) => summary.skipped += 1,
        }
    }
    if items.is_empty() {
        return Err(format!(
            "{name}: no samples of {} or {} (--rig-id {})",
            keys.measured_tendon, keys.measured_joint, keys.rig
        ));
    }
    // in the rig's time order (a recording is in arrival order); ties keep it
    items.sort_by(|a, b| a.t.total_cmp(&b.t));

    let stop = interrupt_flag();
    let mut opts = super::session::session_options(
        &args.link.connect,
        &args.listen,
        &args.link.config,
        Duration::from_secs(5),
    );
    if opts.connect.is_empty() && opts.listen.is_empty() && args.link.config.is_none() {
        return Err("--connect and --listen are both empty: nowhere to publish".into());
    }
    opts.timeout = Duration::from_secs(5);
    let session = tendon_joint_bridge::open(&opts).map_err(|e| e.to_string())?;
    let result = (|| -> Result<(), String> {
        let mut node = match args.protocol {
            Protocol::Native => None,
            Protocol::Ros2 => Some(
                Ros2Node::new(&session, &args.ros2.names(&keys.rig)?, "tendon_replay")
                    .map_err(|e| e.to_string())?,
            ),
        };
        let mut outs = Vec::new();
        for (key, topic) in &streams {
            let out = match (&mut node, topic) {
                (None, _) => Some(Outbox::new(&session, key, *topic)),
                (Some(n), Topic::MeasuredTendon) => Some(Outbox::ros2(n, Ros2Topic::TendonStates)),
                (Some(n), Topic::MeasuredJoint) => Some(Outbox::ros2(n, Ros2Topic::JointStates)),
                // ROS 2 has no topic for a virtual rig's truth
                (Some(_), _) => None,
            };
            outs.push(out.transpose().map_err(|e| e.to_string())?);
        }
        let _token = declare_token(&session, &keys.alive_rig).map_err(|e| e.to_string())?;
        println!(
            "replay {}: {} samples of rig {} from t = {} s to {} s at {}x",
            name,
            items.len(),
            keys.rig,
            items[0].t,
            items[items.len() - 1].t,
            args.speed
        );
        std::thread::sleep(Duration::from_secs_f64(args.lead));
        let start = Instant::now();
        let t0 = items[0].t;
        for item in &items {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let due = due((item.t - t0) / args.speed, item.t)?;
            let now = start.elapsed();
            if due > now {
                std::thread::sleep(due - now);
            } else {
                summary.max_late = summary.max_late.max((now - due).as_secs_f64());
            }
            let Some(out) = &mut outs[item.stream] else {
                continue;
            };
            let (key, topic) = &streams[item.stream];
            let sent = match (&node, topic) {
                (None, _) => out.publish_raw(item.bytes.clone()),
                (Some(_), Topic::MeasuredTendon) => {
                    let p: TendonSample = decode(key, &item.bytes).map_err(|e| e.to_string())?;
                    out.publish(|_| p).map(|_| ())
                }
                (Some(_), _) => {
                    let p: JointSample = decode(key, &item.bytes).map_err(|e| e.to_string())?;
                    out.publish(|_| p).map(|_| ())
                }
            };
            sent.map_err(|e| e.to_string())?;
            *summary.published.entry(out.key().to_string()).or_default() += 1;
            summary.t_first.get_or_insert(item.t);
            summary.t_last = Some(item.t);
        }
        summary.duration = start.elapsed().as_secs_f64();
        Ok(())
    })();
    let closed = close(&session);
    result?;
    closed.map_err(|e| e.to_string())?;
    println!(
        "{}",
        serde_json::to_string(&summary).map_err(|e| e.to_string())?
    );
    Ok(())
}
