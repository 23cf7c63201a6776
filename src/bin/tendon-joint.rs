//! `tendon-joint`: the command-line tool over the model library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use tendon_joint::kinematics::{
    actuator_positions, arc_lengths, moment_arms, singularity_margin, tendon_jacobian,
};
use tendon_joint::rotation::{quaternion_from_angles, quaternion_wxyz, rotation_from_angles};
use tendon_joint::scenario::{self, Reference, Scenario};
use tendon_joint::statics::{
    closure_margin, force_closure, min_pretension, static_forward_kinematics, FkOptions,
};
use tendon_joint::{Layout, Model, Params, Tolerance, Vec3};

const EXAMPLES: &str = "\
Examples:
  tendon-joint layout                         the built-in prototype layout and its workspace
  tendon-joint --layout my.toml layout --json a layout file, as JSON
  tendon-joint ik --theta 20 0 0 --deg        actuator positions for theta1 = 20 deg
  tendon-joint closure --theta 0.3 0 0.2 --t-min 2 --torque 0 0.01 0
  tendon-joint fk --h 0.001 -0.001 0 0        equilibrium pose for actuator positions (m)
  tendon-joint simulate --csv run.csv --plot run.png
  tendon-joint simulate --scenario step --theta 15 -10 5 --deg --duration 0.5
  tendon-joint bench --json                   the benchmark of the README";

/// Tendon-driven spherical joint: kinematics, statics and dynamics of the paper's 3-DOF joint.
///
/// Units are SI (m, N, rad, s); angles are radians unless --deg is given.
#[derive(Parser)]
#[command(name = "tendon-joint", version, after_help = EXAMPLES)]
struct Cli {
    /// Layout file (.toml or .json: radius, origins, insertions in m). Default: the built-in prototype.
    #[arg(long, global = true, value_name = "FILE")]
    layout: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    json: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the layout and a summary of its force-closure workspace.
    Layout {
        /// Write a force-closure map (PNG, or SVG by extension) of tilt at zero roll.
        #[arg(long, value_name = "FILE")]
        plot: Option<PathBuf>,
        /// Save the layout to a file (.toml or .json).
        #[arg(long, value_name = "FILE")]
        save: Option<PathBuf>,
    },
    /// Inverse kinematics at a pose: arc lengths, actuator positions, moment arms, P (eqs. 1-2, 4).
    Ik(PoseArgs),
    /// Force closure (eq. 8) and the minimum-pretension tensions (eqs. 9-10) at a pose.
    Closure {
        #[command(flatten)]
        pose: PoseArgs,
        /// Minimum tension t_min (N).
        #[arg(long, default_value_t = 1.0, value_name = "N")]
        t_min: f64,
        /// Load torque on the ball that the tensions must balance, in F (N.m).
        #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["X", "Y", "Z"])]
        torque: Option<Vec<f64>>,
    },
    /// Static forward kinematics: the equilibrium pose for actuator positions h (m).
    Fk {
        /// Actuator positions h_1 .. h_N (m).
        #[arg(long, num_args = 1.., required = true, allow_negative_numbers = true, value_name = "H")]
        h: Vec<f64>,
        /// External torque on the ball, in F (N.m).
        #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["X", "Y", "Z"])]
        torque: Option<Vec<f64>>,
    },
    /// Run a scenario (the paper's open-loop sine, or a step) and write CSV and a plot.
    Simulate(SimArgs),
    /// Benchmark: the paper's open-loop sine, timed, with its error against a 1e-12 reference.
    Bench {
        /// Timed repetitions (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
    },
}

#[derive(Args)]
struct PoseArgs {
    /// Angles theta1 theta2 theta3 (rad, or deg with --deg): about y, z and x (roll), fixed axes.
    #[arg(long, num_args = 3, required = true, allow_negative_numbers = true, value_names = ["T1", "T2", "T3"])]
    theta: Vec<f64>,
    /// The angles are in degrees.
    #[arg(long)]
    deg: bool,
}

