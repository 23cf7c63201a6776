//! Cost of ball-socket dry friction (contract section 3 `tau_f`; paper section III.A, which found
//! dry friction "too computationally expensive to be practical"): the paper's Fig. 4 run
//! (theta1 = 20 deg sin(2 pi 0.5 t), open loop, no pretension, 1 ms held commands, 3 s) with and
//! without friction, at the same tolerance (the default rtol = 1e-4, atol = 1e-6).
//!
//! Run: `cargo bench --bench friction`

use criterion::{criterion_group, criterion_main, Criterion};
use tendon_joint::model::Friction;
use tendon_joint::scenario::{commands, replay, Scenario};
use tendon_joint::{Model, Params};

fn fig4(c: &mut Criterion) {
    let sc = Scenario {
        duration: 3.0,
        t_min: 0.0,
        ..Scenario::paper_sine()
    };
    let mut g = c.benchmark_group("fig4 open-loop sine, 3 s");
    g.sample_size(10);
    for (name, mu_s, mu_k) in [
        ("frictionless", 0.0, 0.0),
        ("friction mu_s 0.3 mu_k 0.25", 0.3, 0.25),
        ("friction mu_s 0.6 mu_k 0.3", 0.6, 0.3),
        ("friction mu_s 0.6 mu_k 0.5", 0.6, 0.5),
    ] {
        let model = Model::new(Params {
            friction: Friction {
                mu_static: mu_s,
                mu_kinetic: mu_k,
            },
            ..Params::prototype()
        })
        .unwrap();
        let cmds = commands(&model, &sc).unwrap();
        g.bench_function(name, |b| b.iter(|| replay(&model, &sc, &cmds).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, fig4);
criterion_main!(benches);
