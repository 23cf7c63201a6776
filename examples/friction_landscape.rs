//! How the calibration's residual varies with the friction coefficients (issue 12): a virtual
//! rig with the acceptance's hidden truth (`Departure::default()`, seed 3: friction 0.3 / 0.25)
//! follows `DURATION` s (default 20) of the default `excite`, seen by the paper's tracker. The
//! truth's residual is then recomputed with `mu_s` (or `mu_k`, `--kinetic`) set to each of `N`
//! values from `LO` to `HI`, the rest of the truth kept, at two integrator tolerances (the fit's
//! rtol 1e-4 and the analysis's 1e-7). It prints the whitened cost (the sum over the three angles
//! of the squared whitened RMS: 3 is the tracker's noise), then how often the truth's joint
//! slides and how far a run with `mu_s` moved by `DMU` (default 5e-5) strays from it, and last
//! the cost with the friction known and EA or the first actuator offset moved a little, beside the
//! same for the truth without friction.
//!
//! `cargo run --release --features calibration --example friction_landscape -- [--kinetic] [LO HI N [DURATION [DMU]]]`
use tendon_joint::calibration::excite::{excite, ExciteOptions};
use tendon_joint::calibration::{
    predict_seen, record_virtual, whitened_rms, Departure, Recording, RigParams,
};
use tendon_joint::control::tracker::TrackerSpec;
use tendon_joint::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let kinetic = args.iter().any(|a| a == "--kinetic");
    let pos: Vec<f64> = args
        .iter()
        .filter(|a| !a.starts_with("--"))
        .map(|a| a.parse::<f64>().map_err(|e| format!("{a}: {e}")))
        .collect::<Result<_, _>>()?;
    let truth_mu = if kinetic { 0.25 } else { 0.3 };
    let arg = |i: usize, default: f64| pos.get(i).copied().unwrap_or(default);
    let (lo, hi, n) = (
        arg(0, truth_mu - 0.04),
        arg(1, truth_mu + 0.04),
        arg(2, 41.0) as usize,
    );
    let (duration, dmu) = (arg(3, 20.0), arg(4, 5e-5));
    let opts = ExciteOptions {
        duration,
        ..ExciteOptions::default()
    };
    let commands = excite(&Model::prototype(), &opts)?;
    let truth = RigParams::prototype().perturbed(&Departure::default(), 3)?;
    let spec = TrackerSpec::paper();
    let rec = record_virtual(&truth, &commands, &spec, 1003)?;
    let name = if kinetic { "mu_k" } else { "mu_s" };
    println!(
        "{duration} s of the default excite, truth of seed 3 (mu_s {}, mu_k {}), {} frames at 20 Hz",
        truth.params.friction.mu_static,
        truth.params.friction.mu_kinetic,
        rec.frames.len()
    );
    println!("| {name} | whitened cost, rtol 1e-4 | rtol 1e-7 |");
    println!("|---|---|---|");
    // `rig` integrated at `rtol` (atol a hundredth of it), and its whitened cost on `rec`
    let at = |rig: &RigParams, rtol: f64| {
        let mut rig = rig.clone();
        rig.params.tolerance.rtol = rtol;
        rig.params.tolerance.atol = rtol * 1e-2;
        rig
    };
    let cost = |rec: &Recording, rig: &RigParams, rtol: f64| {
        whitened_rms(rec, &at(rig, rtol), spec.angle_sigmas())
            .map(|w| w.iter().map(|x| x * x).sum::<f64>())
    };
    for i in 0..n {
        let mu = lo + (hi - lo) * i as f64 / (n.max(2) - 1) as f64;
        let mut rig = truth.clone();
        if kinetic {
            rig.params.friction.mu_kinetic = mu;
        } else {
            rig.params.friction.mu_static = mu;
        }
        println!(
            "| {mu:.6} | {:.4} | {:.4} |",
            cost(&rec, &rig, 1e-4)?,
            cost(&rec, &rig, 1e-7)?
        );
    }

    // The truth's slides, and a run with mu_s moved by dmu, both without noise, every 1 ms.
    let times: Vec<f64> = (0..(duration * 1e3) as usize)
        .map(|k| k as f64 * 1e-3)
        .collect();
    let tight = at(&truth, 1e-7);
    let mut moved = tight.clone();
    moved.params.friction.mu_static += dmu;
    let (a, b) = (
        predict_seen(&tight, &commands, &times)?,
        predict_seen(&moved, &commands, &times)?,
    );
    let speed: Vec<f64> = a.windows(2).map(|w| w[1].angle_to(&w[0]) / 1e-3).collect();
    let sliding = |k: usize| speed.get(k).is_some_and(|&v| v > 1e-2);
    let slides = (0..speed.len())
        .filter(|&k| sliding(k) && (k == 0 || !sliding(k - 1)))
        .count();
    let share = (0..speed.len()).filter(|&k| sliding(k)).count() as f64 / speed.len() as f64;
    let fastest = speed.iter().copied().fold(0.0, f64::max);
    println!(
        "\nthe truth slides (faster than 0.01 rad/s) in {:.1} % of the 1 ms calls, in {slides} slides, at up to {fastest:.1} rad/s",
        100.0 * share
    );
    for w in [5usize, 10, 20] {
        let near = rec
            .frames
            .iter()
            .filter(|f| {
                let c = (f.t * 1e3).round() as usize;
                (c.saturating_sub(w)..c + w).any(sliding)
            })
            .count();
        println!(
            "frames within {w} ms of a slide: {near} of {}",
            rec.frames.len()
        );
    }
    let apart: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x.angle_to(y)).collect();
    let largest = apart.iter().copied().fold(0.0, f64::max);
    let back = (0..apart.len() / 500)
        .filter(|w| apart[w * 500..(w + 1) * 500].iter().all(|&d| d < 1e-6))
        .count();
    println!(
        "mu_s + {dmu:e}: at most {largest:.2e} rad from the truth's run (rtol 1e-7, no noise); within 1e-6 rad over {back} of its {} half-second windows",
        apart.len() / 500
    );

    // With the friction known: the other unknowns moved a little, against the same truth
    // without friction (its own recording, the same tracker seed).
    println!("\n| moved (friction known) | cost, truth with friction | truth without |");
    println!("|---|---|---|");
    let frictionless = RigParams::prototype().perturbed(
        &Departure {
            friction: tendon_joint::Friction::OFF,
            ..Departure::default()
        },
        3,
    )?;
    let rec0 = record_virtual(&frictionless, &commands, &spec, 1003)?;
    println!(
        "| nothing | {:.4} | {:.4} |",
        cost(&rec, &truth, 1e-7)?,
        cost(&rec0, &frictionless, 1e-7)?
    );
    for d in [-1e-3, -1e-4, 1e-4, 1e-3] {
        let ea = |r: &RigParams| {
            let mut r = r.clone();
            r.params.ea *= 1.0 + d;
            r
        };
        println!(
            "| EA x (1 {d:+e}) | {:.4} | {:.4} |",
            cost(&rec, &ea(&truth), 1e-7)?,
            cost(&rec0, &ea(&frictionless), 1e-7)?
        );
    }
    for d in [-1e-6, -1e-7, 1e-7, 1e-6] {
        let h0 = |r: &RigParams| {
            let mut r = r.clone();
            if r.params.actuator_offsets.is_empty() {
                r.params.actuator_offsets = vec![0.0; r.params.layout.len()];
            }
            r.params.actuator_offsets[0] += d;
            r
        };
        println!(
            "| h0_1 {d:+e} m | {:.4} | {:.4} |",
            cost(&rec, &h0(&truth), 1e-7)?,
            cost(&rec0, &h0(&frictionless), 1e-7)?
        );
    }
    Ok(())
}
