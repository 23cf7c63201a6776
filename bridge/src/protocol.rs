//! The rig protocol of `contracts.md` section 5: key expressions, JSON payloads, QoS.
//!
//! Every payload is one JSON object (UTF-8, encoding `application/json`, SI units) with `seq`
//! (u64, +1 per sample of its publisher: a gap is a lost sample) and `t` (s, the publisher's
//! clock). Decoding is strict about what the contract fixes (array lengths, finite numbers) and
//! tolerant of extra fields, so a newer publisher does not break an older subscriber.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The rig id when none is given.
pub const DEFAULT_RIG: &str = "rig0";

/// Number of tendons the protocol carries (`h: [4 numbers]`).
pub const N_TENDONS: usize = 4;

/// A payload that does not meet the protocol: what is wrong, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {reason}")]
pub struct Malformed {
    /// The key (topic) the payload came from or was meant for.
    pub key: String,
    pub reason: String,
}

/// The key expressions of one rig.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Keys {
    pub rig: String,
    pub cmd_tendon: String,
    pub measured_tendon: String,
    pub measured_joint: String,
    /// A virtual rig's true orientation (tests only; a real rig has none).
    pub truth_joint: String,
    pub twin_state: String,
    pub twin_residual: String,
    /// The parameters a recalibrating twin runs (`twin --recalibrate`).
    pub twin_params: String,
    pub fault: String,
    pub alive_rig: String,
    pub alive_driver: String,
    pub alive_twin: String,
}

/// Why a rig id was refused: it becomes one chunk of every key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RigIdError {
    /// The id is empty.
    #[error("rig_id is empty")]
    Empty,
    /// The id holds a character that is a separator, wildcard or reserved in key expressions.
    #[error("rig_id = {rig:?} contains {c:?}: it must be one key chunk without /, *, $, ?, #, @ or spaces")]
    Reserved {
        /// The id.
        rig: String,
        /// The first character refused.
        c: char,
    },
}

impl Keys {
    /// The keys of rig `rig`, `tendonjoint/<rig>/...`. The id must be one non-empty key chunk
    /// without wildcards or reserved characters.
    pub fn new(rig: &str) -> Result<Keys, RigIdError> {
        if rig.is_empty() {
            return Err(RigIdError::Empty);
        }
        if let Some(c) = rig
            .chars()
            .find(|c| matches!(c, '/' | '*' | '$' | '?' | '#' | '@') || c.is_whitespace())
        {
            return Err(RigIdError::Reserved {
                rig: rig.to_string(),
                c,
            });
        }
        let k = |s: &str| format!("tendonjoint/{rig}/{s}");
        Ok(Keys {
            rig: rig.to_string(),
            cmd_tendon: k("cmd/tendon"),
            measured_tendon: k("measured/tendon"),
            measured_joint: k("measured/joint"),
            truth_joint: k("truth/joint"),
            twin_state: k("twin/state"),
            twin_residual: k("twin/residual"),
            twin_params: k("twin/params"),
            fault: k("fault"),
            alive_rig: k("alive/rig"),
            alive_driver: k("alive/driver"),
            alive_twin: k("alive/twin"),
        })
    }
}

/// The topics, for their QoS.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    CmdTendon,
    MeasuredTendon,
    MeasuredJoint,
    /// `truth/joint`: a virtual rig's true orientation (the payload of `measured/joint`).
    TruthJoint,
    TwinState,
    TwinResidual,
    /// `twin/params`: a recalibrating twin's parameters after each refit.
    TwinParams,
    Fault,
}

/// `cmd/tendon` and `measured/tendon`: actuator positions h_n, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TendonSample {
    pub seq: u64,
    pub t: f64,
    pub h: [f64; N_TENDONS],
}

/// `measured/joint`: the tracker's orientation (unit quaternion [w, x, y, z]) and angles, rad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointSample {
    pub seq: u64,
    pub t: f64,
    pub q: [f64; 4],
    pub theta: [f64; 3],
}

/// `twin/state`: the model's prediction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TwinState {
    pub seq: u64,
    pub t: f64,
    pub theta: [f64; 3],
    pub omega: [f64; 3],
    pub q: [f64; 4],
    pub tension: [f64; N_TENDONS],
    #[serde(rename = "L")]
    pub arc_length: [f64; N_TENDONS],
}

/// `twin/residual`: measured minus predicted.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Residual {
    pub seq: u64,
    pub t: f64,
    /// theta_measured - theta_predicted, rad.
    pub dtheta: [f64; 3],
    /// Rotation angle between the measured and the predicted orientation, rad, in [0, pi].
    pub angle: f64,
}

/// One unknown of a refit in `twin/params`: its estimate and standard error, both `null` when the
/// window did not determine it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParamEstimate {
    /// Short name (`O1.e1`, `h0_2`, `EA`, ...; docs/calibration.md).
    pub name: String,
    /// Unit of `value`, `standard_error` and `previous`.
    pub unit: String,
    /// The value the twin ran before this refit.
    pub previous: f64,
    pub value: Option<f64>,
    pub standard_error: Option<f64>,
}

