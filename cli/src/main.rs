//! `tendon-joint`: the command-line tool over the model library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::geometry::kinematics::{
    actuator_positions, arc_lengths, moment_arms, singularity_margin, tendon_jacobian,
};
use tendon_joint::geometry::rotation::{
    quaternion_from_angles, quaternion_wxyz, rotation_from_angles,
};
use tendon_joint::scenario::{self, Reference, Scenario};
use tendon_joint::statics::{
    closure_margin, force_closure, min_pretension, require_closure_at_home,
};
use tendon_joint::{Layout, Method, Model, Params, Tolerance, Vec3};
use tendon_joint_cli::{plot, progress};

/// `rig`, `twin` and `bench-zenoh`: the rig bridge's programs.
#[cfg(feature = "zenoh")]
mod services;

/// The error of a subcommand: any library error, or a message, printed as it says.
type CliResult<T = ()> = Result<T, Box<dyn std::error::Error + Send + Sync>>;

const EXAMPLES: &str = "\
Examples:
  tendon-joint layout                         the built-in prototype layout and its workspace
  tendon-joint --layout my.toml layout --json a layout file, as JSON
  tendon-joint ik --theta 20 0 0 --deg        actuator positions for theta1 = 20 deg
  tendon-joint closure --theta 0.3 0 0.2 --t-min 2 --torque 0 0.01 0
  tendon-joint fk --h 0.001 -0.001 0 0        equilibrium pose for actuator positions (m)
  tendon-joint simulate --csv run.csv --plot run.png
  tendon-joint simulate --scenario step --theta 15 -10 5 --deg --duration 0.5
  tendon-joint bench --json                   the benchmark of the README
  tendon-joint workspace --plot ws.png        force-closure workspace, tilt cone and tilt maps
  tendon-joint workspace --tension 1 50 --gravity   wrench-feasible workspace
  tendon-joint layout optimize --seed 3 --out best.toml   design a layout, then use --layout best.toml
  tendon-joint sensitivity --error 0.001      trajectory error for 1 mm layout errors
  tendon-joint rig                            a virtual rig on tcp/127.0.0.1:7447 (zenoh)
  tendon-joint twin --fmu dist/2.0/TendonJoint.fmu   the FMU shadowing that rig
  tendon-joint bench-zenoh --seconds 10       loopback latency at 1 kHz, as JSON";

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
    /// Print the layout and a summary of its force-closure workspace (`layout optimize`: design one).
    Layout {
        #[command(subcommand)]
        action: Option<LayoutAction>,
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
    /// The force-closure workspace over SO(3) (section II.C, eq. 8): volume, part connected to home,
    /// tilt cone, tilt maps per roll band.
    Workspace(WorkspaceArgs),
    /// Sensitivity of the open-loop trajectory to a displaced origin or insertion (section III).
    Sensitivity(SensitivityArgs),
    /// Benchmark: the paper's open-loop sine, timed, with its error against a 1e-12 reference.
    Bench {
        /// Timed repetitions (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Relative tolerance of the integrator.
        #[arg(long, default_value_t = 1e-3)]
        rtol: f64,
        /// Absolute tolerance of the integrator.
        #[arg(long, default_value_t = 1e-5)]
        atol: f64,
    },
    /// A virtual rig on zenoh: follows cmd/tendon with the prototype's imperfections (friction,
    /// tracker noise, layout errors), publishes measured/tendon and measured/joint, and guards
    /// itself like a real rig (watchdog, position and rate limits, malformed input).
    #[cfg(feature = "zenoh")]
    Rig(services::rig::RigArgs),
    /// Run an FMU in shadow mode as a service (it follows the rig's measured/tendon and publishes
    /// twin/state and twin/residual); print a summary of the residuals on exit (--json).
    #[cfg(feature = "zenoh")]
    Twin(services::twin::TwinArgs),
    /// Loopback latency at 1 kHz: cmd/tendon -> measured/joint (an in-process lockstep rig) and
    /// measured/tendon -> twin/state (an FMU in shadow mode); prints JSON.
    #[cfg(feature = "zenoh")]
    BenchZenoh(services::bench::BenchArgs),
}

