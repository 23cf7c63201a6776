//! The Zenoh bridge of tendon-joint: the rig protocol of `contracts.md` section 5
//! ([`protocol`]: keys, JSON payloads, QoS) and a session that never scouts, with counted,
//! typed publishers and subscribers ([`link`]). The FMU's drive and shadow modes, the virtual
//! rig (`tendon-joint rig`) and the twin service (`tendon-joint twin`) are built on it.
//!
//! The crate does not depend on the model library, so the protocol can be used by any program.

pub mod link;
pub mod protocol;

pub use link::{open, BridgeError, Counts, Inbox, Liveliness, NodeMode, Options, Outbox};
pub use protocol::{
    Fault, JointSample, Keys, Malformed, Residual, RigIdError, TendonSample, Topic, TwinState,
    DEFAULT_RIG,
};
pub use zenoh;
pub use zenoh::Session;
