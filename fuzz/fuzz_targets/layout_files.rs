//! Layout files (TOML and JSON) and serialised parameters (JSON): arbitrary text is parsed; a
//! layout that parses is valid, writes, and reads back equal; parameters that parse either build
//! a model or are refused by name, and a model that builds takes a step or refuses it, without a
//! panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tendon_joint::{Inputs, Layout, Model, Params};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for parsed in [Layout::from_toml_str(text), Layout::from_json_str(text)] {
        if let Ok(l) = parsed {
            assert_eq!(Layout::from_toml_str(&l.to_toml_string()).as_ref(), Ok(&l));
            assert_eq!(Layout::from_json_str(&l.to_json_string()).as_ref(), Ok(&l));
        }
    }
    if let Ok(p) = serde_json::from_str::<Params>(text) {
        match Model::new(p) {
            Ok(m) => {
                let mut s = m.initial_state([0.0; 3], tendon_joint::Vec3::zeros());
                let inputs = Inputs::zeros(m.n_tendons());
                let _ = m.step(&mut s, 1e-3, &inputs);
                let o = m.outputs(&s, &inputs);
                assert!(o.theta.iter().all(|x| x.is_finite()));
            }
            Err(e) => assert!(!e.parameter().is_empty()),
        }
    }
});
