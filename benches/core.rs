//! Criterion benchmarks of the hot paths: one right-hand-side evaluation (eq. 7), one 1 ms step
//! with held inputs, and the force-closure test (eq. 8).
//!
//! Run: `cargo bench --bench core`

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Rotation3;
use tendon_joint::scenario::open_loop_command;
use tendon_joint::statics::{force_closure, force_closure_lanes, LANES};
use tendon_joint::{Inputs, Layout, Model, Vec3};

fn rhs(c: &mut Criterion) {
    let model = Model::prototype();
    let theta = [0.2, -0.1, 0.05];
    let inputs = Inputs {
        h: open_loop_command(&model, theta, 5.0).unwrap(),
        tau_ext: Vec3::zeros(),
    };
    let s = model.initial_state(theta, Vec3::new(0.1, -0.2, 0.3));
    let y = [s.q.w, s.q.i, s.q.j, s.q.k, 0.1, -0.2, 0.3];
    c.bench_function("rhs: one evaluation of eq. 7 (with input checks)", |b| {
        b.iter(|| {
            model
                .derivatives(black_box(&y), black_box(&inputs))
                .unwrap()
        })
    });
}

fn step(c: &mut Criterion) {
    let model = Model::prototype();
    let mut state = model.initial_state([0.0; 3], Vec3::zeros());
    let mut inputs = Inputs::zeros(4);
    // a running state on the paper's sine, so the integrator's step hint is representative
    let mut t = 0.0;
    for _ in 0..500 {
        t += 1e-3;
        let th = [
            20f64.to_radians() * (std::f64::consts::PI * t).sin(),
            0.0,
            0.0,
        ];
        inputs.h = open_loop_command(&model, th, 5.0).unwrap();
        model.step(&mut state, 1e-3, &inputs).unwrap();
    }
    c.bench_function(
        "step: one 1 ms step, inputs held (default tolerance)",
        |b| {
            b.iter(|| {
                let mut s = state;
                model.step(&mut s, 1e-3, black_box(&inputs)).unwrap();
                s
            })
        },
    );
}

fn closure(c: &mut Criterion) {
    let layout = Layout::prototype();
    // 4096 poses spread over +/-60 deg of tilt and +/-40 deg of roll
    let poses: Vec<Rotation3<f64>> = (0..4096)
        .map(|k| {
            let f = |m: u32| ((k * m % 4096) as f64 / 4096.0 - 0.5) * 2.0;
            tendon_joint::geometry::rotation::rotation_from_angles([
                1.05 * f(7),
                1.05 * f(13),
                0.7 * f(29),
            ])
        })
        .collect();
    let mut g = c.benchmark_group("force closure (eq. 8)");
    g.throughput(Throughput::Elements(poses.len() as u64));
    g.bench_function("4096 poses, one core", |b| {
        b.iter(|| {
            poses
                .iter()
                .filter(|r| force_closure(&layout, black_box(r)))
                .count()
        })
    });
    // the same poses, LANES at a time, as the Python package calls it
    let lanes: Vec<[[f64; LANES]; 9]> = poses
        .chunks_exact(LANES)
        .map(|block| {
            let mut r = [[0.0; LANES]; 9];
            for (l, rot) in block.iter().enumerate() {
                for k in 0..9 {
                    r[k][l] = rot[(k / 3, k % 3)];
                }
            }
            r
        })
        .collect();
    g.bench_function("4096 poses, one core, 8 at a time", |b| {
        b.iter(|| {
            lanes
                .iter()
                .map(|r| {
                    force_closure_lanes(&layout, black_box(r))
                        .iter()
                        .filter(|&&c| c)
                        .count()
                })
                .sum::<usize>()
        })
    });
    g.finish();
}

criterion_group!(benches, rhs, step, closure);
criterion_main!(benches);
