//! The Zenoh payloads of every key: arbitrary bytes are decoded as each payload type; one that
//! decodes is finite, encodes, and decodes again to the same value. The same for the ROS 2
//! side: a CDR JointState and an rmw_zenoh attachment, and a decoded JointState taken as a
//! command or a measurement is either refused or finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tendon_joint_bridge::protocol::{decode, encode, Payload};
use tendon_joint_bridge::{Fault, JointSample, Keys, Residual, TendonSample, TwinState};

fn round_trip<T: Payload + PartialEq + std::fmt::Debug>(key: &str, data: &[u8]) {
    if let Ok(p) = decode::<T>(key, data) {
        assert!(p.numbers().iter().all(|(_, x)| x.is_finite()), "{p:?}");
        let bytes = encode(key, &p).expect("a decoded payload encodes");
        let again: T = decode(key, &bytes).expect("an encoded payload decodes");
        assert_eq!(again, p);
    }
}

fuzz_target!(|data: &[u8]| {
    let k = Keys::new("rig0").expect("a valid rig id");
    round_trip::<TendonSample>(&k.cmd_tendon, data);
    round_trip::<TendonSample>(&k.measured_tendon, data);
    round_trip::<JointSample>(&k.measured_joint, data);
    round_trip::<TwinState>(&k.twin_state, data);
    round_trip::<Residual>(&k.twin_residual, data);
    round_trip::<Fault>(&k.fault, data);
    // ROS 2: CDR JointState (either byte order in, little endian out) and the attachment
    if let Ok(m) = tendon_joint_bridge::ros2::decode_cdr("k", data) {
        let bytes = tendon_joint_bridge::ros2::encode_cdr(&m);
        assert_eq!(tendon_joint_bridge::ros2::decode_cdr("k", &bytes).expect("re-decodes"), m);
        let names = tendon_joint_bridge::ros2::Ros2Names::for_rig("rig0");
        if let Ok((_, h)) = names.tendon_command("k", &m) {
            assert!(h.iter().all(|x| x.is_finite()));
        }
    }
    if let Ok(a) = tendon_joint_bridge::ros2::Attachment::decode("k", Some(data)) {
        assert_eq!(a.encode(), data);
    }
    // a rig id is a key chunk: whatever it is, Keys::new refuses or builds keys under it
    if let Ok(id) = std::str::from_utf8(data) {
        if let Ok(k) = Keys::new(id) {
            assert!(k.cmd_tendon.starts_with("tendonjoint/") && !id.contains('/'));
        }
    }
});
