//! Integrator benchmark: the paper's open-loop sine (README benchmark) under a smooth (C1 Hermite)
//! command through `Model::advance` (10 ms calls) and with the command held over 1 ms calls of
//! `Model::step` (the FMU's case), for each method and tolerance, against DOPRI5 at rtol 1e-12.
//!
//! `cargo run --release --example integrator_study`
use nalgebra::UnitQuaternion;
use tendon_joint::model::{DEFAULT_ATOL, DEFAULT_RTOL};
use tendon_joint::scenario::*;
use tendon_joint::Method;
use tendon_joint::*;

struct Run {
    q: Vec<UnitQuaternion<f64>>,
    report: StepReport,
    wall: f64,
}

fn model(method: Method, rtol: f64, atol: f64) -> Model {
    model_with(Params::prototype(), method, rtol, atol)
}

fn model_with(params: Params, method: Method, rtol: f64, atol: f64) -> Model {
    Model::new(params.with_tolerance(method, rtol, atol)).unwrap()
}

fn smooth(m: &Model, sc: &Scenario, cmd: &HermiteInput) -> Run {
    let t0 = std::time::Instant::now();
    let mut state = m.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let n = (sc.duration / 0.01).round() as usize;
    let mut q = Vec::with_capacity(n);
    let mut report = StepReport::default();
    for _ in 0..n {
        report += m.advance(&mut state, 0.01, cmd).unwrap();
        q.push(state.q);
    }
    Run {
        q,
        report,
        wall: t0.elapsed().as_secs_f64(),
    }
}

fn held(m: &Model, sc: &Scenario, cmds: &[Vec<f64>]) -> Run {
    let t0 = std::time::Instant::now();
    let mut state = m.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(m.n_tendons());
    let mut q = Vec::with_capacity(cmds.len());
    let mut report = StepReport::default();
    for h in cmds {
        inputs.h.copy_from_slice(h);
        report += m.step(&mut state, sc.dt, &inputs).unwrap();
        q.push(state.q);
    }
    Run {
        q,
        report,
        wall: t0.elapsed().as_secs_f64(),
    }
}

fn best(f: impl Fn() -> Run) -> Run {
    let mut r = f();
    for _ in 0..2 {
        let s = f();
        if s.wall < r.wall {
            r = s;
        }
    }
    r
}

fn err(a: &[UnitQuaternion<f64>], b: &[UnitQuaternion<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.angle_to(y))
        .fold(0.0, f64::max)
}

/// The methods to compare: all, or those named in `STUDY_METHODS` (comma-separated, as in
/// `Debug`: `Auto,Exponential`).
fn methods() -> Vec<Method> {
    let all = [
        Method::Auto,
        Method::Exponential,
        Method::Rodas4,
        Method::Dopri5,
    ];
    match std::env::var("STUDY_METHODS") {
        Ok(names) => all
            .into_iter()
            .filter(|m| names.split(',').any(|n| n.trim() == format!("{m:?}")))
            .collect(),
        Err(_) => all.to_vec(),
    }
}

fn main() {
    let sc = Scenario::paper_sine();
    let refm = model(Method::Dopri5, 1e-12, 1e-14);
    let cmd = smooth_command(&refm, &sc).unwrap();
    let cmds = commands(&refm, &sc).unwrap();
    let rs = smooth(&refm, &sc, &cmd);
    let rh = held(&refm, &sc, &cmds);
    println!(
        "reference (DOPRI5 rtol 1e-12): smooth {:.2} s, held {:.2} s",
        rs.wall, rh.wall
    );
    println!("| case | method | rtol / atol | wall (s) | realtime x | max error (rad) | accepted | rejected | evaluations |");
    println!("|---|---|---|---|---|---|---|---|---|");
    // atol = rtol / 100, and the default tolerance (rtol 1e-5, atol 1e-6)
    let tols = [
        (1e-7, 1e-9),
        (1e-5, 1e-7),
        (DEFAULT_RTOL, DEFAULT_ATOL),
        (1e-4, 1e-6),
        (1e-3, 1e-5),
        (3e-3, 3e-5),
        (1e-2, 1e-4),
        (1e-1, 1e-3),
    ];
    // the hard case (heavier link, full inertia, slack and taut again), held over 1 ms
    let hard = model_with(HardCase::params(), Method::Dopri5, 1e-12, 1e-14);
    let hard_cmds = HardCase::commands(&hard, 2.0).unwrap();
    let hard_run = |m: &Model| {
        let t0 = std::time::Instant::now();
        let q = HardCase::replay(m, &hard_cmds).unwrap();
        Run {
            q,
            report: StepReport::default(),
            wall: t0.elapsed().as_secs_f64(),
        }
    };
    let rhard = hard_run(&hard);
    if std::env::var("STUDY_CASES").is_ok_and(|c| c.contains("hard")) {
        for method in methods() {
            for (rtol, atol) in tols {
                let m = model_with(HardCase::params(), method, rtol, atol);
                let r = best(|| hard_run(&m));
                println!(
                    "| hard, held 1 ms | {method:?} | {rtol:e} / {atol:e} | {:.4} | {:.0} | {:.2e} | | | |",
                    r.wall,
                    2.0 / r.wall,
                    err(&r.q, &rhard.q),
                );
            }
        }
    }
    for (case, reference) in [("smooth", &rs), ("held 1 ms", &rh)] {
        for method in methods() {
            for (rtol, atol) in tols {
                let m = model(method, rtol, atol);
                let r = if case == "smooth" {
                    best(|| smooth(&m, &sc, &cmd))
                } else {
                    best(|| held(&m, &sc, &cmds))
                };
                println!(
                    "| {case} | {method:?} | {rtol:e} / {atol:e} | {:.4} | {:.0} | {:.2e} | {} | {} | {} |",
                    r.wall,
                    sc.duration / r.wall,
                    err(&r.q, &reference.q),
                    r.report.accepted,
                    r.report.rejected,
                    r.report.evaluations
                );
            }
        }
    }
}
