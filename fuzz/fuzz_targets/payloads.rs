//! The Zenoh payloads of every key: arbitrary bytes are decoded as each payload type; one that
//! decodes is finite, encodes, and decodes again to the same value.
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
    // a rig id is a key chunk: whatever it is, Keys::new refuses or builds keys under it
    if let Ok(id) = std::str::from_utf8(data) {
        if let Ok(k) = Keys::new(id) {
            assert!(k.cmd_tendon.starts_with("tendonjoint/") && !id.contains('/'));
        }
    }
});
