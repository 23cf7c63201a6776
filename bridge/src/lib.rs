//! The Zenoh bridge of tendon-joint: the rig protocol of `contracts.md` section 5
//! ([`protocol`]: keys, JSON payloads, QoS) and a session that never scouts, with counted,
//! typed publishers and subscribers ([`link`]). The FMU's drive and shadow modes, the virtual
//! rig (`tendon-joint rig`) and the twin service (`tendon-joint twin`) are built on it.
//!
//! The crate does not depend on the model library, so the protocol can be used by any program;
//! without its default feature `link` it does not depend on zenoh either (the payloads alone, for
//! tools and fuzzers that only read or write them).

#[cfg(feature = "link")]
pub mod link;
pub mod protocol;
#[cfg(feature = "mcap")]
pub mod recording;
pub mod ros2;

#[cfg(feature = "link")]
pub use link::{open, BridgeError, Counts, Inbox, Liveliness, NodeMode, Options, Outbox};
pub use protocol::{
    Fault, JointSample, Keys, Malformed, ParamEstimate, Residual, RigIdError, TendonSample, Topic,
    TwinParams, TwinState, DEFAULT_RIG,
};
#[cfg(feature = "link")]
pub use zenoh;
#[cfg(feature = "link")]
pub use zenoh::Session;
