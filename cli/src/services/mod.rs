//! The stand-alone programs of the rig bridge (contracts.md section 5), behind the `zenoh`
//! feature: `tendon-joint rig` (a virtual rig), `tendon-joint twin` (an FMU in shadow
//! mode as a service), `tendon-joint router` (a zenoh router on explicit endpoints),
//! `tendon-joint bench-zenoh` (loopback latency), `tendon-joint record` (the rig's keys into
//! MCAP), `tendon-joint drive` (a command file played on the rig) and `tendon-joint replay` (a
//! recording played back on Zenoh).

pub mod bench;
pub mod drive;
pub mod fmu;
#[cfg(feature = "foxglove")]
pub mod live;
pub mod recalibrate;
pub mod record;
pub mod replay;
pub mod rig;
pub mod router;
pub mod session;
pub mod twin;