#[derive(Subcommand)]
enum LayoutAction {
    /// Search origin and insertion placements that maximise the workspace connected to home, under
    /// constraints; write the best layout and compare it with the starting one (the --layout, or the
    /// prototype).
    Optimize(OptimizeArgs),
}

#[derive(Args)]
struct OptimizeArgs {
    /// Number of tendons N (>= 4). Default: that of the starting layout. A different N starts from
    /// a symmetric layout with the prototype's angles.
    #[arg(long, value_name = "N")]
    tendons: Option<usize>,
    /// Generations of the evolution strategy.
    #[arg(long, default_value_t = 200)]
    generations: usize,
    /// Candidates per generation.
    #[arg(long, default_value_t = 16)]
    population: usize,
    /// Rotation-vector grid points per axis for the objective (odd).
    #[arg(long, default_value_t = 41)]
    grid: usize,
    /// Grid points per axis of the final comparison of start and best (odd).
    #[arg(long, default_value_t = 101)]
    compare_grid: usize,
    /// Random seed: the same seed gives the same layout.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Smallest singularity margin at home, min sin(phi_n) (section II.B).
    #[arg(long, default_value_t = 0.25)]
    min_singularity_margin: f64,
    /// Largest max/min tension ratio of the pretension distribution at home (eqs. 9-10).
    #[arg(long, default_value_t = 3.0)]
    max_tension_ratio: f64,
    /// Allowed polar angles of the origins from +x (deg): socket side, 90 < MIN < MAX < 180.
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], default_values_t = [92.0, 170.0])]
    origin_polar: Vec<f64>,
    /// Allowed polar angles of the insertions from +x (deg): distal side, 0 < MIN < MAX < 90.
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], default_values_t = [10.0, 88.0])]
    insertion_polar: Vec<f64>,
    /// Mechanical limit of the link's tilt from +x (deg): the objective counts only orientations
    /// within it (any roll).
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    max_tilt: f64,
    /// Singularity margin (min sin(phi_n)) required at every orientation the objective counts.
    #[arg(long, default_value_t = 0.1)]
    workspace_singularity_margin: f64,
    /// Force-closure margin required at every orientation the objective counts.
    #[arg(long, default_value_t = 0.05)]
    workspace_closure_margin: f64,
    /// Where to write the best layout (.toml or .json), for --layout of the other commands.
    #[arg(long, value_name = "FILE", default_value = "optimized-layout.toml")]
    out: PathBuf,
}

#[derive(Args)]
struct WorkspaceArgs {
    /// Rotation-vector grid points per axis (odd); 125 gives about 1 million orientations.
    #[arg(long, default_value_t = 125)]
    grid: usize,
    /// Roll range +/-DEG for the largest tilt cone.
    #[arg(long, default_value_t = 20.0, value_name = "DEG")]
    roll: f64,
    /// Mechanical limit: orientations tilting the link axis further than this from +x (deg) are
    /// outside the workspace (the link would pass through the socket). 180 = none: then a thin
    /// neck through tilts of 60-90 deg joins home to poses with the link pointing back into the
    /// socket on fine grids only, and the connected part depends on --grid.
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    max_tilt: f64,
    /// Edges of the roll bands of the tilt maps (deg, increasing).
    #[arg(long, num_args = 2.., allow_negative_numbers = true, value_name = "DEG", default_values_t = [-45.0, -15.0, 15.0, 45.0])]
    roll_bands: Vec<f64>,
    /// Half-width of the tilt maps (deg).
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    extent: f64,
    /// Write tilt maps per roll band (PNG, or SVG by extension).
    #[arg(long, value_name = "FILE")]
    plot: Option<PathBuf>,
    /// Tension bounds T_MIN T_MAX (N): count only wrench-feasible poses.
    #[arg(long, num_args = 2, value_names = ["T_MIN", "T_MAX"])]
    tension: Option<Vec<f64>>,
    /// Load torque on the ball, in F (N.m), with --tension.
    #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["X", "Y", "Z"])]
    load: Option<Vec<f64>>,
    /// With --tension: add gravity on the link (the prototype's link mass, centre of mass and g).
    #[arg(long)]
    gravity: bool,
    /// Also estimate the workspace fraction by Monte Carlo with this many uniform orientations.
    #[arg(long, default_value_t = 0, value_name = "N")]
    monte_carlo: usize,
    /// Seed of the Monte-Carlo estimate.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Args)]
struct SensitivityArgs {
    /// Displacement of each origin or insertion (m), along the sphere, in the worst direction found.
    #[arg(
        long,
        default_value_t = 0.001,
        value_name = "M",
        allow_negative_numbers = true
    )]
    error: f64,
    /// Evenly spaced tangent directions tried per point.
    #[arg(long, default_value_t = 8)]
    directions: usize,
    /// Golden-section refinement simulations per point after those (0 = none).
    #[arg(long, default_value_t = 6)]
    refine: usize,
    /// A tension above this counts as an overload (N).
    #[arg(long, default_value_t = 100.0, value_name = "N")]
    t_max: f64,
    #[command(flatten)]
    sine: SineArgs,
    /// Simulated time (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    duration: f64,
    /// Communication step (s): the command is held over each.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    dt: f64,
    /// Minimum pretension of the nominal command (N), eqs. 9-10.
    #[arg(long, default_value_t = 5.0, value_name = "N")]
    t_min: f64,
}

