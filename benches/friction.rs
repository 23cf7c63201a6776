//! Cost of ball-socket dry friction (contract section 3 `tau_f`; paper section III.A, which found
//! dry friction "too computationally expensive to be practical"): the paper's Fig. 4 run
//! (theta1 = 20 deg sin(2 pi 0.5 t), open loop, no pretension, 1 ms held commands, 3 s) with and
//! without friction, at the same tolerance (the default rtol = 1e-4, atol = 1e-6).
//!
//! "At equal accuracy": before timing, each case's largest rotation error against its own
//! reference run (rtol 1e-9, atol 1e-11) is printed with the right-hand-side evaluations, so the
//! timings can be compared where the errors are comparable.
//!
//! Run: `cargo bench --bench friction`

use criterion::{criterion_group, criterion_main, Criterion};
use tendon_joint::model::Friction;
use tendon_joint::scenario::{commands, replay, Scenario};
use tendon_joint::{Inputs, Model, Params, Tolerance};

const CASES: [(&str, f64, f64); 4] = [
    ("frictionless", 0.0, 0.0),
    ("friction mu_s 0.3 mu_k 0.25", 0.3, 0.25),
    ("friction mu_s 0.6 mu_k 0.3", 0.6, 0.3),
    ("friction mu_s 0.6 mu_k 0.5", 0.6, 0.5),
];

fn model(mu_s: f64, mu_k: f64, tolerance: Tolerance) -> Model {
    Model::new(Params {
        friction: Friction {
            mu_static: mu_s,
            mu_kinetic: mu_k,
        },
        tolerance,
        ..Params::prototype()
    })
    .unwrap()
}

/// Right-hand-side evaluations of one run.
fn evaluations(m: &Model, sc: &Scenario, cmds: &[Vec<f64>]) -> u64 {
    let mut s = m.initial_state(sc.reference.theta(0.0), nalgebra::Vector3::zeros());
    let mut inputs = Inputs::zeros(m.n_tendons());
    let mut n = 0;
    for h in cmds {
        inputs.h.copy_from_slice(h);
        n += u64::from(m.step(&mut s, sc.dt, &inputs).unwrap().evaluations);
    }
    n
}

fn fig4(c: &mut Criterion) {
    let sc = Scenario {
        duration: 3.0,
        t_min: 0.0,
        ..Scenario::paper_sine()
    };
    let tight = Tolerance {
        rtol: 1e-9,
        atol: 1e-11,
        ..Default::default()
    };
    println!(
        "accuracy at the default tolerance (max rotation error vs rtol 1e-9, over 3000 steps):"
    );
    for (name, mu_s, mu_k) in CASES {
        let m = model(mu_s, mu_k, Tolerance::default());
        let cmds = commands(&m, &sc).unwrap();
        let run = replay(&m, &sc, &cmds).unwrap();
        let reference = replay(&model(mu_s, mu_k, tight), &sc, &cmds).unwrap();
        let err = run
            .iter()
            .zip(&reference)
            .map(|(a, b)| a.angle_to(b))
            .fold(0.0, f64::max);
        println!(
            "  {name:30} error {err:.2e} rad, {} evaluations",
            evaluations(&m, &sc, &cmds)
        );
    }
    let mut g = c.benchmark_group("fig4 open-loop sine, 3 s");
    g.sample_size(10);
    for (name, mu_s, mu_k) in CASES {
        let m = model(mu_s, mu_k, Tolerance::default());
        let cmds = commands(&m, &sc).unwrap();
        g.bench_function(name, |b| b.iter(|| replay(&m, &sc, &cmds).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, fig4);
criterion_main!(benches);
