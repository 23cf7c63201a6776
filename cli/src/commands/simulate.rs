//! The dynamics subcommands: `simulate` (a scenario to CSV and a plot) and `bench` (the README's
//! benchmark).

use crate::args::{model_for, PoseArgs, ScenarioKind, SimArgs};
use crate::output::{print_value, CliResult};
use serde_json::json;
use std::time::Instant;
use tendon_joint::scenario::{self, Reference, Scenario};
use tendon_joint::{Layout, Method, Model, Params, Tolerance};
use tendon_joint_cli::plot;

/// `simulate`: a scenario run from rest, written as CSV (and a plot).
pub fn simulate(layout: Layout, args: &SimArgs, json: bool) -> CliResult {
    let model = model_for(layout)?;
    let reference = match args.scenario {
        ScenarioKind::Sine => args.sine.reference()?,
        ScenarioKind::Step => {
            let t = args
                .theta
                .clone()
                .ok_or("--scenario step needs --theta T1 T2 T3")?;
            let pose = PoseArgs {
                theta: t,
                deg: args.deg,
            };
            Reference::Step {
                theta: pose.theta()?,
            }
        }
    };
    let sc = Scenario {
        reference,
        duration: args.duration,
        dt: args.dt,
        t_min: args.t_min,
    };
    let samples = scenario::run(&model, &sc, |_| {}).map_err(|e| e.to_string())?;
    let mut f = std::io::BufWriter::new(
        std::fs::File::create(&args.csv).map_err(|e| format!("{}: {e}", args.csv.display()))?,
    );
    scenario::write_csv(&mut f, &samples).map_err(|e| format!("{}: {e}", args.csv.display()))?;
    if let Some(p) = &args.plot {
        let title = match args.scenario {
            ScenarioKind::Sine => format!(
                "open-loop sine on theta{}: {} deg, {} Hz, t_min = {} N",
                args.sine.axis, args.sine.amplitude, args.sine.frequency, args.t_min
            ),
            ScenarioKind::Step => "step response".to_string(),
        };
        plot::plot_trajectory(p, &samples, &title)?;
    }
    let max_err = samples
        .iter()
        .map(|s| {
            (0..3)
                .map(|i| (s.theta[i] - s.theta_ref[i]).abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    let last = samples.last().expect("at least one sample");
    let out = json!({
        "samples": samples.len(),
        "csv": args.csv.display().to_string(),
        "plot": args.plot.as_ref().map(|p| p.display().to_string()),
        "max_tracking_error_rad": max_err,
        "final_theta": last.theta,
    });
    print_value(&out, json);
    Ok(())
}

/// `bench`: the paper's sine, smooth and held over 1 ms steps, timed and against a tight reference.
pub fn bench(layout: Layout, repeat: usize, rtol: f64, atol: f64, json: bool) -> CliResult {
    let model = Model::new(Params {
        tolerance: Tolerance {
            rtol,
            atol,
            ..Default::default()
        },
        ..model_for(layout)?.params().clone()
    })
    .map_err(|e| e.to_string())?;
    let reference_model = Model::new(Params {
        tolerance: Tolerance {
            rtol: 1e-12,
            atol: 1e-14,
            method: Method::Dopri5,
            ..Default::default()
        },
        ..model.params().clone()
    })
    .map_err(|e| e.to_string())?;
    let sc = Scenario::paper_sine();
    let median = |walls: &mut Vec<f64>| {
        walls.sort_by(f64::total_cmp);
        walls[walls.len() / 2]
    };
    let max_angle = |a: &[nalgebra::UnitQuaternion<f64>], b: &[nalgebra::UnitQuaternion<f64>]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| x.angle_to(y))
            .fold(0.0, f64::max)
    };
    // The benchmark: the command as a smooth signal (the integrator picks its own steps),
    // sampled every 10 ms.
    let smooth = scenario::smooth_command(&model, &sc).map_err(|e| e.to_string())?;
    let mut walls = Vec::new();
    let mut fast = Vec::new();
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        fast = scenario::replay_smooth(&model, &sc, &smooth, 0.01).map_err(|e| e.to_string())?;
        walls.push(t0.elapsed().as_secs_f64());
    }
    let wall = median(&mut walls);
    let reference =
        scenario::replay_smooth(&reference_model, &sc, &smooth, 0.01).map_err(|e| e.to_string())?;
    let err = max_angle(&fast, &reference);
    // The co-simulation case: the command held over 1 ms steps (what an FMU importer does).
    let cmds = scenario::commands(&model, &sc).map_err(|e| e.to_string())?;
    let mut walls = Vec::new();
    let mut held = Vec::new();
    for _ in 0..repeat.max(1) {
        let t0 = Instant::now();
        held = scenario::replay(&model, &sc, &cmds).map_err(|e| e.to_string())?;
        walls.push(t0.elapsed().as_secs_f64());
    }
    let held_wall = median(&mut walls);
    let held_ref = scenario::replay(&reference_model, &sc, &cmds).map_err(|e| e.to_string())?;
    let out = json!({
        "scenario": "paper open-loop sine: theta1 = 20 deg sin(2 pi 0.5 t), 10 s, t_min = 5 N, smooth command, sampled every 10 ms",
        "simulated_s": sc.duration,
        "wall_s": wall,
        "realtime_factor": sc.duration / wall,
        "max_angle_error_rad": err,
        "rtol": rtol,
        "atol": atol,
        "held_1ms": {
            "scenario": "the same command held over 1 ms steps (Model::step, as an FMU doStep)",
            "wall_s": held_wall,
            "realtime_factor": sc.duration / held_wall,
            "max_angle_error_rad": max_angle(&held, &held_ref),
        },
    });
    print_value(&out, json);
    Ok(())
}
