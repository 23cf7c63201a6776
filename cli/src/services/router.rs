//! `tendon-joint router`: a zenoh router that the rig, drivers and twins connect to, so that each
//! sees the others' samples (peers do not forward between other peers). It listens on explicit
//! endpoints only (loopback by default) and never scouts, like every other service; the soak with
//! faults (`scripts/soak.sh`) kills and restarts it.

use super::session::{interrupt_flag, session_options};
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tendon_joint_bridge::link::close;
use tendon_joint_bridge::{open, NodeMode, Options};

/// Where the router listens by default (the rig's default port, which a router takes instead).
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";
/// How often the router looks at its stop flag and deadline.
const TICK: Duration = Duration::from_millis(20);

/// Options of `tendon-joint router`.
#[derive(Args, Clone, Debug)]
pub struct RouterArgs {
    /// Endpoints to listen on, comma-separated.
    #[arg(long, default_value = DEFAULT_LISTEN, value_name = "ENDPOINTS")]
    pub listen: String,
    /// Endpoints of other routers to connect to, comma-separated. Default: none.
    #[arg(long, default_value = "", value_name = "ENDPOINTS")]
    pub connect: String,
    /// A zenoh JSON5 configuration file (TLS, user/password, ACL). Scouting stays off.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run this long (wall-clock s), then exit. Default: until Ctrl-C.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
}

/// What the router reports on exit (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct RouterSummary {
    pub listen: Vec<String>,
    /// Wall-clock seconds the router ran.
    pub duration: f64,
}

/// The router's session options: mode router, the given endpoints, scouting off.
pub fn options(args: &RouterArgs) -> Options {
    Options {
        mode: NodeMode::Router,
        ..session_options(
            &args.connect,
            &args.listen,
            &args.config,
            Duration::from_secs(5),
        )
    }
}

/// Run the router until `stop` is raised or `args.duration` has passed; `ready` gets the ready
/// line once it listens.
pub fn run(
    args: &RouterArgs,
    stop: Arc<AtomicBool>,
    ready: impl FnOnce(&str),
) -> Result<RouterSummary, String> {
    if let Some(d) = args.duration {
        if !(d.is_finite() && d >= 0.0) {
            return Err(format!("--duration = {d}: must be finite and >= 0"));
        }
    }
    let opts = options(args);
    if opts.listen.is_empty() && opts.config_file.is_none() {
        return Err("--listen: a router needs at least one endpoint to listen on".into());
    }
    let session = open(&opts).map_err(|e| e.to_string())?;
    let started = Instant::now();
    ready(&format!("router listening on {}", opts.listen.join(",")));
    let deadline = args.duration.map(Duration::from_secs_f64);
    while !stop.load(Ordering::SeqCst) {
        let elapsed = started.elapsed();
        match deadline {
            Some(d) if elapsed >= d => break,
            Some(d) => std::thread::sleep(TICK.min(d - elapsed)),
            None => std::thread::sleep(TICK),
        }
    }
    let summary = RouterSummary {
        listen: opts.listen.clone(),
        duration: started.elapsed().as_secs_f64(),
    };
    close(&session).map_err(|e| e.to_string())?;
    Ok(summary)
}

/// `tendon-joint router`.
pub fn main(args: &RouterArgs, json: bool) -> Result<(), String> {
    let summary = run(args, interrupt_flag(), |line| {
        println!("{line}");
        let _ = std::io::stdout().flush();
    })?;
    if json {
        println!(
            "{}",
            serde_json::to_string(&summary).map_err(|e| e.to_string())?
        );
    } else {
        println!("router stopped after {:.3} s", summary.duration);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use tendon_joint_bridge::link::config;

    #[test]
    fn the_router_listens_only_where_told_and_never_scouts() {
        let args = RouterArgs {
            listen: "tcp/127.0.0.1:17448".into(),
            connect: String::new(),
            config: None,
            duration: Some(0.0),
        };
        let c = config(&options(&args)).unwrap();
        let json: serde_json::Value = serde_json::from_str(&format!("{c}")).unwrap();
        assert_eq!(json["mode"], "router");
        assert_eq!(
            json["listen"]["endpoints"],
            serde_json::json!(["tcp/127.0.0.1:17448"])
        );
        assert_eq!(json["connect"]["endpoints"], serde_json::json!([]));
        assert_eq!(json["scouting"]["multicast"]["enabled"], false);
        assert_eq!(json["scouting"]["gossip"]["enabled"], false);
    }

    #[test]
    fn a_router_with_nowhere_to_listen_is_refused() {
        let args = RouterArgs {
            listen: " ".into(),
            connect: String::new(),
            config: None,
            duration: Some(0.0),
        };
        let e = run(&args, Arc::new(AtomicBool::new(false)), |_| {}).unwrap_err();
        assert!(e.contains("--listen"), "{e}");
    }
}
