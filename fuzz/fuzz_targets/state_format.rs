//! The FMU-state format: arbitrary bytes, and mutated valid states, are decoded as the plant's
//! state; a buffer that decodes must encode back to the same bytes, so no two buffers mean the
//! same state and nothing the decoder accepts is silently altered.
//!
//! The format carries a length and a checksum, which random mutations almost never keep right.
//! So the first byte of an input picks how it is read: even, the rest as it is (the checks of
//! length and checksum); odd, the rest with its length and checksum rewritten to match, so the
//! mutations reach the fields behind them.
#![no_main]

use libfuzzer_sys::fuzz_target;
use modeldescription::{fnv1a64, FNV64_BASIS};
use TendonJoint::model::FmuModel;
use TendonJoint::models::Plant;
use TendonJoint::state_format::{decode, encode, FORMAT_VERSION};

/// Magic (8), version (4), payload length (8) in front; the checksum (8) behind.
const HEADER: usize = 20;
const TRAILER: usize = 8;

fn with_length_and_checksum(mut b: Vec<u8>) -> Vec<u8> {
    if b.len() >= HEADER + TRAILER {
        let payload = (b.len() - HEADER - TRAILER) as u64;
        b[12..20].copy_from_slice(&payload.to_le_bytes());
        let body = b.len() - TRAILER;
        let sum = fnv1a64(FNV64_BASIS, &b[..body]);
        b[body..].copy_from_slice(&sum.to_le_bytes());
    }
    b
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let bytes = if mode % 2 == 1 {
        with_length_and_checksum(rest.to_vec())
    } else {
        rest.to_vec()
    };
    let token = modeldescription::table().token();
    if let Ok(s) = decode(&bytes, token, <Plant as FmuModel>::LAYOUTS) {
        // a state of the current format re-encodes to its own bytes (an older one is written
        // in the current format, with other fields)
        if s.format == FORMAT_VERSION {
            assert_eq!(
                encode(&s, token),
                bytes,
                "a decoded state re-encodes differently"
            );
        }
    }
});