/// `twin/params`: what a recalibrating twin (`twin --recalibrate`) runs after refit `refit`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TwinParams {
    pub seq: u64,
    /// Rig time (s) of the last frame of the refit's window.
    pub t: f64,
    /// The refit's number, from 1.
    pub refit: u64,
    /// The frames (measured/joint samples) the refit used.
    pub frames: u64,
    /// The TendonJoint FMU's parameters the twin now runs, by name (SI units; Booleans 0 / 1).
    pub values: std::collections::BTreeMap<String, f64>,
    /// Every unknown of the refit.
    pub estimates: Vec<ParamEstimate>,
    /// The window's residual RMS per angle (deg) before and after the refit.
    pub residual_before_deg: [f64; 3],
    pub residual_after_deg: [f64; 3],
}

/// `fault`: something went wrong that subscribers should know about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    pub seq: u64,
    pub t: f64,
    /// `watchdog`, `watchdog_cleared`, `position_limit`, `rate_limit`, `malformed`, `lost`,
    /// `restart`.
    pub kind: String,
    /// The key the fault is about.
    pub key: String,
    /// A human-readable explanation.
    pub detail: String,
    /// How many such faults this publisher has counted so far (malformed payloads, lost samples).
    pub count: u64,
}

/// A protocol payload: it names its fields' problems and knows its own finiteness rules.
pub trait Payload: Serialize + DeserializeOwned {
    /// `seq` of the sample.
    fn seq(&self) -> u64;
    /// `t` of the sample.
    fn time(&self) -> f64;
    /// The numeric fields that must be finite, by name.
    fn numbers(&self) -> Vec<(&'static str, f64)>;
}

/// `Payload` of a sample struct with `seq` and `t`; the closure lists its numbers by name.
macro_rules! payload {
    ($ty:ty, |$p:ident| $numbers:block) => {
        impl Payload for $ty {
            fn seq(&self) -> u64 {
                self.seq
            }
            fn time(&self) -> f64 {
                self.t
            }
            fn numbers(&self) -> Vec<(&'static str, f64)> {
                let $p = self;
                $numbers
            }
        }
    };
}

fn named<const N: usize>(
    name: &'static [&'static str; N],
    x: &[f64; N],
) -> Vec<(&'static str, f64)> {
    name.iter().copied().zip(x.iter().copied()).collect()
}

payload!(TendonSample, |p| {
    let mut v = vec![("t", p.t)];
    v.extend(named(&["h[0]", "h[1]", "h[2]", "h[3]"], &p.h));
    v
});

payload!(JointSample, |p| {
    let mut v = vec![("t", p.t)];
    v.extend(named(&["q[0]", "q[1]", "q[2]", "q[3]"], &p.q));
    v.extend(named(&["theta[0]", "theta[1]", "theta[2]"], &p.theta));
    v
});

payload!(TwinState, |p| {
    let mut v = vec![("t", p.t)];
    v.extend(named(&["theta[0]", "theta[1]", "theta[2]"], &p.theta));
    v.extend(named(&["omega[0]", "omega[1]", "omega[2]"], &p.omega));
    v.extend(named(&["q[0]", "q[1]", "q[2]", "q[3]"], &p.q));
    v.extend(named(
        &["tension[0]", "tension[1]", "tension[2]", "tension[3]"],
        &p.tension,
    ));
    v.extend(named(&["L[0]", "L[1]", "L[2]", "L[3]"], &p.arc_length));
    v
});

payload!(Residual, |p| {
    let mut v = vec![("t", p.t), ("angle", p.angle)];
    v.extend(named(&["dtheta[0]", "dtheta[1]", "dtheta[2]"], &p.dtheta));
    v
});

payload!(Fault, |p| { vec![("t", p.t)] });

payload!(TwinParams, |p| {
    let mut v = vec![("t", p.t)];
    v.extend(p.values.values().map(|x| ("values", *x)));
    for e in &p.estimates {
        v.push(("estimates.previous", e.previous));
        v.extend(e.value.map(|x| ("estimates.value", x)));
        v.extend(e.standard_error.map(|x| ("estimates.standard_error", x)));
    }
    v.extend(named(
        &[
            "residual_before_deg[0]",
            "residual_before_deg[1]",
            "residual_before_deg[2]",
        ],
        &p.residual_before_deg,
    ));
    v.extend(named(
        &[
            "residual_after_deg[0]",
            "residual_after_deg[1]",
            "residual_after_deg[2]",
        ],
        &p.residual_after_deg,
    ));
    v
});

fn check_finite<T: Payload>(key: &str, p: &T) -> Result<(), Malformed> {
    for (name, x) in p.numbers() {
        if !x.is_finite() {
            return Err(Malformed {
                key: key.to_string(),
                reason: format!("{name} = {x} is not finite"),
            });
        }
    }
    Ok(())
}

