//! Friction coefficients a user may enter, against three cases held over 1 ms: 10 s of the
//! default `excite`, the integrators' hard case (2 s; `scenario::HardCase`) and Fig. 4 without
//! pretension (3 s), each at the FMU's default tolerance, at 1e-3 / 1e-5 and at 1e-8 / 1e-10. One
//! line a run: whether every call succeeded (a run is cut off after `LIMIT` s of wall, default 20,
//! checked between calls), its wall time, the most internal steps one call took, and the steps a
//! call on average.
//!
//! `cargo run --release --features calibration --example friction_sweep [-- LIMIT]`
use tendon_joint::calibration::excite::{excite, ExciteOptions};
use tendon_joint::scenario::{self, HardCase, Scenario};
use tendon_joint::{Friction, Inputs, Method, Model, Params, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let limit: f64 = match std::env::args().nth(1) {
        Some(a) => a.parse().map_err(|e| format!("LIMIT {a}: {e}"))?,
        None => 20.0,
    };
    let opts = ExciteOptions {
        duration: 10.0,
        ..ExciteOptions::default()
    };
    let excited: Vec<Vec<f64>> = excite(&Model::prototype(), &opts)?
        .into_iter()
        .map(|c| c.h)
        .collect();
    let pairs = [
        (0.3, 0.3),
        (0.3, 0.0),
        (0.05, 0.05),
        (0.01, 0.005),
        (1.0, 0.9),
        (2.0, 2.0),
        (0.6, 0.1),
        (0.3, 0.25),
        (0.6, 0.5),
        (1e-6, 1e-6),
    ];
    let tolerances = [
        (
            tendon_joint::model::DEFAULT_RTOL,
            tendon_joint::model::DEFAULT_ATOL,
        ),
        (1e-3, 1e-5),
        (1e-8, 1e-10),
    ];
    let (mut runs, mut good) = (0, 0);
    let all = std::time::Instant::now();
    for case in ["excite", "hard", "fig4"] {
        for (mu_s, mu_k) in pairs {
            for (rtol, atol) in tolerances {
                let base = if case == "hard" {
                    HardCase::params()
                } else {
                    Params::prototype()
                };
                let m = Model::new(
                    Params {
                        friction: Friction {
                            mu_static: mu_s,
                            mu_kinetic: mu_k,
                        },
                        ..base
                    }
                    .with_tolerance(Method::Auto, rtol, atol),
                )?;
                let (cmds, theta0) = match case {
                    "excite" => (excited.clone(), [0.0; 3]),
                    "hard" => (HardCase::commands(&m, 2.0)?, HardCase::theta(0.0)),
                    _ => {
                        let sc = Scenario::paper_fig4();
                        (scenario::commands(&m, &sc)?, sc.reference.theta(0.0))
                    }
                };
                let mut s = m.initial_state(theta0, Vec3::zeros());
                let mut inputs = Inputs::zeros(m.n_tendons());
                let wall = std::time::Instant::now();
                let (mut worst, mut total, mut status) = (0u32, 0u64, "ok".to_string());
                for (k, h) in cmds.iter().enumerate() {
                    inputs.h.copy_from_slice(h);
                    match m.step(&mut s, 1e-3, &inputs) {
                        Ok(r) => {
                            worst = worst.max(r.accepted + r.rejected);
                            total += u64::from(r.accepted + r.rejected);
                        }
                        Err(e) => {
                            status = format!("FAILED at call {k}: {e}");
                            break;
                        }
                    }
                    if wall.elapsed().as_secs_f64() > limit {
                        status = format!("CUT OFF after {limit} s of wall, at call {k}");
                        break;
                    }
                }
                runs += 1;
                good += usize::from(status == "ok");
                println!(
                    "{case:6} mu {mu_s} / {mu_k}, rtol {rtol:e}: {status}; {:.3} s, at most {worst} steps a call, {:.1} on average",
                    wall.elapsed().as_secs_f64(),
                    total as f64 / cmds.len() as f64
                );
            }
        }
    }
    println!(
        "{good} of {runs} runs ended, in {:.1} s of wall",
        all.elapsed().as_secs_f64()
    );
    Ok(())
}