/// The paper's open-loop sine (Figs. 4-5): which angle, how far, how fast.
#[derive(Args)]
struct SineArgs {
    /// Sine: driven angle (1, 2 or 3).
    #[arg(long, default_value_t = 1)]
    axis: usize,
    /// Sine: amplitude (deg).
    #[arg(long, default_value_t = 20.0, value_name = "DEG")]
    amplitude: f64,
    /// Sine: frequency (Hz).
    #[arg(long, default_value_t = 0.5, value_name = "HZ")]
    frequency: f64,
}

impl SineArgs {
    /// The reference, checked: axis 1..3, finite amplitude and frequency.
    fn reference(&self) -> Result<Reference, String> {
        if !(1..=3).contains(&self.axis) {
            return Err(format!("--axis = {}: must be 1, 2 or 3", self.axis));
        }
        Ok(Reference::Sine {
            axis: self.axis - 1,
            amplitude: finite(self.amplitude, "--amplitude")?.to_radians(),
            frequency: finite(self.frequency, "--frequency")?,
        })
    }
}

fn finite(v: f64, name: &str) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{name} = {v} is not finite"))
    }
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
    #[command(flatten)]
    sine: SineArgs,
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

fn run(cli: Cli) -> CliResult {
    let layout = load_layout(&cli.layout)?;
    match cli.command {
        Command::Layout {
            action: Some(LayoutAction::Optimize(args)),
            plot,
            save,
        } => {
            if plot.is_some() || save.is_some() {
                return Err(
                    "--plot/--save belong to `layout` alone; `layout optimize` writes --out".into(),
                );
            }
            layout_optimize(&layout, &args, cli.json)?
        }
        Command::Workspace(args) => workspace(&layout, &args, cli.json)?,
        Command::Sensitivity(args) => sensitivity(layout, &args, cli.json)?,
        Command::Layout {
            action: None,
            plot,
            save,
        } => {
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
                plot::plot_closure_map(p, &layout, 0.0, 90.0)?;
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
                return Err(format!("--t-min = {t_min} N: must be finite and >= 0").into());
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
                )
                .into());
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
                Err(e) => return Err(e.into()),
            };
            print_value(&out, cli.json);
        }
        Command::Simulate(args) => {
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
                std::fs::File::create(&args.csv)
                    .map_err(|e| format!("{}: {e}", args.csv.display()))?,
            );
            scenario::write_csv(&mut f, &samples)
                .map_err(|e| format!("{}: {e}", args.csv.display()))?;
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
            print_value(&out, cli.json);
        }
        #[cfg(feature = "zenoh")]
        Command::Rig(args) => services::rig::main(&args, layout)?,
        #[cfg(feature = "zenoh")]
        Command::Twin(args) => services::twin::main(&args, cli.json)?,
        #[cfg(feature = "zenoh")]
        Command::BenchZenoh(args) => services::bench::main(&args)?,
        Command::Bench { repeat, rtol, atol } => {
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
                },
                ..model.params().clone()
            })
            .map_err(|e| e.to_string())?;
            let sc = Scenario::paper_sine();
            let median = |walls: &mut Vec<f64>| {
                walls.sort_by(f64::total_cmp);
                walls[walls.len() / 2]
            };
            let max_angle = |a: &[nalgebra::UnitQuaternion<f64>],
                             b: &[nalgebra::UnitQuaternion<f64>]| {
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
                fast = scenario::replay_smooth(&model, &sc, &smooth, 0.01)
                    .map_err(|e| e.to_string())?;
                walls.push(t0.elapsed().as_secs_f64());
            }
            let wall = median(&mut walls);
            let reference = scenario::replay_smooth(&reference_model, &sc, &smooth, 0.01)
                .map_err(|e| e.to_string())?;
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
            let held_ref =
                scenario::replay(&reference_model, &sc, &cmds).map_err(|e| e.to_string())?;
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
            print_value(&out, cli.json);
        }
    }
    Ok(())
}

