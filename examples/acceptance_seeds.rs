//! The calibration's acceptance case over seeds: for each seed, a hidden truth departed from the
//! prototype as the issue says (points by up to 1 mm, offsets up to +/-0.5 mm, EA -30 %, B x2,
//! friction off), driven by the default `excite`, seen by the paper's tracker (20 Hz), and
//! calibrated from the nominal with every unknown free: how many unknowns are determined, the
//! largest distance of a determined estimate from the truth in standard errors, the points' RMS
//! error, the offsets' largest error, EA, and the residual against the truth's (the floor).
//!
//! `registration` runs the registration case instead (`tests/calibration.rs`): 20 s, both
//! tracker registrations turned by up to 4 deg, the points, offsets and the six registration
//! angles free, EA and B known, judged in the points' gauge.
//!
//! ```text
//! cargo run --release --features calibration,parallel --example acceptance_seeds [-- FROM-TO [registration]]
//! ```

use tendon_joint::calibration::*;
use tendon_joint::control::tracker::TrackerSpec;
use tendon_joint::Friction;

/// `fit`'s whitened residual RMS on `rec` over `truth`'s, per angle.
fn over_the_floor(
    rec: &Recording,
    truth: &RigParams,
    fit: &RigParams,
    sigma: [f64; 3],
) -> Result<[f64; 3], CalibrationError> {
    let (a, b) = (
        whitened_rms(rec, fit, sigma)?,
        whitened_rms(rec, truth, sigma)?,
    );
    Ok([0, 1, 2].map(|i| a[i] / b[i]))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (from, to) = match args.first() {
        Some(r) => {
            let (a, b) = r.split_once('-').ok_or("seeds as FROM-TO, e.g. 1-8")?;
            (a.parse::<u64>()?, b.parse::<u64>()?)
        }
        None => (1, 8),
    };
    let registration = args.iter().any(|a| a == "registration");
    let nominal = RigParams::prototype();
    let excitation = ExciteOptions {
        duration: if registration { 20.0 } else { 60.0 },
        ..Default::default()
    };
    let cmds = excite(&nominal.model()?, &excitation)?;
    let (mut within_3, mut at_floor) = (0, 0);
    for seed in from..=to {
        let departure = Departure {
            friction: Friction::OFF,
            registration: if registration { 4f64.to_radians() } else { 0.0 },
            ..Default::default()
        };
        let truth = nominal.perturbed(&departure, seed)?;
        let tracker_seed = if registration {
            seed + 100
        } else {
            seed + 1000
        };
        let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), tracker_seed)?;
        let (start, opts) = if registration {
            let mut start = nominal.clone();
            start.params.ea = truth.params.ea;
            start.params.damping = truth.params.damping;
            let mut opts = FitOptions::for_rig(&start);
            opts.unknowns
                .retain(|u| matches!(u, Unknown::Point { .. } | Unknown::Offset { .. }));
            opts.unknowns.extend(Unknown::registration());
            (start, opts)
        } else {
            (nominal.clone(), FitOptions::for_rig(&nominal))
        };
        let wall = std::time::Instant::now();
        let rep = calibrate(&rec, &start, &opts)?;
        let wall = wall.elapsed().as_secs_f64();
        // with the registration free, the truth is judged in the fit's gauge
        let seen = if registration {
            in_gauge(&truth, &start, &opts.unknowns)?
        } else {
            truth.clone()
        };
        let (mut determined, mut worst, mut worst_name) = (0, 0.0f64, String::new());
        let (mut points, mut n_points, mut offsets) = (0.0, 0, 0.0f64);
        let mut ea = String::new();
        let mut undetermined = Vec::new();
        for (u, e) in opts.unknowns.iter().zip(&rep.estimates) {
            let (t, v) = (u.value(&seen, &start), u.value(&rep.rig, &start));
            match u {
                Unknown::Point { .. } => {
                    points += (v - t).powi(2);
                    n_points += 1;
                }
                Unknown::Offset { .. } => offsets = offsets.max((v - t).abs()),
                Unknown::Stiffness => {
                    ea = format!(
                        ", EA {v:.0} N ({}, truth {t:.0})",
                        if e.value.is_some() {
                            "determined"
                        } else {
                            "undetermined"
                        }
                    )
                }
                _ => {}
            }
            match (e.value, e.standard_error) {
                (Some(v), Some(se)) => {
                    determined += 1;
                    let d = (v - t) / se;
                    if d.abs() > worst.abs() {
                        (worst, worst_name) = (d, e.name.clone());
                    }
                }
                _ => undetermined.push(e.name.clone()),
            }
        }
        let floor = over_the_floor(&rec, &truth, &rep.rig, opts.sigma)?;
        within_3 += usize::from(worst.abs() <= 3.0);
        at_floor += usize::from(floor.iter().all(|x| *x <= 1.05));
        println!(
            "seed {seed}: {determined} of {} determined, the farthest {worst:+.2} SE ({worst_name}); points {:.3} mm RMS, offsets within {:.3} mm{ea}; residual {:.3} / {:.3} / {:.3} x the truth's; {} evaluations, {wall:.1} s; undetermined: {}",
            opts.unknowns.len(),
            1e3 * (points / n_points.max(1) as f64).sqrt(),
            1e3 * offsets,
            floor[0],
            floor[1],
            floor[2],
            rep.evaluations,
            undetermined.join(" ")
        );
    }
    let n = to + 1 - from;
    println!(
        "every determined estimate within 3 SE on {within_3} of {n} seeds; the residual within 1.05x of the truth's on {at_floor} of {n}"
    );
    Ok(())
}