/// Decode a payload received on `key`: valid UTF-8 JSON of the schema, numbers finite.
pub fn decode<T: Payload>(key: &str, bytes: &[u8]) -> Result<T, Malformed> {
    let bad = |reason: String| Malformed {
        key: key.to_string(),
        reason,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| bad(format!("not UTF-8: {e}")))?;
    let p: T = serde_json::from_str(text).map_err(|e| bad(format!("not a valid payload: {e}")))?;
    check_finite(key, &p)?;
    Ok(p)
}

/// Encode a payload for `key`; a non-finite number is refused (JSON has no NaN), naming it.
pub fn encode<T: Payload>(key: &str, p: &T) -> Result<Vec<u8>, Malformed> {
    check_finite(key, p)?;
    serde_json::to_vec(p).map_err(|e| Malformed {
        key: key.to_string(),
        reason: format!("could not encode: {e}"),
    })
}

/// Theta of a unit quaternion in the contract's convention is computed by the model library; the
/// rotation angle between two unit quaternions [w, x, y, z] is needed here for residuals:
/// `2 atan2(|vec(a* b)|, |scalar(a* b)|)`, in [0, pi], exact near 0.
pub fn rotation_angle(a: [f64; 4], b: [f64; 4]) -> f64 {
    // a* b = (w1 w2 + v1.v2, w1 v2 - w2 v1 - v1 x v2)
    let (w1, x1, y1, z1) = (a[0], a[1], a[2], a[3]);
    let (w2, x2, y2, z2) = (b[0], b[1], b[2], b[3]);
    let w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2;
    let x = w1 * x2 - w2 * x1 - (y1 * z2 - z1 * y2);
    let y = w1 * y2 - w2 * y1 - (z1 * x2 - x1 * z2);
    let z = w1 * z2 - w2 * z1 - (x1 * y2 - y1 * x2);
    let v = (x * x + y * y + z * z).sqrt();
    2.0 * v.atan2(w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_follow_the_contract() {
        let k = Keys::new("rig0").unwrap();
        assert_eq!(k.cmd_tendon, "tendonjoint/rig0/cmd/tendon");
        assert_eq!(k.measured_joint, "tendonjoint/rig0/measured/joint");
        assert_eq!(k.alive_twin, "tendonjoint/rig0/alive/twin");
        for bad in ["", "a/b", "r*", "x y", "$rig"] {
            let e = Keys::new(bad).unwrap_err();
            assert!(e.to_string().contains("rig_id"), "{e}");
        }
    }

    #[test]
    fn decode_is_strict_about_lengths_and_numbers() {
        let k = "tendonjoint/rig0/cmd/tendon";
        let ok: TendonSample =
            decode(k, br#"{"seq":3,"t":0.5,"h":[0,1e-3,0,0],"extra":1}"#).unwrap();
        assert_eq!(ok.seq, 3);
        assert_eq!(ok.h[1], 1e-3);
        for bad in [
            &br#"{"seq":3,"t":0.5,"h":[0,0,0]}"#[..],
            br#"{"seq":3,"t":0.5,"h":[0,0,0,0,0]}"#,
            br#"{"seq":-1,"t":0.5,"h":[0,0,0,0]}"#,
            br#"{"seq":1,"t":0.5,"h":[0,NaN,0,0]}"#,
            br#"{"seq":1,"t":0.5,"h":[0,1e999,0,0]}"#,
            br#"{"seq":1,"h":[0,0,0,0]}"#,
            b"not json",
            b"\xff\xfe",
        ] {
            assert!(
                decode::<TendonSample>(k, bad).is_err(),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    #[test]
    fn encode_refuses_non_finite_naming_the_field() {
        let s = TendonSample {
            seq: 0,
            t: 0.0,
            h: [0.0, f64::NAN, 0.0, 0.0],
        };
        let e = encode("k", &s).unwrap_err();
        assert!(e.reason.contains("h[1]"), "{e}");
        let twin = TwinState {
            seq: 1,
            t: 0.1,
            theta: [0.1, 0.2, 0.3],
            omega: [0.0; 3],
            q: [1.0, 0.0, 0.0, 0.0],
            tension: [1.0; 4],
            arc_length: [0.02; 4],
        };
        let bytes = encode("k", &twin).unwrap();
        let text = String::from_utf8(bytes.clone()).unwrap();
        assert!(text.contains("\"L\":"), "{text}");
        assert_eq!(decode::<TwinState>("k", &bytes).unwrap(), twin);
    }

    #[test]
    fn rotation_angle_is_the_angle_between() {
        let half = 0.3_f64 / 2.0;
        let a = [1.0, 0.0, 0.0, 0.0];
        let b = [half.cos(), 0.0, half.sin(), 0.0];
        assert!((rotation_angle(a, b) - 0.3).abs() < 1e-15);
        // q and -q are the same rotation
        let nb = [-b[0], -b[1], -b[2], -b[3]];
        assert!((rotation_angle(a, nb) - 0.3).abs() < 1e-15);
        assert_eq!(rotation_angle(b, b), 0.0);
    }
}
