//! Dry friction against the integrator's tolerance on a calibration excitation: the joint with
//! friction `MU_S MU_K` (default 0.3 / 0.25, the calibration's acceptance truth) follows
//! `DURATION` s (default 20) of the default `excite`, its commands held over 1 ms steps (the
//! FMU's case), at several tolerances, against a run at rtol 1e-10 / atol 1e-12. Prints the
//! angles' RMS and largest error at the 20 Hz of the paper's tracker, and the work.
//!
//! `cargo run --release --features calibration --example friction_tolerance -- [DURATION [MU_S MU_K]]`
use tendon_joint::calibration::excite::{excite, ExciteOptions};
use tendon_joint::*;

fn main() {
    let arg = |i: usize, default: f64| {
        std::env::args()
            .nth(i)
            .map_or(default, |s| s.parse().expect("a number"))
    };
    let (duration, mu_s, mu_k) = (arg(1, 20.0), arg(2, 0.3), arg(3, 0.25));
    let nominal = Model::prototype();
    let opts = ExciteOptions {
        duration,
        ..ExciteOptions::default()
    };
    let commands = excite(&nominal, &opts).expect("the default excitation");
    let friction = Params {
        friction: Friction {
            mu_static: mu_s,
            mu_kinetic: mu_k,
        },
        ..Params::prototype()
    };
    let run = |rtol: f64, atol: f64| {
        let m = Model::new(friction.clone().with_tolerance(Method::Auto, rtol, atol)).unwrap();
        let mut s = m.initial_state([0.0; 3], Vec3::zeros());
        let mut inputs = Inputs::zeros(m.n_tendons());
        let (mut frames, mut report) = (Vec::new(), StepReport::default());
        let wall = std::time::Instant::now();
        for (k, c) in commands.iter().enumerate() {
            inputs.h.copy_from_slice(&c.h);
            report += m.step(&mut s, opts.dt, &inputs).expect("a step");
            if (k + 1) % 50 == 0 {
                frames.push(m.outputs(&s, &inputs).theta);
            }
        }
        (frames, report, wall.elapsed().as_secs_f64())
    };
    let (reference, _, _) = run(1e-10, 1e-12);
    println!(
        "{duration} s of the default excite, mu {mu_s} / {mu_k}, held over 1 ms, against rtol 1e-10 / atol 1e-12, at 20 Hz"
    );
    println!("| rtol / atol | RMS error (deg) | largest (rad) | steps | evaluations | wall (s) |");
    println!("|---|---|---|---|---|---|");
    for (rtol, atol) in [
        (1e-3, 1e-5),
        (1e-4, 1e-6),
        (1e-4, 1e-8),
        (model::DEFAULT_RTOL, model::DEFAULT_ATOL),
        (1e-5, 1e-7),
        (1e-6, 1e-6),
        (1e-6, 1e-8),
        (1e-8, 1e-10),
    ] {
        let (frames, report, wall) = run(rtol, atol);
        let (mut sq, mut largest) = ([0.0; 3], 0.0f64);
        for (a, b) in frames.iter().zip(&reference) {
            for i in 0..3 {
                sq[i] += (a[i] - b[i]).powi(2);
                largest = largest.max((a[i] - b[i]).abs());
            }
        }
        let rms = sq.map(|x| (x / frames.len() as f64).sqrt().to_degrees());
        println!(
            "| {rtol:e} / {atol:e} | {:.4} / {:.4} / {:.4} | {largest:.2e} | {} | {} | {wall:.2} |",
            rms[0],
            rms[1],
            rms[2],
            report.accepted + report.rejected,
            report.evaluations
        );
    }
}
