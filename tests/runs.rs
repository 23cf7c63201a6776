//! The scenario runs the bindings drive: a run from given inputs reproduces the scenario it was
//! taken from, the smooth run matches the benchmark's replay, callers can stop runs and analyses,
//! and the layout-error Monte Carlo is a pure function of its seeds.

use std::ops::ControlFlow;
use tendon_joint::analysis::optimize::{optimize, OptimizeOptions};
use tendon_joint::analysis::sensitivity::{perturbed, MonteCarlo, SensitivityOptions};
use tendon_joint::analysis::workspace::WorkspaceGrid;
use tendon_joint::analysis::{AnalysisError, Stoppable};
use tendon_joint::scenario::{
    self, run_inputs, run_smooth_until, run_until, Reference, Scenario, ScenarioError,
};
use tendon_joint::{Inputs, Layout, Model, Vec3};

fn short_sine() -> Scenario {
    Scenario {
        duration: 0.6,
        ..Scenario::paper_sine()
    }
}

#[test]
fn a_run_from_a_scenarios_own_inputs_is_the_same_run() {
    let model = Model::prototype();
    let sc = short_sine();
    let a = scenario::run(&model, &sc, |_| {}).unwrap();
    let inputs: Vec<Inputs> = a
        .iter()
        .map(|s| Inputs {
            h: s.h.clone(),
            tau_ext: Vec3::zeros(),
        })
        .collect();
    let start = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let b = run_inputs(&model, start, sc.dt, &inputs, |_| ControlFlow::Continue(())).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!((x.t, x.q, &x.tensions, &x.h), (y.t, y.q, &y.tensions, &y.h));
        assert!(y.theta_ref.iter().all(|v| v.is_nan()), "no reference");
    }
    // a torque changes the run: the inputs are really used
    let pushed: Vec<Inputs> = inputs
        .iter()
        .map(|i| Inputs {
            tau_ext: Vec3::new(0.0, 0.01, 0.0),
            ..i.clone()
        })
        .collect();
    let c = run_inputs(&model, start, sc.dt, &pushed, |_| ControlFlow::Continue(())).unwrap();
    assert_ne!(c.last().unwrap().q, b.last().unwrap().q);
}

#[test]
fn bad_inputs_are_refused_by_name_and_runs_stop_when_asked() {
    let model = Model::prototype();
    let start = model.initial_state([0.0; 3], Vec3::zeros());
    let mut inputs = vec![Inputs::zeros(4); 5];
    inputs[4].h[2] = f64::NAN;
    let e = run_inputs(&model, start, 1e-3, &inputs, |_| ControlFlow::Continue(())).unwrap_err();
    assert!(e.to_string().contains("h3 = NaN"), "{e}");
    let e = run_inputs(&model, start, 1e-3, &inputs[..1], |_| {
        ControlFlow::Continue(())
    });
    assert!(matches!(e, Err(ScenarioError::Bad(_))));
    let e = run_until(
        &model,
        &Scenario {
            duration: 1e9,
            ..Scenario::paper_sine()
        },
        |_| ControlFlow::Continue(()),
    );
    assert!(matches!(e, Err(ScenarioError::Bad(_))), "{e:?}");
    let mut calls = 0;
    let e = run_until(&model, &short_sine(), |_| {
        calls += 1;
        if calls == 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    // reported at steps 0 and 256: stopped after step 257
    match e {
        Err(ScenarioError::Cancelled { time }) => assert!((time - 0.257).abs() < 1e-12, "{time}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_smooth_run_is_the_benchmarks_replay_with_outputs() {
    let model = Model::prototype();
    let sc = short_sine();
    let samples = run_smooth_until(&model, &sc, 0.01, |_| ControlFlow::Continue(())).unwrap();
    let command = scenario::smooth_command(&model, &sc).unwrap();
    let q = scenario::replay_smooth(&model, &sc, &command, 0.01).unwrap();
    assert_eq!(samples.len(), q.len() + 1);
    for (s, q) in samples[1..].iter().zip(&q) {
        let w = tendon_joint::geometry::rotation::quaternion_wxyz(q);
        assert_eq!(s.q, w);
    }
    assert_eq!(samples[0].theta_ref, sc.reference.theta(0.0));
    let step = Scenario {
        reference: Reference::Step {
            theta: [0.1, 0.0, 0.0],
        },
        ..sc
    };
    assert!(run_smooth_until(&model, &step, 0.0, |_| ControlFlow::Continue(())).is_err());
}

#[test]
fn analyses_stop_when_their_progress_callback_asks() {
    let layout = Layout::prototype();
    let stop = Stoppable(|_| ControlFlow::Break(()));
    let e = WorkspaceGrid::sample(&layout, 31, std::f64::consts::PI, None, &stop).unwrap_err();
    assert_eq!(e, AnalysisError::Cancelled);
    let go = Stoppable(|_| ControlFlow::Continue(()));
    assert!(WorkspaceGrid::sample(&layout, 31, std::f64::consts::PI, None, &go).is_ok());
    let generations = std::sync::atomic::AtomicU64::new(0);
    let after_two = Stoppable(|k| {
        let done = generations.fetch_add(k, std::sync::atomic::Ordering::SeqCst) + k;
        if done >= 2 {
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    });
    let opts = OptimizeOptions {
        generations: 50,
        population: 2,
        grid: 9,
        ..Default::default()
    };
    assert_eq!(
        optimize(&layout, &opts, &after_two).unwrap_err(),
        AnalysisError::Cancelled
    );
    assert_eq!(generations.into_inner(), 2);
}

#[test]
fn the_layout_monte_carlo_is_a_pure_function_of_its_seeds() {
    let layout = Layout::prototype();
    let r = layout.radius();
    let p = perturbed(&layout, 1e-3, 7).unwrap();
    for (a, b) in layout
        .origins()
        .iter()
        .chain(layout.insertions())
        .zip(p.origins().iter().chain(p.insertions()))
    {
        // moved by 1 mm along the tangent, then back onto the sphere: chord r sin(atan(e / r))
        let chord = (a - b).norm();
        let expect = 2.0 * r * (0.5 * (1e-3 / r).atan()).sin();
        assert!((chord - expect).abs() < 1e-12, "{chord} vs {expect}");
    }
    assert_ne!(perturbed(&layout, 1e-3, 8).unwrap(), p);
    let opts = SensitivityOptions {
        scenario: short_sine(),
        ..Default::default()
    };
    let model = Model::prototype();
    let mc = MonteCarlo::new(&model, &opts).unwrap();
    let a = mc.sample(7).unwrap();
    assert_eq!(mc.sample(7).unwrap(), a);
    assert!(a.max_error_rad > 1e-4 && a.max_error_rad < 0.5, "{a:?}");
    assert!(a.rms_error_rad <= a.max_error_rad);
    let zero = MonteCarlo::new(&model, &SensitivityOptions { error: 0.0, ..opts }).unwrap();
    assert_eq!(zero.sample(7).unwrap().max_error_rad, 0.0);
}
