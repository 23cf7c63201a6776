//! The stand-alone programs of the rig bridge (contracts.md section 5), behind the `zenoh`
//! feature: `tendon-joint rig` (a virtual rig), `tendon-joint twin` (an FMU in shadow
//! mode as a service), `tendon-joint router` (a zenoh router on explicit endpoints) and
//! `tendon-joint bench-zenoh` (loopback latency).

pub mod bench;
pub mod fmu;
pub mod rig;
pub mod router;
pub mod session;
pub mod twin;