fn workspace(layout: &Layout, args: &WorkspaceArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::workspace::{
        monte_carlo_fraction, tilt_cone, tilt_maps, ConeOptions, TensionBounds, WorkspaceGrid,
    };
    if args.grid < 3 || args.grid % 2 == 0 || args.grid > 1001 {
        return Err(format!("--grid = {}: must be odd and in 3..=1001", args.grid).into());
    }
    let roll = finite(args.roll, "--roll")?;
    if !(0.0..=180.0).contains(&roll) {
        return Err(format!("--roll = {roll} deg: must be in 0..=180").into());
    }
    let max_tilt = finite(args.max_tilt, "--max-tilt")?;
    if !(max_tilt > 0.0 && max_tilt <= 180.0) {
        return Err(format!("--max-tilt = {max_tilt} deg: must be in (0, 180]").into());
    }
    let extent = finite(args.extent, "--extent")?;
    if !(extent > 0.0 && extent <= 180.0) {
        return Err(format!("--extent = {extent} deg: must be in (0, 180]").into());
    }
    for v in &args.roll_bands {
        finite(*v, "--roll-bands")?;
    }
    if args.roll_bands.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!("--roll-bands = {:?}: edges must increase", args.roll_bands).into());
    }
    if args.load.is_some() && args.tension.is_none() {
        return Err("--load needs --tension T_MIN T_MAX".into());
    }
    if args.gravity && args.tension.is_none() {
        return Err("--gravity needs --tension T_MIN T_MAX".into());
    }
    if args.monte_carlo > 100_000_000 {
        return Err(format!("--monte-carlo = {}: at most 1e8", args.monte_carlo).into());
    }
    let bounds = match &args.tension {
        None => None,
        Some(t) => {
            let proto = Params::prototype();
            let (m, c, g) = if args.gravity {
                (proto.link_mass, proto.com, proto.gravity)
            } else {
                (0.0, Vec3::zeros(), Vec3::zeros())
            };
            let b = TensionBounds {
                t_min: t[0],
                t_max: t[1],
                load: vec3(&args.load, "--load")?,
                link_mass: m,
                com: c,
                gravity: g,
            };
            b.validate().map_err(|e| format!("--tension/--load: {e}"))?;
            Some(b)
        }
    };
    let n = args.grid;
    let pb = progress::bar((n * n) as u64, "workspace grid", json_out);
    let t0 = Instant::now();
    let grid = WorkspaceGrid::sample(layout, n, max_tilt.to_radians(), bounds.as_ref(), &|k| {
        pb.inc(k)
    })?;
    let grid_wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let vol = grid.volumes();
    let cone_opts = ConeOptions {
        roll: roll.to_radians(),
        max_tilt: max_tilt.to_radians(),
        ..ConeOptions::default()
    };
    let cone = tilt_cone(layout, &cone_opts, bounds.as_ref())?;
    let cone0 = tilt_cone(
        layout,
        &ConeOptions {
            roll: 0.0,
            roll_samples: 1,
            max_tilt: max_tilt.to_radians(),
            ..ConeOptions::default()
        },
        bounds.as_ref(),
    )?;
    let mc = if args.monte_carlo > 0 {
        Some(monte_carlo_fraction(
            layout,
            args.monte_carlo,
            args.seed,
            bounds.as_ref(),
        ))
    } else {
        None
    };
    if let Some(p) = &args.plot {
        let bands: Vec<(f64, f64)> = args
            .roll_bands
            .windows(2)
            .map(|w| (w[0].to_radians(), w[1].to_radians()))
            .collect();
        let cells = 120;
        let pb = progress::bar((cells * bands.len()) as u64, "tilt maps", json_out);
        let maps = tilt_maps(
            layout,
            &bands,
            extent.to_radians(),
            cells,
            7,
            bounds.as_ref(),
            &|k| pb.inc(k / cells as u64),
        )?;
        pb.finish_and_clear();
        let title = if bounds.is_some() {
            "wrench-feasible workspace: fraction of each roll band's samples"
        } else {
            "force-closure workspace: fraction of each roll band's samples"
        };
        plot::plot_tilt_maps(p, &maps, title)?;
    }
    let deg = |v: Option<f64>| v.map(f64::to_degrees);
    let out = json!({
        "grid": vol.grid,
        "samples": vol.samples,
        "grid_wall_s": grid_wall,
        "feasible_samples": vol.feasible_samples,
        "connected_samples": vol.connected_samples,
        "feasible_fraction_so3": vol.feasible_fraction,
        "connected_fraction_so3": vol.connected_fraction,
        "home_feasible": vol.home_feasible,
        "max_tilt_deg": max_tilt,
        "available_fraction_so3": vol.available_fraction,
        "tilt_cone_deg": {"roll_range_deg": roll, "cone_deg": deg(cone), "cone_at_zero_roll_deg": deg(cone0)},
        "tension_bounds": bounds.map(|b| json!({
            "t_min": b.t_min, "t_max": b.t_max, "load": [b.load.x, b.load.y, b.load.z],
            "gravity": args.gravity,
        })),
        "monte_carlo": mc.map(|(p, se)| json!({"samples": args.monte_carlo, "seed": args.seed, "feasible_fraction_so3": p, "standard_error": se})),
        "plot": args.plot.as_ref().map(|p| p.display().to_string()),
    });
    if json_out {
        print_value(&out, true);
    } else {
        println!(
            "workspace of {} orientations (rotation-vector grid {n}^3 within |v| <= pi), sampled in {grid_wall:.3} s",
            vol.samples
        );
        println!(
            "  in the workspace (force closure{}{}): {} samples, {:.4} % of SO(3)",
            if max_tilt < 180.0 {
                format!(", tilt <= {max_tilt} deg")
            } else {
                String::new()
            },
            if bounds.is_some() {
                " and tension bounds"
            } else {
                ""
            },
            vol.feasible_samples,
            100.0 * vol.feasible_fraction
        );
        println!(
            "  connected to home (section II.C):        {} samples, {:.4} % of SO(3)",
            vol.connected_samples,
            100.0 * vol.connected_fraction
        );
        match cone {
            Some(c) => println!(
                "  largest tilt cone for roll within +/-{roll} deg: {:.2} deg{}",
                c.to_degrees(),
                if c >= max_tilt.to_radians() - 1e-9 {
                    " (the tilt limit)"
                } else {
                    ""
                }
            ),
            None => println!("  no tilt cone: some roll within +/-{roll} deg fails at zero tilt"),
        }
        if let Some(c) = cone0 {
            println!(
                "  largest tilt cone at zero roll: {:.2} deg",
                c.to_degrees()
            );
        }
        if let Some((p, se)) = mc {
            println!(
                "  Monte Carlo ({} samples, seed {}): {:.4} +/- {:.4} % of SO(3)",
                args.monte_carlo,
                args.seed,
                100.0 * p,
                100.0 * se
            );
        }
        if let Some(p) = &args.plot {
            println!("  tilt maps written to {}", p.display());
        }
    }
    Ok(())
}