impl PoseArgs {
    fn theta(&self) -> Result<[f64; 3], String> {
        let mut t = [self.theta[0], self.theta[1], self.theta[2]];
        for (i, v) in t.iter_mut().enumerate() {
            if !v.is_finite() {
                return Err(format!("--theta: theta{} = {} is not finite", i + 1, v));
            }
            if self.deg {
                *v = v.to_radians();
            }
        }
        Ok(t)
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum ScenarioKind {
    /// theta_axis = amplitude sin(2 pi f t), open loop (eqs. 1-2, plus pretension if --t-min > 0).
    Sine,
    /// A step to --theta at t = 0.
    Step,
}

#[derive(Args)]
struct SimArgs {
    /// Which scenario.
    #[arg(long, value_enum, default_value = "sine")]
    scenario: ScenarioKind,
    /// Sine: driven angle (1, 2 or 3).
    #[arg(long, default_value_t = 1)]
    axis: usize,
    /// Sine: amplitude (deg).
    #[arg(long, default_value_t = 20.0, value_name = "DEG")]
    amplitude: f64,
    /// Sine: frequency (Hz).
    #[arg(long, default_value_t = 0.5, value_name = "HZ")]
    frequency: f64,
    /// Step: target theta1 theta2 theta3 (rad, or deg with --deg).
    #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["T1", "T2", "T3"])]
    theta: Option<Vec<f64>>,
    /// --theta is in degrees.
    #[arg(long)]
    deg: bool,
    /// Simulated time (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    duration: f64,
    /// Communication step (s): inputs are held over each.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    dt: f64,
    /// Minimum pretension (N), eqs. 9-10; 0 = the paper's eqs. 1-2 only.
    #[arg(long, default_value_t = 0.0, value_name = "N")]
    t_min: f64,
    /// CSV output file (time, theta, omega, q, t, L, h).
    #[arg(long, value_name = "FILE", default_value = "simulate.csv")]
    csv: PathBuf,
    /// Plot file (.png or .svg).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
}

fn load_layout(path: &Option<PathBuf>) -> Result<Layout, String> {
    match path {
        Some(p) => Layout::load(p).map_err(|e| e.to_string()),
        None => Ok(Layout::prototype()),
    }
}

fn model_for(layout: Layout) -> Result<Model, String> {
    let params = Params {
        layout,
        ..Params::prototype()
    };
    Model::new(params).map_err(|e| e.to_string())
}

fn vec3(v: &Option<Vec<f64>>, what: &str) -> Result<Vec3, String> {
    match v {
        None => Ok(Vec3::zeros()),
        Some(v) => {
            if let Some((i, x)) = v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(format!("{what}: component {} = {x} is not finite", i + 1));
            }
            Ok(Vec3::new(v[0], v[1], v[2]))
        }
    }
}

fn rows(m: &nalgebra::Matrix3xX<f64>) -> Value {
    json!((0..3)
        .map(|r| m.row(r).iter().copied().collect::<Vec<f64>>())
        .collect::<Vec<_>>())
}

/// The force-closure range about one axis: the largest symmetric-free interval around 0 (deg),
/// sampled every 0.25 deg up to 180 deg.
fn axis_range(layout: &Layout, axis: usize) -> (f64, f64) {
    let reach = |sign: f64| {
        let mut last = 0.0;
        let mut k = 1;
        while k as f64 * 0.25 <= 180.0 {
            let a = sign * k as f64 * 0.25;
            let mut th = [0.0; 3];
            th[axis] = a.to_radians();
            if !force_closure(layout, &rotation_from_angles(th)) {
                break;
            }
            last = a;
            k += 1;
        }
        last
    };
    (reach(-1.0), reach(1.0))
}

fn run(cli: Cli) -> Result<(), String> {
    let layout = load_layout(&cli.layout)?;
    match cli.command {
        Command::Layout { plot, save } => {
            let home = nalgebra::Rotation3::identity();
            let names = [
                "theta1 (about y)",
                "theta2 (about z)",
                "theta3 (about x, roll)",
            ];
            let ranges: Vec<(f64, f64)> = (0..3).map(|a| axis_range(&layout, a)).collect();
            let margin = closure_margin(&layout, &home);
            let sing = singularity_margin(&layout, &home);
            if let Some(p) = &save {
                layout.save(p).map_err(|e| e.to_string())?;
            }
            if let Some(p) = &plot {
                tendon_joint::plot::plot_closure_map(p, &layout, 0.0, 90.0)?;
            }
            if cli.json {
                let v: Value =
                    serde_json::from_str(&layout.to_json_string()).map_err(|e| e.to_string())?;
                let mut v = v;
                v["workspace"] = json!({
                    "closure_margin_home": margin,
                    "singularity_margin_home": sing,
                    "force_closure_range_deg": {
                        "theta1": [ranges[0].0, ranges[0].1],
                        "theta2": [ranges[1].0, ranges[1].1],
                        "theta3": [ranges[2].0, ranges[2].1],
                    },
                });
                println!(
                    "{}",
                    serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
                );
            } else {
                println!(
                    "radius r = {} m, N = {} tendons",
                    layout.radius(),
                    layout.len()
                );
                for n in 0..layout.len() {
                    let o = layout.origins()[n];
                    let i = layout.insertions()[n];
                    println!(
                        "  tendon {}: O = ({:+.6}, {:+.6}, {:+.6}) m (F)   I = ({:+.6}, {:+.6}, {:+.6}) m (M)",
                        n + 1, o.x, o.y, o.z, i.x, i.y, i.z
                    );
                }
                println!("force-closure margin at home: {margin:.4} (0 = none; see statics::closure_margin)");
                println!("singularity margin at home:   {sing:.4} (min sin(phi_n))");
                println!("force-closure range, one axis at a time (sampled every 0.25 deg):");
                for (n, r) in names.iter().zip(&ranges) {
                    println!("  {n:24} {:+7.2} .. {:+7.2} deg", r.0, r.1);
                }
                if let Some(p) = &plot {
                    println!("map written to {}", p.display());
                }
            }
        }
        Command::Ik(pose) => {
            let theta = pose.theta()?;
            let rot = rotation_from_angles(theta);
            let out = json!({
                "theta": theta,
                "q": quaternion_wxyz(&quaternion_from_angles(theta)),
                "L": arc_lengths(&layout, &rot),
                "h": actuator_positions(&layout, &rot),
                "moment_arms": rows(&moment_arms(&layout, &rot)),
                "P": rows(&tendon_jacobian(&layout, theta)),
                "singularity_margin": singularity_margin(&layout, &rot),
            });
            print_value(&out, cli.json);
        }
        Command::Closure {
            pose,
            t_min,
            torque,
        } => {
            let theta = pose.theta()?;
            let load = vec3(&torque, "--torque")?;
            if !(t_min.is_finite() && t_min >= 0.0) {
                return Err(format!("--t-min = {t_min} N: must be finite and >= 0"));
            }
            let rot = rotation_from_angles(theta);
            let fc = force_closure(&layout, &rot);
            let tensions = if fc {
                Some(min_pretension(&layout, &rot, t_min, &load).map_err(|e| e.to_string())?)
            } else {
                None
            };
            let out = json!({
                "force_closure": fc,
                "tensions": tensions,
                "closure_margin": closure_margin(&layout, &rot),
            });
            print_value(&out, cli.json);
        }
        Command::Fk { h, torque } => {
            let model = model_for(layout)?;
            if h.len() != model.n_tendons() {
                return Err(format!(
                    "--h: the layout has {} tendons, got {} values",
                    model.n_tendons(),
                    h.len()
                ));
            }
            let tau = vec3(&torque, "--torque")?;
            let out = match static_forward_kinematics(&model, &h, &tau, &FkOptions::default()) {
                Ok(eq) => json!({
                    "theta": eq.theta,
                    "q": quaternion_wxyz(&eq.q),
                    "tensions": eq.tensions,
                    "converged": true,
                    "slack": eq.slack,
                    "residual": eq.residual,
                    "iterations": eq.iterations,
                }),
                Err(
                    e @ (tendon_joint::statics::StaticsError::NotConverged { .. }
                    | tendon_joint::statics::StaticsError::Unstable { .. }),
                ) => json!({
                    "theta": null, "q": null, "tensions": null, "converged": false, "slack": null,
                    "error": e.to_string(),
                }),
                Err(e) => return Err(e.to_string()),
            };
            print_value(&out, cli.json);
        }
        Command::Simulate(args) => {
            let model = model_for(layout)?;
            let reference = match args.scenario {
                ScenarioKind::Sine => {
                    if !(1..=3).contains(&args.axis) {
                        return Err(format!("--axis = {}: must be 1, 2 or 3", args.axis));
                    }
                    Reference::Sine {
                        axis: args.axis - 1,
                        amplitude: args.amplitude.to_radians(),
                        frequency: args.frequency,
                    }
                }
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
                std::fs::File::create(&args.csv)
                    .map_err(|e| format!("{}: {e}", args.csv.display()))?,
            );
            scenario::write_csv(&mut f, &samples)
                .map_err(|e| format!("{}: {e}", args.csv.display()))?;
            if let Some(p) = &args.plot {
                let title = match args.scenario {
                    ScenarioKind::Sine => format!(
                        "open-loop sine on theta{}: {} deg, {} Hz, t_min = {} N",
                        args.axis, args.amplitude, args.frequency, args.t_min
                    ),
                    ScenarioKind::Step => "step response".to_string(),
                };
                tendon_joint::plot::plot_trajectory(p, &samples, &title)?;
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
            print_value(&out, cli.json);
        }
        Command::Bench { repeat } => {
            let model = model_for(layout.clone())?;
            let sc = Scenario::paper_sine();
            let cmds = scenario::commands(&model, &sc).map_err(|e| e.to_string())?;
            let mut walls = Vec::new();
            let mut fast = Vec::new();
            for _ in 0..repeat.max(1) {
                let t0 = Instant::now();
                fast = scenario::replay(&model, &sc, &cmds).map_err(|e| e.to_string())?;
                walls.push(t0.elapsed().as_secs_f64());
            }
            walls.sort_by(f64::total_cmp);
            let wall = walls[walls.len() / 2];
            let reference_model = Model::new(Params {
                tolerance: Tolerance {
                    rtol: 1e-12,
                    atol: 1e-14,
                    ..Default::default()
                },
                ..model.params().clone()
            })
            .map_err(|e| e.to_string())?;
            let reference =
                scenario::replay(&reference_model, &sc, &cmds).map_err(|e| e.to_string())?;
            let max_err = fast
                .iter()
                .zip(&reference)
                .map(|(a, b)| a.angle_to(b))
                .fold(0.0, f64::max);
            let out = json!({
                "scenario": "open-loop sine: theta1 = 20 deg sin(2 pi 0.5 t), 10 s, dt = 1 ms (inputs held), t_min = 5 N",
                "simulated_s": sc.duration,
                "wall_s": wall,
                "realtime_factor": sc.duration / wall,
                "max_angle_error_rad": max_err,
                "rtol": model.params().tolerance.rtol,
                "atol": model.params().tolerance.atol,
            });
            print_value(&out, cli.json);
        }
    }
    Ok(())
}

fn print_value(v: &Value, json: bool) {
    if json {
        println!("{}", serde_json::to_string_pretty(v).expect("JSON"));
    } else if let Value::Object(map) = v {
        for (k, val) in map {
            println!("{k:20} {val}");
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
