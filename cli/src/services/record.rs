//! `tendon-joint record`: subscribes to a rig's keys (commands, measurements, the virtual rig's
//! truth, the twin's prediction and residual, faults) and writes them into an MCAP file, one
//! channel per key ([`tendon_joint_bridge::recording`]), and the rig's and twin's samples again as
//! ROS 2 JointState channels (CDR) for rosbag2 and Foxglove. Samples are queued by the subscribers'
//! callbacks (at most [`QUEUE`]; a sample that finds the queue full is counted as dropped) and
//! written by this thread, so a slow disk never blocks Zenoh.

use super::session::interrupt_flag;
use super::session::Protocol;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{sync_channel, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tendon_joint::geometry::rotation::{quaternion_from_angles, quaternion_wxyz};
use tendon_joint_bridge::link::close;
use tendon_joint_bridge::protocol::{encode, Malformed};
use tendon_joint_bridge::recording::{recorded_keys, ros2_topic, McapRecorder, RecordCounts};
use tendon_joint_bridge::ros2::{decode_cdr, Attachment, JointState, Ros2Names, Ros2Topic};
use tendon_joint_bridge::zenoh::Wait;
use tendon_joint_bridge::Keys;

/// The queue between the subscribers and the writer (samples): 10 s of every key at 1 kHz.
pub const QUEUE: usize = 70_000;

/// Options of `tendon-joint record`.
#[derive(Args, Clone, Debug)]
pub struct RecordArgs {
    /// The MCAP file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// How to reach the rig.
    #[command(flatten)]
    pub link: super::session::ClientArgs,
    /// Record this long (wall-clock s). Default: until Ctrl-C.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Where the rig's and twin's samples come from: their native keys, or (ros2) their ROS 2
    /// topics, whose tendon_states, tendon_commands and joint_states are also written on the
    /// native channels (as measured/tendon, cmd/tendon, measured/joint) so that `calibrate`
    /// reads the file; the keys ROS 2 has no topic for (truth/joint, twin/params, fault) are
    /// recorded natively either way.
    #[arg(long, value_enum, default_value_t = super::session::Protocol::Native)]
    pub protocol: super::session::Protocol,
    /// The ROS 2 channels' names.
    #[command(flatten)]
    pub ros2: super::session::Ros2Args,
}

/// A sample for the writer: on a native key (by index), or a ROS 2 message kept as it came.
enum Item {
    Native(usize, Vec<u8>, u64),
    Ros2(Ros2Topic, Vec<u8>, u64),
}

/// The native key and payload a ROS 2 rig topic's message stands for (None for the twin's
/// topics, whose native payloads hold more than a JointState).
fn native_of(
    names: &Ros2Names,
    keys: &Keys,
    topic: Ros2Topic,
    m: &JointState,
    a: &Attachment,
) -> Option<Result<(String, Vec<u8>), String>> {
    let key = names.key(topic);
    let json = |r: Result<Vec<u8>, Malformed>| r.map_err(|e| e.to_string());
    Some(match topic {
        Ros2Topic::TendonStates | Ros2Topic::TendonCommands => {
            let native = if topic == Ros2Topic::TendonStates {
                &keys.measured_tendon
            } else {
                &keys.cmd_tendon
            };
            json(
                names
                    .tendon_sample(&key, m, a)
                    .and_then(|p| encode(native, &p)),
            )
            .map(|b| (native.clone(), b))
        }
        Ros2Topic::JointStates => json(
            names
                .joint_sample(&key, m, a, |th| {
                    quaternion_wxyz(&quaternion_from_angles(th))
                })
                .and_then(|p| encode(&keys.measured_joint, &p)),
        )
        .map(|b| (keys.measured_joint.clone(), b)),
        Ros2Topic::TwinJointStates | Ros2Topic::TwinResidual => return None,
    })
}

/// What `record` prints on exit (JSON).
#[derive(Debug, serde::Serialize)]
pub struct RecordSummary {
    /// The file written.
    pub out: String,
    /// Wall-clock seconds recorded.
    pub duration: f64,
    /// Messages written and payloads refused, per key.
    #[serde(flatten)]
    pub counts: RecordCounts,
    /// Samples dropped because the writer's queue was full.
    pub dropped: u64,
    /// ROS 2 samples refused (no or a malformed attachment, not a JointState in CDR, names that
    /// are not the rig's), with --protocol ros2.
    pub ros2_refused: u64,
}

fn write<W: std::io::Write + std::io::Seek>(
    recorder: &mut McapRecorder<W>,
    names: &[String],
    item: Item,
) -> Result<bool, tendon_joint_bridge::recording::RecordingError> {
    match item {
        Item::Native(i, bytes, t) => recorder.record(&names[i], &bytes, t),
        Item::Ros2(topic, bytes, t) => recorder.record_ros2(topic, &bytes, t),
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Records until Ctrl-C or `--duration`; prints the ready line once subscribed, then the summary.
pub fn main(args: &RecordArgs) -> Result<(), String> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration = {d}: must be finite and > 0 s"));
        }
    }
    let keys = args.link.keys()?;
    let ros2 = args.ros2.names(&keys.rig)?;
    let file =
        std::fs::File::create(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut recorder = McapRecorder::new(std::io::BufWriter::new(file), &keys, &ros2)
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    let stop = interrupt_flag();
    let session = args.link.open()?;
    let (tx, rx) = sync_channel::<Item>(QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let names: Vec<String> = recorded_keys(&keys).into_iter().map(|(k, _)| k).collect();
    let mut subscribers = Vec::new();
    let send = {
        let dropped = dropped.clone();
        move |tx: &SyncSender<Item>, item: Item| {
            if let Err(TrySendError::Full(_)) = tx.try_send(item) {
                dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    };
    let ros2_topics: &[Ros2Topic] = match args.protocol {
        Protocol::Native => &[],
        Protocol::Ros2 => &Ros2Topic::ALL,
    };
    for (i, key) in names.iter().enumerate() {
        let topic = recorded_keys(&keys)[i].1;
        if ros2_topic(topic).is_some_and(|t| ros2_topics.contains(&t)) {
            continue; // it comes from its ROS 2 topic
        }
        let (tx, send) = (tx.clone(), send.clone());
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let item = Item::Native(i, sample.payload().to_bytes().into_owned(), now_ns());
                send(&tx, item);
            })
            .wait()
            .map_err(|e| format!("declaring a subscriber on {key}: {e}"))?;
        subscribers.push(sub);
    }
    let ros2_errors = Arc::new(AtomicU64::new(0));
    for &topic in ros2_topics {
        let (tx, send, names2, keys2) = (tx.clone(), send.clone(), ros2.clone(), keys.clone());
        let index: Vec<String> = names.clone();
        let errors = ros2_errors.clone();
        let key = ros2.key(topic);
        let k = key.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes().into_owned();
                let t = now_ns();
                let att = sample.attachment().map(|a| a.to_bytes().into_owned());
                let decoded = Attachment::decode(&k, att.as_deref())
                    .and_then(|a| decode_cdr(&k, &bytes).map(|m| (m, a)));
                let Ok((m, a)) = decoded else {
                    errors.fetch_add(1, Ordering::Relaxed);
                    return;
                };
                match native_of(&names2, &keys2, topic, &m, &a) {
                    None => send(&tx, Item::Ros2(topic, bytes, t)),
                    Some(Ok((native, json))) => {
                        let i = index
                            .iter()
                            .position(|n| *n == native)
                            .expect("a recorded key");
                        send(&tx, Item::Native(i, json, t));
                    }
                    Some(Err(_)) => {
                        errors.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .wait()
            .map_err(|e| format!("declaring a subscriber on {key}: {e}"))?;
        subscribers.push(sub);
    }
    drop(tx);
    println!(
        "record {}: recording {} keys into {}",
        keys.rig,
        names.len(),
        args.out.display()
    );
    let _ = std::io::stdout().flush();
    let start = Instant::now();
    let deadline = args.duration.map(Duration::from_secs_f64);
    let result = (|| -> Result<(), String> {
        loop {
            if stop.load(Ordering::SeqCst) || deadline.is_some_and(|d| start.elapsed() >= d) {
                return Ok(());
            }
            match rx.recv_timeout(Duration::from_millis(20)) {
                Ok(item) => {
                    write(&mut recorder, &names, item)
                        .map_err(|e| format!("{}: {e}", args.out.display()))?;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
        }
    })();
    drop(subscribers);
    // what was queued before the subscribers went is still recorded
    while let Ok(item) = rx.try_recv() {
        write(&mut recorder, &names, item).map_err(|e| format!("{}: {e}", args.out.display()))?;
    }
    let duration = start.elapsed().as_secs_f64();
    let _ = close(&session);
    result?;
    let counts = recorder
        .finish()
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    let summary = RecordSummary {
        out: args.out.display().to_string(),
        duration,
        counts,
        dropped: dropped.load(Ordering::Relaxed),
        ros2_refused: ros2_errors.load(Ordering::Relaxed),
    };
    println!(
        "{}",
        serde_json::to_string(&summary).map_err(|e| e.to_string())?
    );
    Ok(())
}