/// The layout as the FMU's parameters (contract section 4: `r`, `O1_x` .. `IN_z`, m).
fn fmu_parameters(l: &Layout) -> Value {
    let mut m = serde_json::Map::new();
    m.insert("r".into(), json!(l.radius()));
    for (n, (o, i)) in l.origins().iter().zip(l.insertions()).enumerate() {
        for (a, k) in ["x", "y", "z"].iter().enumerate() {
            m.insert(format!("O{}_{k}", n + 1), json!(o[a]));
            m.insert(format!("I{}_{k}", n + 1), json!(i[a]));
        }
    }
    Value::Object(m)
}

fn layout_optimize(start: &Layout, args: &OptimizeArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::optimize::{evaluate, optimize, OptimizeOptions};
    use tendon_joint::geometry::layout::{
        PROTOTYPE_INSERTION_POLAR_DEG, PROTOTYPE_ORIGIN_POLAR_DEG, PROTOTYPE_TWIST_DEG,
    };
    let opts = OptimizeOptions {
        generations: args.generations,
        population: args.population,
        grid: args.grid,
        seed: args.seed,
        min_singularity_margin: args.min_singularity_margin,
        max_tension_ratio: args.max_tension_ratio,
        origin_polar: (
            finite(args.origin_polar[0], "--origin-polar")?.to_radians(),
            finite(args.origin_polar[1], "--origin-polar")?.to_radians(),
        ),
        insertion_polar: (
            finite(args.insertion_polar[0], "--insertion-polar")?.to_radians(),
            finite(args.insertion_polar[1], "--insertion-polar")?.to_radians(),
        ),
        max_tilt: finite(args.max_tilt, "--max-tilt")?.to_radians(),
        workspace_singularity_margin: args.workspace_singularity_margin,
        workspace_closure_margin: args.workspace_closure_margin,
        ..OptimizeOptions::default()
    };
    opts.validate()?;
    if args.compare_grid < 9 || args.compare_grid % 2 == 0 || args.compare_grid > 301 {
        return Err(format!(
            "--compare-grid = {}: must be odd and in 9..=301",
            args.compare_grid
        )
        .into());
    }
    let n = args.tendons.unwrap_or(start.len());
    if !(4..=32).contains(&n) {
        return Err(format!("--tendons = {n}: must be in 4..=32").into());
    }
    let start = if n == start.len() {
        start.clone()
    } else {
        Layout::symmetric(
            start.radius(),
            n,
            PROTOTYPE_ORIGIN_POLAR_DEG.to_radians(),
            PROTOTYPE_INSERTION_POLAR_DEG.to_radians(),
            PROTOTYPE_TWIST_DEG.to_radians(),
        )
        .and_then(|l| require_closure_at_home(&l).map(|()| l))
        .map_err(|e| format!("--tendons = {n}: no symmetric starting layout: {e}"))?
    };
    let pb = progress::bar(opts.generations as u64, "layout optimize", json_out);
    let t0 = Instant::now();
    let res = optimize(&start, &opts, &|k| pb.inc(k))?;
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    res.best
        .save(&args.out)
        .map_err(|e| format!("--out: {e}"))?;
    let fine = OptimizeOptions {
        grid: args.compare_grid,
        ..opts.clone()
    };
    let start_fine = evaluate(&start, &fine);
    let best_fine = evaluate(&res.best, &fine);
    let out = json!({
        "out": args.out.display().to_string(),
        "tendons": n,
        "seed": args.seed,
        "generations": opts.generations,
        "population": opts.population,
        "evaluations": res.evaluations,
        "invalid_candidates": res.invalid,
        "wall_s": wall,
        "objective": "fraction of the orientations with tilt <= max_tilt (Haar measure) that have force closure, singularity margin >= workspace_singularity_margin and closure margin >= workspace_closure_margin, connected to home",
        "workspace_singularity_margin": opts.workspace_singularity_margin,
        "workspace_closure_margin": opts.workspace_closure_margin,
        "max_tilt_deg": opts.max_tilt.to_degrees(),
        "grid": opts.grid,
        "start": res.start_eval,
        "best": res.best_eval,
        "compare_grid": args.compare_grid,
        "start_on_compare_grid": start_fine,
        "best_on_compare_grid": best_fine,
        "improvement_factor": best_fine.objective / start_fine.objective,
        "layout": serde_json::from_str::<Value>(&res.best.to_json_string()).map_err(|e| e.to_string())?,
        "fmu_parameters": fmu_parameters(&res.best),
    });
    if json_out {
        print_value(&out, true);
    } else {
        println!(
            "layout optimize: N = {n}, seed {}, {} generations x {} candidates ({} evaluations, {} invalid) in {wall:.1} s",
            args.seed, opts.generations, opts.population, res.evaluations, res.invalid
        );
        for (name, e) in [("start", &start_fine), ("best ", &best_fine)] {
            println!(
                "  {name}: {:.4} % of the orientations with tilt <= {} deg connected to home (grid {}), closure margin {:.4}, singularity margin {:.4}, tension ratio {:.3}{}",
                100.0 * e.objective,
                args.max_tilt,
                args.compare_grid,
                e.closure_margin_home,
                e.singularity_margin_home,
                e.tension_ratio_home,
                if e.feasible { String::new() } else { format!(" INFEASIBLE: {}", e.violations.join("; ")) }
            );
        }
        println!(
            "  improvement: x{:.3}; best layout written to {} (use --layout FILE; --json also lists it as FMU parameters r, O1_x .. I{n}_z)",
            best_fine.objective / start_fine.objective,
            args.out.display()
        );
    }
    Ok(())
}

