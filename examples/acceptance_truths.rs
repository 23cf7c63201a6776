//! The calibration's acceptance truths (`Departure::default()`: points by up to 1 mm, offsets up
//! to +/-0.5 mm, EA -30 %, B x2; friction off), seeds 1 to SEEDS (default 30), on the default
//! 60 s `excite`: whether the virtual rig starts (the static equilibrium of the first command,
//! as `record_virtual` and every fit's prediction solve it), and what share of the 1 ms commands
//! ends with a tendon slack. The same for the offsets alone and the points alone. `LO HI` (N)
//! replaces the excitation's pretension sweep (`excite --pretension LO HI`; default 15 25), and
//! `TILT ROLL` (deg) its amplitudes (`excite --tilt TILT --roll ROLL`).
//!
//! ```text
//! cargo run --release --features calibration --example acceptance_truths [-- SEEDS [LO HI [TILT ROLL]]]
//! ```

use tendon_joint::calibration::{excite, Departure, ExciteOptions, RigParams};
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::{Friction, Inputs, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seeds: u64 = std::env::args().nth(1).map_or(Ok(30), |s| s.parse())?;
    let mut opts = ExciteOptions::default();
    if let Some(lo) = std::env::args().nth(2) {
        let hi = std::env::args()
            .nth(3)
            .ok_or("the pretension sweep takes two values, LO HI (N)")?;
        opts.pretension = [lo.parse()?, hi.parse()?];
    }
    if let Some(tilt) = std::env::args().nth(4) {
        let roll = std::env::args()
            .nth(5)
            .ok_or("the amplitudes take two values, TILT ROLL (deg)")?;
        opts.tilt = tilt.parse::<f64>()?.to_radians();
        opts.roll = roll.parse::<f64>()?.to_radians();
    }
    println!(
        "excitation: pretension {} to {} N, tilt {:.1} deg, roll {:.1} deg",
        opts.pretension[0],
        opts.pretension[1],
        opts.tilt.to_degrees(),
        opts.roll.to_degrees()
    );
    let nominal = RigParams::prototype();
    let cmds = excite(&nominal.model()?, &opts)?;
    let acceptance = Departure {
        friction: Friction::OFF,
        ..Default::default()
    };
    let cases = [
        ("acceptance", acceptance),
        (
            "offsets alone",
            Departure {
                point: 0.0,
                ea_factor: 1.0,
                damping_factor: 1.0,
                ..acceptance
            },
        ),
        (
            "points alone",
            Departure {
                offset: 0.0,
                ea_factor: 1.0,
                damping_factor: 1.0,
                ..acceptance
            },
        ),
    ];
    for (label, departure) in cases {
        let mut failed = Vec::new();
        let mut shares = Vec::new();
        for seed in 1..=seeds {
            let model = nominal.perturbed(&departure, seed)?.model()?;
            let mut inputs = Inputs {
                h: cmds[0].h.clone(),
                tau_ext: Vec3::zeros(),
            };
            let fk = FkOptions::default();
            let eq = match static_forward_kinematics(&model, &inputs.h, &Vec3::zeros(), &fk) {
                Ok(eq) => eq,
                Err(e) => {
                    failed.push(format!("seed {seed}: {e}"));
                    continue;
                }
            };
            let mut state = model.initial_state(eq.theta, Vec3::zeros());
            let mut slack = 0usize;
            for w in cmds.windows(2) {
                inputs.h.copy_from_slice(&w[0].h);
                model.step(&mut state, w[1].t - w[0].t, &inputs)?;
                slack += usize::from(model.stretches(&state.q, &inputs).iter().any(|s| *s <= 0.0));
            }
            shares.push(slack as f64 / (cmds.len() - 1) as f64);
        }
        let mean = shares.iter().sum::<f64>() / shares.len().max(1) as f64;
        let most = shares.iter().copied().fold(0.0, f64::max);
        let some = shares.iter().filter(|s| **s > 0.0).count();
        println!(
            "{label}: {} of {seeds} seeds start; a tendon slack in {mean:.3} of the commands on average \
             (at most {most:.3}; {some} seeds ever)",
            seeds as usize - failed.len()
        );
        for f in &failed {
            println!("  {f}");
        }
    }
    Ok(())
}
