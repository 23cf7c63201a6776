//! A virtual rig's recording for trying `tendon-joint calibrate` without a rig or Zenoh: a hidden
//! truth departed from the prototype as the calibration issue's acceptance case says (points by up
//! to 1 mm, offsets up to +/-0.5 mm, EA -30 %, B x2; friction off unless `--friction`), driven by
//! a command file (`tendon-joint excite --out cmd.csv`) and seen by the paper's tracker (its
//! registrations turned by up to DEG with `--registration=DEG`, identity otherwise).
//!
//! ```text
//! cargo run --release --features calibration --example virtual_recording -- cmd.csv run.csv truth.toml [SEED] [--friction] [--registration=DEG]
//! ```

use tendon_joint::calibration::{record_virtual, Departure, Recording, RigParams};
use tendon_joint::control::tracker::TrackerSpec;
use tendon_joint::Friction;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let friction = args.iter().any(|a| a == "--friction");
    let registration: f64 = match args.iter().find_map(|a| a.strip_prefix("--registration=")) {
        Some(v) => v
            .parse::<f64>()
            .map_err(|e| format!("--registration={v}: {e}"))?
            .to_radians(),
        None => 0.0,
    };
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    if pos.len() < 3 {
        return Err(
            "usage: virtual_recording CMD.csv RUN.csv TRUTH.toml [SEED] [--friction] [--registration=DEG]".into(),
        );
    }
    let seed: u64 = pos.get(3).map_or(Ok(3), |s| s.parse())?;
    let cmds = Recording::load_csv(pos[0].as_ref())?.commands;
    let departure = Departure {
        friction: if friction {
            Departure::default().friction
        } else {
            Friction::OFF
        },
        registration,
        ..Default::default()
    };
    let truth = RigParams::prototype().perturbed(&departure, seed)?;
    let rec = record_virtual(
        &truth,
        &cmds,
        &TrackerSpec::paper(),
        seed.wrapping_add(1000),
    )?;
    rec.save_csv(pos[1].as_ref())?;
    truth.save(pos[2].as_ref())?;
    eprintln!(
        "{} commands, {} frames -> {}; truth -> {}",
        rec.commands.len(),
        rec.frames.len(),
        pos[1],
        pos[2]
    );
    Ok(())
}
