//! The paper's open-loop sine (Fig. 4's conditions: theta1 = 20 deg sin(2 pi 0.5 t), 5 N minimum
//! pretension, 1 ms steps, 10 s) through the open-loop controller built on each params file
//! given, run on the truth's model: how well a controller that uses calibrated parameters tracks,
//! against one that uses the nominal ones (the calibration issue's acceptance case). Prints JSON:
//! per params file, the RMS and the largest tracking error (deg) of each angle.
//!
//! ```text
//! cargo run --release --features calibration --example calibrated_open_loop -- truth.toml [PARAMS.toml ...]
//! ```
//! Without PARAMS files it compares the prototype's parameters with the truth's own.

use tendon_joint::calibration::RigParams;
use tendon_joint::geometry::rotation::angles_from_quaternion;
use tendon_joint::scenario::{commands, replay, Scenario};
use tendon_joint::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(truth_path) = args.first() else {
        return Err("usage: calibrated_open_loop TRUTH.toml [PARAMS.toml ...]".into());
    };
    let plant = RigParams::load(truth_path.as_ref())?.model()?;
    let sc = Scenario::paper_sine();
    let mut controllers: Vec<(String, Model)> = vec![("prototype".into(), Model::prototype())];
    let others: Vec<&String> = if args.len() > 1 {
        args[1..].iter().collect()
    } else {
        vec![truth_path]
    };
    for p in others {
        controllers.push((p.clone(), RigParams::load(p.as_ref())?.model()?));
    }
    let mut out = serde_json::Map::new();
    for (name, controller) in &controllers {
        let q = replay(&plant, &sc, &commands(controller, &sc)?)?;
        let (mut sq, mut max) = ([0.0f64; 3], [0.0f64; 3]);
        for (k, q) in q.iter().enumerate() {
            let t = (k + 1) as f64 * sc.dt;
            let (th, r) = (angles_from_quaternion(q), sc.reference.theta(t));
            for i in 0..3 {
                let e = (th[i] - r[i]).to_degrees();
                sq[i] += e * e;
                max[i] = max[i].max(e.abs());
            }
        }
        let n = q.len() as f64;
        out.insert(
            name.clone(),
            serde_json::json!({
                "rms_deg": sq.map(|s| (s / n).sqrt()),
                "max_abs_deg": max,
            }),
        );
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
