//! `twin --foxglove HOST:PORT`: a live view of the rig and its twin in Foxglove (feature
//! `foxglove`): the twin serves the Foxglove WebSocket protocol (the `foxglove` crate), with the
//! measured and the predicted angles as `sensor_msgs/msg/JointState` (ROS 2 schema, CDR, the same
//! messages as bridge::ros2's) and the link's orientation for each as a 3-D transform
//! (`foxglove.FrameTransforms`, JSON): parent frame `socket` (F), children `link_measured` and
//! `link_twin`, so that Foxglove's 3-D panel shows the rig and its twin side by side.

use std::sync::Arc;
use tendon_joint::geometry::rotation::quaternion_from_angles;
use tendon_joint_bridge::ros2::{
    encode_cdr, Header, JointState, Ros2Names, Ros2Topic, Time, JOINT_STATE, JOINT_STATE_DEFINITION,
};

/// The transforms' topic.
pub const TRANSFORMS_TOPIC: &str = "/tf";
/// The schema name of the transforms (Foxglove's well-known FrameTransforms).
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";

/// The JSON Schema of `foxglove.FrameTransforms` as the live view writes it.
const FRAME_TRANSFORMS_SCHEMA: &str = r#"{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"foxglove.FrameTransforms","type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}}"#;

/// A Foxglove WebSocket server with the twin's channels.
pub struct LiveView {
    measured: Arc<foxglove::RawChannel>,
    predicted: Arc<foxglove::RawChannel>,
    transforms: Arc<foxglove::RawChannel>,
    names: Ros2Names,
    handle: Option<foxglove::WebSocketServerHandle>,
    /// Channels and the server are connected through it while it lives.
    _context: Arc<foxglove::Context>,
    /// The port the server listens on.
    pub port: u16,
}

fn fox_err(what: &str, e: impl std::fmt::Display) -> String {
    format!("--foxglove: {what}: {e}")
}

impl LiveView {
    /// Serves on `addr` (`host:port`; port 0 picks a free one), with the topics of `names`.
    pub fn start(addr: &str, names: Ros2Names) -> Result<LiveView, String> {
        let (host, port) = addr
            .rsplit_once(':')
            .and_then(|(h, p)| p.parse::<u16>().ok().map(|p| (h.to_string(), p)))
            .ok_or_else(|| format!("--foxglove {addr:?}: HOST:PORT, e.g. 127.0.0.1:8765"))?;
        let ctx = foxglove::Context::new();
        let joint_state = || {
            foxglove::Schema::new(
                JOINT_STATE,
                "ros2msg",
                JOINT_STATE_DEFINITION.as_bytes().to_vec(),
            )
        };
        let channel = |topic: String, encoding: &str, schema: foxglove::Schema| {
            foxglove::ChannelBuilder::new(topic.clone())
                .context(&ctx)
                .message_encoding(encoding)
                .schema(schema)
                .build_raw()
                .map_err(|e| fox_err(&format!("channel {topic}"), e))
        };
        let measured = channel(names.topic(Ros2Topic::JointStates), "cdr", joint_state())?;
        let predicted = channel(
            names.topic(Ros2Topic::TwinJointStates),
            "cdr",
            joint_state(),
        )?;
        let transforms = channel(
            TRANSFORMS_TOPIC.into(),
            "json",
            foxglove::Schema::new(
                FRAME_TRANSFORMS,
                "jsonschema",
                FRAME_TRANSFORMS_SCHEMA.as_bytes().to_vec(),
            ),
        )?;
        let handle = foxglove::WebSocketServer::new()
            .name("tendon-joint twin")
            .bind(host, port)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| fox_err(&format!("serving on {addr}"), e))?;
        Ok(LiveView {
            measured,
            predicted,
            transforms,
            names,
            port: handle.port(),
            handle: Some(handle),
            _context: ctx,
        })
    }

    /// Logs one instant: the rig's measured angles and the twin's predicted ones at time `t` (s),
    /// and the link's orientation of each.
    pub fn log(&self, t: f64, measured: [f64; 3], predicted: [f64; 3]) {
        let stamp = Time::from_seconds(t).unwrap_or_default();
        let message = |theta: [f64; 3]| JointState {
            header: Header {
                stamp,
                frame_id: self.names.frame_id.clone(),
            },
            name: self.names.joints.to_vec(),
            position: theta.to_vec(),
            velocity: Vec::new(),
            effort: Vec::new(),
        };
        self.measured.log(&encode_cdr(&message(measured)));
        self.predicted.log(&encode_cdr(&message(predicted)));
        let transform = |child: &str, theta: [f64; 3]| {
            let q = quaternion_from_angles(theta);
            serde_json::json!({
                "timestamp": {"sec": stamp.sec, "nsec": stamp.nanosec},
                "parent_frame_id": self.names.frame_id,
                "child_frame_id": child,
                "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                "rotation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w},
            })
        };
        let msg = serde_json::json!({"transforms": [
            transform("link_measured", measured),
            transform("link_twin", predicted),
        ]});
        self.transforms.log(msg.to_string().as_bytes());
    }

    /// Stops the server.
    pub fn stop(mut self) {
        if let Some(h) = self.handle.take() {
            h.stop().wait_blocking();
        }
    }
}
