//! `tendon-joint drive cmd.csv`: plays a command file (the CSV layout of `excite` and
//! `calibrate`: `t,h1..h4`) on a rig in real time. Every command is checked against the rig's
//! position and rate limits before the first is sent: a file that breaks them is refused, naming
//! the time and the tendon, and nothing is sent. Then each command goes out on cmd/tendon at its
//! own time after the start (t is the file's, relative to its first row), under the driver's
//! liveliness token.

use super::session::{due, interrupt_flag};
use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;
use tendon_joint::calibration::Recording;
use tendon_joint_bridge::link::{close, declare_token};
use tendon_joint_bridge::{Outbox, TendonSample, Topic};

/// Options of `tendon-joint drive`.
#[derive(Args, Clone, Debug)]
pub struct DriveArgs {
    /// The command file (CSV: t,h1,h2,h3,h4).
    pub commands: PathBuf,
    /// How to reach the rig.
    #[command(flatten)]
    pub link: super::session::ClientArgs,
    /// The rig's position limit (m): a command above it refuses the file.
    #[arg(long, default_value_t = 0.01, value_name = "M")]
    pub pos_limit: f64,
    /// The rig's rate limit (m/s): a command moving faster refuses the file.
    #[arg(long, default_value_t = 0.05, value_name = "M_PER_S")]
    pub rate_limit: f64,
}

/// Checks every command against the limits; the first violation names its time and tendon.
pub fn check_limits(rec: &Recording, pos_limit: f64, rate_limit: f64) -> Result<(), String> {
    for (name, v) in [("--pos-limit", pos_limit), ("--rate-limit", rate_limit)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} = {v}: must be finite and > 0"));
        }
    }
    for (k, c) in rec.commands.iter().enumerate() {
        if c.h.len() != 4 {
            return Err(format!(
                "the rig protocol carries 4 actuator positions; the file has {}",
                c.h.len()
            ));
        }
        for (n, h) in c.h.iter().enumerate() {
            if h.abs() > pos_limit {
                return Err(format!(
                    "t = {} s: h{} = {h} m exceeds the position limit {pos_limit} m",
                    c.t,
                    n + 1
                ));
            }
            if let Some(prev) = k.checked_sub(1).map(|j| &rec.commands[j]) {
                let rate = (h - prev.h[n]).abs() / (c.t - prev.t);
                if rate > rate_limit {
                    return Err(format!(
                        "t = {} s: h{} moves at {rate} m/s, above the rate limit {rate_limit} m/s",
                        c.t,
                        n + 1
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Plays the file; prints the count sent and the worst lateness (JSON).
pub fn main(args: &DriveArgs) -> Result<(), String> {
    let rec = Recording::load_csv(&args.commands).map_err(|e| e.to_string())?;
    if rec.commands.is_empty() {
        return Err(format!("{}: no command", args.commands.display()));
    }
    if rec.skipped > 0 {
        return Err(format!(
            "{}: {} rows with non-finite values: a command file must be whole",
            args.commands.display(),
            rec.skipped
        ));
    }
    check_limits(&rec, args.pos_limit, args.rate_limit)
        .map_err(|e| format!("{}: {e}; nothing was sent", args.commands.display()))?;
    let keys = args.link.keys()?;
    let stop = interrupt_flag();
    let session = args.link.open()?;
    let result = (|| -> Result<(usize, f64), String> {
        let mut out =
            Outbox::new(&session, &keys.cmd_tendon, Topic::CmdTendon).map_err(|e| e.to_string())?;
        let _token = declare_token(&session, &keys.alive_driver).map_err(|e| e.to_string())?;
        let t0 = rec.commands[0].t;
        let start = Instant::now();
        let mut worst: f64 = 0.0;
        let mut sent = 0;
        for c in &rec.commands {
            if stop.load(Ordering::SeqCst) {
                break;
            }
            let due = due(c.t - t0, c.t)?;
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            worst = worst.max(start.elapsed().as_secs_f64() - (c.t - t0));
            let h = [c.h[0], c.h[1], c.h[2], c.h[3]];
            out.publish(|seq| TendonSample { seq, t: c.t, h })
                .map_err(|e| e.to_string())?;
            sent += 1;
        }
        Ok((sent, worst))
    })();
    let _ = close(&session);
    let (sent, worst) = result?;
    println!(
        "{}",
        serde_json::json!({
            "commands": args.commands.display().to_string(),
            "sent": sent,
            "of": rec.commands.len(),
            "worst_lateness_s": worst,
        })
    );
    Ok(())
}
