//! What every service shares: its Zenoh session options (explicit endpoints, no scouting), the
//! Ctrl-C flag that stops it, and a free loopback port for the benchmark's own rig.

use clap::Args;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;
use tendon_joint_bridge::link::parse_endpoints;
use tendon_joint_bridge::{NodeMode, Options, DEFAULT_RIG};

/// How a client of the rig reaches it: the options `record`, `drive` and `twin` share.
#[derive(Args, Clone, Debug)]
pub struct ClientArgs {
    /// Endpoints of the rig (or a router), comma-separated.
    #[arg(long, default_value = "tcp/127.0.0.1:7447", value_name = "ENDPOINTS")]
    pub connect: String,
    /// A zenoh JSON5 configuration file (TLS, user/password, ACL). Scouting stays off.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Rig id: keys are tendonjoint/<RIG>/...
    #[arg(long, default_value = DEFAULT_RIG, value_name = "RIG")]
    pub rig_id: String,
}

impl ClientArgs {
    /// The rig's keys (refused, naming --rig-id, for an id that is not one key chunk).
    pub fn keys(&self) -> Result<tendon_joint_bridge::Keys, String> {
        tendon_joint_bridge::Keys::new(&self.rig_id).map_err(|e| format!("--rig-id: {e}"))
    }

    /// A session on --connect (no listener) with --config, opened within 5 s.
    pub fn open(&self) -> Result<tendon_joint_bridge::Session, String> {
        let opts = session_options(&self.connect, "", &self.config, Duration::from_secs(5));
        tendon_joint_bridge::open(&opts).map_err(|e| e.to_string())
    }
}

/// Which protocol a service speaks on its data topics.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Protocol {
    /// The rig protocol's JSON keys, tendonjoint/<rig>/... (contracts.md section 5).
    #[default]
    Native,
    /// ROS 2 over Zenoh (rmw_zenoh's wire format, sensor_msgs/msg/JointState in CDR).
    Ros2,
}

/// The names of the ROS 2 topics (docs/protocol.md, "ROS 2"): those `--protocol ros2` speaks
/// and those of the ROS 2 channels `record` writes.
#[derive(Args, Clone, Debug)]
pub struct Ros2Args {
    /// ROS_DOMAIN_ID of the ROS 2 topics (0-232).
    #[arg(long, default_value_t = 0, value_name = "ID")]
    pub ros_domain: u32,
    /// Namespace of the ROS 2 topics (`/` or `/a/b`). Default: /<rig id>.
    #[arg(long, value_name = "NS")]
    pub ros_namespace: Option<String>,
    /// Names of the three angles in joint_states, twin/joint_states and twin/residual.
    #[arg(long, num_args = 3, default_values = ["theta1", "theta2", "theta3"], value_names = ["T1", "T2", "T3"])]
    pub ros_joint_names: Vec<String>,
    /// Names of the four actuators in tendon_states and tendon_commands.
    #[arg(long, num_args = 4, default_values = ["h1", "h2", "h3", "h4"], value_names = ["H1", "H2", "H3", "H4"])]
    pub ros_tendon_names: Vec<String>,
    /// header.frame_id of every ROS 2 message.
    #[arg(long, default_value = "socket", value_name = "FRAME")]
    pub ros_frame: String,
}

impl Default for Ros2Args {
    fn default() -> Self {
        let n = tendon_joint_bridge::ros2::Ros2Names::for_rig(DEFAULT_RIG);
        Ros2Args {
            ros_domain: n.domain,
            ros_namespace: None,
            ros_joint_names: n.joints.to_vec(),
            ros_tendon_names: n.tendons.to_vec(),
            ros_frame: n.frame_id,
        }
    }
}

impl Ros2Args {
    /// The names for rig `rig`, validated (an error names the option).
    pub fn names(&self, rig: &str) -> Result<tendon_joint_bridge::ros2::Ros2Names, String> {
        let mut n = tendon_joint_bridge::ros2::Ros2Names::for_rig(rig);
        n.domain = self.ros_domain;
        if let Some(ns) = &self.ros_namespace {
            n.namespace = ns.clone();
        }
        n.joints = self
            .ros_joint_names
            .clone()
            .try_into()
            .map_err(|v: Vec<String>| format!("--ros-joint-names: 3 names, not {}", v.len()))?;
        n.tendons = self
            .ros_tendon_names
            .clone()
            .try_into()
            .map_err(|v: Vec<String>| format!("--ros-tendon-names: 4 names, not {}", v.len()))?;
        n.frame_id = self.ros_frame.clone();
        n.validate()
            .map_err(|e| format!("--{}", e.replace('_', "-")))?;
        Ok(n)
    }
}

/// The stop flag of the long-running services, raised by Ctrl-C (SIGINT).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        if let Err(e) = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst)) {
            eprintln!("warning: no Ctrl-C handler ({e}); stop with --duration");
        }
        flag
    })
    .clone()
}

/// How long after a playback's start a sample at `seconds` into it is due: an error naming the
/// sample's time `t` (s) where that is negative or beyond what a `Duration` holds (a recording
/// whose times jump by 1e20 s), where `Duration::from_secs_f64` would panic.
pub fn due(seconds: f64, t: f64) -> Result<Duration, String> {
    Duration::try_from_secs_f64(seconds).map_err(|_| {
        format!(
            "the sample at t = {t} s is due {seconds} s into the playback: not a time to wait for"
        )
    })
}

/// Session options: peer mode, explicit endpoints, scouting off (the bridge's `open` forces it).
pub fn session_options(
    connect: &str,
    listen: &str,
    config: &Option<PathBuf>,
    timeout: Duration,
) -> Options {
    Options {
        mode: NodeMode::Peer,
        connect: parse_endpoints(connect),
        listen: parse_endpoints(listen),
        config_file: config.clone(),
        timeout,
    }
}

/// A port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free port on 127.0.0.1: {e}"))
}
