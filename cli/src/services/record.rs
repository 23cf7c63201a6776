//! `tendon-joint record`: subscribes to a rig's keys (commands, measurements, the virtual rig's
//! truth, the twin's prediction and residual, faults) and writes them into an MCAP file, one
//! channel per key ([`tendon_joint_bridge::recording`]), and the rig's and twin's samples again as
//! ROS 2 JointState channels (CDR) for rosbag2 and Foxglove. Samples are queued by the subscribers'
//! callbacks (at most [`QUEUE`]; a sample that finds the queue full is counted as dropped) and
//! written by this thread, so a slow disk never blocks Zenoh.

use super::session::interrupt_flag;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{sync_channel, RecvTimeoutError, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use tendon_joint_bridge::link::close;
use tendon_joint_bridge::recording::{recorded_keys, McapRecorder, RecordCounts};
use tendon_joint_bridge::zenoh::Wait;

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
    /// The ROS 2 channels' names.
    #[command(flatten)]
    pub ros2: super::session::Ros2Args,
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
    let (tx, rx) = sync_channel::<(usize, Vec<u8>, u64)>(QUEUE);
    let dropped = Arc::new(AtomicU64::new(0));
    let names: Vec<String> = recorded_keys(&keys).into_iter().map(|(k, _)| k).collect();
    let mut subscribers = Vec::new();
    for (i, key) in names.iter().enumerate() {
        let tx = tx.clone();
        let dropped = dropped.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let item = (i, sample.payload().to_bytes().into_owned(), now_ns());
                if let Err(TrySendError::Full(_)) = tx.try_send(item) {
                    dropped.fetch_add(1, Ordering::Relaxed);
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
                Ok((i, bytes, t)) => {
                    recorder
                        .record(&names[i], &bytes, t)
                        .map_err(|e| format!("{}: {e}", args.out.display()))?;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
        }
    })();
    drop(subscribers);
    // what was queued before the subscribers went is still recorded
    while let Ok((i, bytes, t)) = rx.try_recv() {
        recorder
            .record(&names[i], &bytes, t)
            .map_err(|e| format!("{}: {e}", args.out.display()))?;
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
    };
    println!(
        "{}",
        serde_json::to_string(&summary).map_err(|e| e.to_string())?
    );
    Ok(())
}
