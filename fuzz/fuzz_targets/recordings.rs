//! Recordings (MCAP, and the calibration's CSV layout) and params files (TOML and JSON): arbitrary
//! bytes are read as MCAP without a panic; arbitrary text is parsed without a panic; a recording
//! that parses has finite, strictly increasing times and writes and reads back equal; a params
//! file that parses builds a model or is refused by name.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tendon_joint::calibration::{Recording, RigParams};

fuzz_target!(|data: &[u8]| {
    if let Ok(messages) = tendon_joint_bridge::recording::read_mcap(data) {
        assert!(messages.len() <= data.len());
    }
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(rec) = Recording::from_csv_str(text, "fuzz.csv") {
        assert!(rec.commands.windows(2).all(|w| w[0].t < w[1].t));
        assert!(rec.frames.windows(2).all(|w| w[0].t < w[1].t));
        assert!(rec.commands.iter().all(|c| c.t.is_finite() && c.h.iter().all(|h| h.is_finite())));
        assert!(rec.frames.iter().all(|f| f.t.is_finite() && f.theta.iter().all(|x| x.is_finite())));
        if !rec.commands.is_empty() {
            let mut back = Recording::from_csv_str(&rec.to_csv_string(), "back.csv").unwrap();
            back.skipped = rec.skipped;
            assert_eq!(back, rec);
        }
    }
    for parsed in [
        toml::from_str::<RigParams>(text).ok(),
        serde_json::from_str::<RigParams>(text).ok(),
    ]
    .into_iter()
    .flatten()
    {
        if let Err(e) = parsed.model() {
            assert!(!e.to_string().is_empty());
        }
    }
});
