//! Cost of ball-socket dry friction (contract section 3 `tau_f`; paper section III.A, which found
//! dry friction "too computationally expensive to be practical"): the paper's Fig. 4 run
//! (theta1 = 20 deg sin(2 pi 0.5 t), open loop, no pretension, 1 ms held commands, 3 s) with and
//! without friction, at the same tolerance (the default rtol = 1e-5, atol = 1e-6).
//!
//! "At equal accuracy": each case's largest rotation error against its own reference run
//! (rtol 1e-9, atol 1e-10) is measured first. The group "default tolerance" times every case at
//! rtol 1e-5; the group "equal accuracy" times each friction case at the loosest tolerance of a
//! fixed ladder (rtol 1e-6, 2e-6, 3e-6, 5e-6, 1e-5 (the default), 2e-5, 3e-5, 5e-5, 1e-4,
//! atol = rtol / 10 as in the default) up to which every rung's error is no larger than the
//! frictionless run's at the default tolerance (the bench climbs the ladder from its tightest
//! rung, prints every rung it tries and stops at the first less accurate one).
//!
//! Run: `cargo bench --bench friction`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::UnitQuaternion;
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

/// The largest rotation error (rad) of a run against its rtol 1e-9 reference.
fn error(
    mu_s: f64,
    mu_k: f64,
    tol: (f64, f64),
    sc: &Scenario,
    reference: &[UnitQuaternion<f64>],
) -> f64 {
    let m = model(mu_s, mu_k, tolerance(tol));
    let cmds = commands(&m, sc).unwrap();
    replay(&m, sc, &cmds)
        .unwrap()
        .iter()
        .zip(reference)
        .map(|(a, b)| a.angle_to(b))
        .fold(0.0, f64::max)
}

fn tolerance((rtol, atol): (f64, f64)) -> Tolerance {
    Tolerance {
        rtol,
        atol,
        ..Default::default()
    }
}

/// The tolerance ladder, (rtol, atol), from below the default (the frictionless run, whose steps
/// end at every slack/taut crossing, is more accurate at the default than a run with friction)
/// to above it.
const LADDER: [(f64, f64); 9] = [
    (1e-6, 1e-7),
    (2e-6, 2e-7),
    (3e-6, 3e-7),
    (5e-6, 5e-7),
    (1e-5, 1e-6),
    (2e-5, 2e-6),
    (3e-5, 3e-6),
    (5e-5, 5e-6),
    (1e-4, 1e-5),
];

/// The default tolerance's rung, where the frictionless run is timed and measured.
const DEFAULT_RUNG: usize = 4;

fn fig4(c: &mut Criterion) {
    let sc = Scenario::paper_fig4();
    assert_eq!(tolerance(LADDER[DEFAULT_RUNG]), Tolerance::default());
    println!("max rotation error vs rtol 1e-9 over 3000 steps, evaluations:");
    let mut chosen = Vec::new();
    let mut target = 0.0;
    for (name, mu_s, mu_k) in CASES {
        let tight = model(mu_s, mu_k, tolerance((1e-9, 1e-10)));
        let reference = replay(&tight, &sc, &commands(&tight, &sc).unwrap()).unwrap();
        let mut pick = None;
        let rungs = if mu_s == 0.0 {
            &LADDER[DEFAULT_RUNG..=DEFAULT_RUNG]
        } else {
            &LADDER[..]
        };
        for &rung in rungs {
            let rtol = rung.0;
            let err = error(mu_s, mu_k, rung, &sc, &reference);
            let m = model(mu_s, mu_k, tolerance(rung));
            let ev = evaluations(&m, &sc, &commands(&m, &sc).unwrap());
            println!("  {name:30} rtol {rtol:.0e}: error {err:.2e} rad, {ev} evaluations");
            if mu_s == 0.0 {
                target = err;
                break;
            }
            if err > target {
                // the first rung less accurate than the frictionless run ends the climb
                break;
            }
            pick = Some(rung);
        }
        chosen.push(pick);
    }
    let mut g = c.benchmark_group("fig4 open-loop sine, 3 s, default tolerance");
    g.sample_size(10);
    for (name, mu_s, mu_k) in CASES {
        let m = model(mu_s, mu_k, Tolerance::default());
        let cmds = commands(&m, &sc).unwrap();
        g.bench_function(name, |b| b.iter(|| replay(&m, &sc, &cmds).unwrap()));
    }
    g.finish();
    let mut g = c.benchmark_group("fig4 open-loop sine, 3 s, equal accuracy");
    g.sample_size(10);
    for ((name, mu_s, mu_k), pick) in CASES.iter().zip(&chosen).skip(1) {
        let Some((rtol, atol)) = pick else {
            println!("{name}: no rung of the ladder is as accurate as the frictionless run");
            continue;
        };
        let m = model(*mu_s, *mu_k, tolerance((*rtol, *atol)));
        let cmds = commands(&m, &sc).unwrap();
        let label = format!("{name} at rtol {rtol:.0e}");
        g.bench_function(label, |b| b.iter(|| replay(&m, &sc, &cmds).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, fig4);
criterion_main!(benches);
