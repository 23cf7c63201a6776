//! The dynamics subcommands: `simulate` (a scenario to CSV and a plot) and `bench` (the README's
//! benchmark).

use crate::args::{model_for, PoseArgs, ScenarioKind, SimArgs};
use crate::output::{print_value, CliResult};
use serde_json::json;
use std::time::Instant;
use tendon_joint::scenario::{self, Reference, Scenario};
use tendon_joint::{Method, Model, Params};
use tendon_joint_cli::plot;

/// `simulate`: a scenario run from rest, written as CSV (and a plot).
pub fn simulate(params: Params, args: &SimArgs, json: bool) -> CliResult {
    let model = model_for(params)?;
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

/// The orientation after each call of a run, or why it stopped.
type Orientations = Result<Vec<nalgebra::UnitQuaternion<f64>>, String>;

/// What `bench` runs.
pub struct BenchOptions {
    /// Timed repetitions (the median is reported).
    pub repeat: usize,
    /// The integrator's tolerances and method.
    pub rtol: f64,
    pub atol: f64,
    pub method: Method,
    /// Only "smooth" or "held" (None: both).
    pub only: Option<String>,
    /// Run the 1e-12 references and report the errors against them.
    pub reference: bool,
}

/// `bench`: the paper's sine, smooth and held over 1 ms steps, timed and against a tight reference.
pub fn bench(params: Params, o: BenchOptions, json: bool) -> CliResult {
    let model =
        Model::new(params.with_tolerance(o.method, o.rtol, o.atol)).map_err(|e| e.to_string())?;
    let reference_model = Model::new(model.params().clone().with_tolerance(
        Method::Dopri5,
        1e-12,
        1e-14,
    ))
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
    // each case: (median wall, error against the reference or None), or None when not run
    let runs = |case: &str,
                run: &dyn Fn(&Model) -> Orientations|
     -> Result<Option<(f64, Option<f64>)>, String> {
        if o.only.as_deref().is_some_and(|c| c != case) {
            return Ok(None);
        }
        let mut walls = Vec::new();
        let mut got = Vec::new();
        for _ in 0..o.repeat.max(1) {
            let t0 = Instant::now();
            got = run(&model)?;
            walls.push(t0.elapsed().as_secs_f64());
        }
        let err = if o.reference {
            Some(max_angle(&got, &run(&reference_model)?))
        } else {
            None
        };
        Ok(Some((median(&mut walls), err)))
    };
    // The benchmark: the command as a smooth signal (the integrator picks its own steps),
    // sampled every 10 ms.
    let smooth = scenario::smooth_command(&model, &sc).map_err(|e| e.to_string())?;
    let smooth_run = runs("smooth", &|m| {
        scenario::replay_smooth(m, &sc, &smooth, 0.01).map_err(|e| e.to_string())
    })?;
    // The co-simulation case: the command held over 1 ms steps (what an FMU importer does).
    let cmds = scenario::commands(&model, &sc).map_err(|e| e.to_string())?;
    let held_run = runs("held", &|m| {
        scenario::replay(m, &sc, &cmds).map_err(|e| e.to_string())
    })?;
    let method = format!("{:?}", o.method).to_lowercase();
    let out = json!({
        "scenario": "paper open-loop sine: theta1 = 20 deg sin(2 pi 0.5 t), 10 s, t_min = 5 N, smooth command, sampled every 10 ms",
        "simulated_s": sc.duration,
        "wall_s": smooth_run.map(|r| r.0),
        "realtime_factor": smooth_run.map(|r| sc.duration / r.0),
        "max_angle_error_rad": smooth_run.and_then(|r| r.1),
        "rtol": o.rtol,
        "atol": o.atol,
        "method": method,
        "held_1ms": {
            "scenario": "the same command held over 1 ms steps (Model::step, as an FMU doStep)",
            "wall_s": held_run.map(|r| r.0),
            "realtime_factor": held_run.map(|r| sc.duration / r.0),
            "max_angle_error_rad": held_run.and_then(|r| r.1),
        },
    });
    print_value(&out, json);
    Ok(())
}