fn sensitivity(layout: Layout, args: &SensitivityArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::sensitivity::{analyse, SensitivityOptions};
    let reference = args.sine.reference()?;
    let model = model_for(layout)?;
    let opts = SensitivityOptions {
        error: args.error,
        scenario: Scenario {
            reference,
            duration: args.duration,
            dt: args.dt,
            t_min: args.t_min,
        },
        directions: args.directions,
        refine: args.refine,
        t_max: args.t_max,
    };
    opts.validate(model.layout())?;
    let sims = 1 + 2
        * model.n_tendons()
        * (args.directions + args.refine.max(if args.refine > 0 { 2 } else { 0 }));
    let pb = progress::bar(sims as u64, "sensitivity runs", json_out);
    let t0 = Instant::now();
    let rep = analyse(&model, &opts, &|k| pb.inc(k))?;
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let worst = &rep.points[rep.worst];
    let worst_deg = worst.max_error_rad.to_degrees();
    let comparison = format!(
        "paper (section III): about 20 deg for about 1 mm; here {worst_deg:.2} deg for {} mm (worst: tendon {} {}), {:.2} x the paper's figure",
        1e3 * rep.error_m,
        worst.tendon,
        worst.point,
        worst_deg / 20.0
    );
    if json_out {
        let mut v = serde_json::to_value(&rep).map_err(|e| e.to_string())?;
        v["wall_s"] = json!(wall);
        v["worst_error_deg"] = json!(worst_deg);
        v["paper_comparison"] = json!(comparison);
        print_value(&v, true);
    } else {
        println!(
            "sensitivity: each point moved {} mm along the sphere in the worst direction found; {} runs in {wall:.1} s",
            1e3 * rep.error_m,
            rep.simulations
        );
        println!(
            "  nominal open-loop tracking error: {:.3} deg",
            rep.nominal_tracking_error_rad.to_degrees()
        );
        if !rep.nominal_slack.is_empty() {
            println!(
                "  tendons slack in the nominal run too: {:?} (raise --t-min)",
                rep.nominal_slack
            );
        }
        println!("  tendon point      max err (deg)  rms (deg)  tracking (deg)  new slack  overloaded  tension range (N)");
        for p in &rep.points {
            let range: Vec<String> = p
                .min_tension
                .iter()
                .zip(&p.max_tension)
                .map(|(a, b)| format!("{a:.1}..{b:.1}"))
                .collect();
            println!(
                "  {:6} {:10} {:13.3} {:10.3} {:15.3}  {:10} {:11} {}",
                p.tendon,
                p.point,
                p.max_error_rad.to_degrees(),
                p.rms_error_rad.to_degrees(),
                p.max_tracking_error_rad.to_degrees(),
                format!("{:?}", p.newly_slack),
                format!("{:?}", p.overloaded),
                range.join(" ")
            );
        }
        println!("  {comparison}");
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
