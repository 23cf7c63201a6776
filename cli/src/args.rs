//! The command line: every subcommand, flag and default, as clap parses them, and what the
//! shared arguments turn into (the layout of --layout, the model built on it).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;
use tendon_joint::calibration::RigParams;
use tendon_joint::scenario::Reference;
use tendon_joint::{Layout, Model, Params, Vec3};

pub const EXAMPLES: &str = "\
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
  tendon-joint excite --out cmd.csv           a 60 s excitation for calibration
  tendon-joint calibrate run.csv --out rig.toml   the rig's parameters from a recording
  tendon-joint rig                            a virtual rig on tcp/127.0.0.1:7447 (zenoh)
  tendon-joint twin --fmu dist/2.0/TendonJoint.fmu   the FMU shadowing that rig
  tendon-joint bench-zenoh --seconds 10       loopback latency at 1 kHz, as JSON
  tendon-joint router --listen tcp/127.0.0.1:7450   a zenoh router for the rig, drivers and twins
  tendon-joint record --duration 60 --out run.mcap   the rig's keys into MCAP
  tendon-joint drive cmd.csv                  play a command file on the rig in real time";

/// Tendon-driven spherical joint: kinematics, statics and dynamics of the paper's 3-DOF joint.
///
/// Units are SI (m, N, rad, s); angles are radians unless --deg is given.
#[derive(Parser)]
#[command(name = "tendon-joint", version, after_help = EXAMPLES)]
pub struct Cli {
    /// Layout file (.toml or .json: radius, origins, insertions in m). Default: the built-in prototype.
    #[arg(long, global = true, value_name = "FILE")]
    pub layout: Option<PathBuf>,
    /// Params file (.toml, or .json by extension: the layout, EA, inertia, damping, gravity,
    /// friction and actuator offsets, as `calibrate` writes it): the model every command uses.
    /// Default: the prototype's parameters on --layout.
    #[arg(long, global = true, value_name = "FILE", conflicts_with = "layout")]
    pub params: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    pub json: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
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
    /// A command trajectory (CSV: t,h1..hN) that makes a rig's unknowns observable, within its
    /// limits and the force-closure workspace, with pretension.
    Excite(ExciteArgs),
    /// The rig's parameters (tendon points, actuator offsets, EA, B, friction, m c) from a
    /// recording (MCAP or CSV), with standard errors and what the recording cannot determine.
    Calibrate(CalibrateArgs),
    /// The joint for another tool: `export mjcf`, a MuJoCo model (ball joint, tendons wrapped on
    /// the sphere, actuators that set h_n) to include in a MuJoCo robot.
    Export {
        #[command(subcommand)]
        what: ExportAction,
    },
    /// A hidden truth for a virtual rig (`rig --truth`): the nominal params departed from as the
    /// calibration issue's acceptance case says, seeded.
    Truth(TruthArgs),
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
        /// The integrator: auto, exponential, rodas4 or dopri5.
        #[arg(long, default_value = "auto", value_parser = parse_method)]
        method: tendon_joint::Method,
        /// Only this case: smooth or held (default both).
        #[arg(long, value_parser = ["smooth", "held"])]
        only: Option<String>,
        /// Skip the 1e-12 reference runs (the errors are then null): for counting the timed runs'
        /// instructions alone (scripts/instructions.sh).
        #[arg(long)]
        no_reference: bool,
    },
    /// A virtual rig on zenoh: follows cmd/tendon with the prototype's imperfections (friction,
    /// tracker noise, layout errors), publishes measured/tendon and measured/joint, and guards
    /// itself like a real rig (watchdog, position and rate limits, malformed input).
    #[cfg(feature = "zenoh")]
    Rig(crate::services::rig::RigArgs),
    /// Run an FMU in shadow mode as a service (it follows the rig's measured/tendon and publishes
    /// twin/state and twin/residual); print a summary of the residuals on exit (--json).
    #[cfg(feature = "zenoh")]
    Twin(crate::services::twin::TwinArgs),
    /// Loopback latency at 1 kHz: cmd/tendon -> measured/joint (an in-process lockstep rig) and
    /// measured/tendon -> twin/state (an FMU in shadow mode); prints JSON.
    #[cfg(feature = "zenoh")]
    BenchZenoh(crate::services::bench::BenchArgs),
    /// A zenoh router on explicit (loopback) endpoints, scouting off, that the rig, drivers and
    /// twins connect to so that each sees the others' samples.
    #[cfg(feature = "zenoh")]
    Router(crate::services::router::RouterArgs),
    /// Record a rig's keys (commands, measurements, truth, twin, faults) into an MCAP file, one
    /// channel per key with its JSON Schema, for Foxglove, Rerun, rosbag2 and `calibrate`.
    #[cfg(feature = "zenoh")]
    Record(crate::services::record::RecordArgs),
    /// Play a command file (CSV t,h1..h4, as `excite` writes it) on the rig in real time, after
    /// checking every command against the rig's limits.
    #[cfg(feature = "zenoh")]
    Drive(crate::services::drive::DriveArgs),
    /// Republish a recording's rig streams (measured/tendon, measured/joint, truth/joint) on
    /// Zenoh in their own timing or faster (--speed), natively or as ROS 2 (--protocol ros2), so
    /// that a twin or a recorder runs on recorded data.
    #[cfg(feature = "zenoh")]
    Replay(crate::services::replay::ReplayArgs),
}

/// What `export` writes.
#[derive(Subcommand)]
pub enum ExportAction {
    /// The joint as an MJCF model (MuJoCo): the ball joint, the sphere, N spatial tendons wrapped
    /// on it from the origin sites to the insertion sites, actuators h1..hN whose control is the
    /// actuator position h_n (m), the link's inertia, the damping and gravity, from the model
    /// (--params or --layout). What MuJoCo cannot say as the model does (its constant tendon
    /// stiffness, above all) is printed and written in the file's header comment.
    Mjcf(MjcfArgs),
}

/// `export mjcf`.
#[derive(Args)]
pub struct MjcfArgs {
    /// The MJCF file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// MuJoCo's time step (s), with its RK4 integrator.
    #[arg(long, default_value_t = modeldescription::mjcf::DEFAULT_TIMESTEP, value_name = "S")]
    pub timestep: f64,
    /// The model's name in the file.
    #[arg(long, default_value = "tendon_joint")]
    pub name: String,
}

#[derive(Subcommand)]
pub enum LayoutAction {
    /// Search origin and insertion placements that maximise the workspace connected to home, under
    /// constraints; write the best layout and compare it with the starting one (the --layout, or the
    /// prototype).
    Optimize(OptimizeArgs),
}

#[derive(Args)]
pub struct OptimizeArgs {
    /// Number of tendons N (>= 4). Default: that of the starting layout. A different N starts from
    /// a symmetric layout with the prototype's angles.
    #[arg(long, value_name = "N")]
    pub tendons: Option<usize>,
    /// Generations of the evolution strategy.
    #[arg(long, default_value_t = 200)]
    pub generations: usize,
    /// Candidates per generation.
    #[arg(long, default_value_t = 16)]
    pub population: usize,
    /// Rotation-vector grid points per axis for the objective (odd).
    #[arg(long, default_value_t = 41)]
    pub grid: usize,
    /// Grid points per axis of the final comparison of start and best (odd).
    #[arg(long, default_value_t = 101)]
    pub compare_grid: usize,
    /// Random seed: the same seed gives the same layout.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Smallest singularity margin at home, min sin(phi_n) (section II.B).
    #[arg(long, default_value_t = 0.25)]
    pub min_singularity_margin: f64,
    /// Largest max/min tension ratio of the pretension distribution at home (eqs. 9-10).
    #[arg(long, default_value_t = 3.0)]
    pub max_tension_ratio: f64,
    /// Allowed polar angles of the origins from +x (deg): socket side, 90 < MIN < MAX < 180.
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], default_values_t = [92.0, 170.0])]
    pub origin_polar: Vec<f64>,
    /// Allowed polar angles of the insertions from +x (deg): distal side, 0 < MIN < MAX < 90.
    #[arg(long, num_args = 2, value_names = ["MIN", "MAX"], default_values_t = [10.0, 88.0])]
    pub insertion_polar: Vec<f64>,
    /// Mechanical limit of the link's tilt from +x (deg): the objective counts only orientations
    /// within it (any roll).
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    pub max_tilt: f64,
    /// Singularity margin (min sin(phi_n)) required at every orientation the objective counts.
    #[arg(long, default_value_t = 0.1)]
    pub workspace_singularity_margin: f64,
    /// Force-closure margin required at every orientation the objective counts.
    #[arg(long, default_value_t = 0.05)]
    pub workspace_closure_margin: f64,
    /// Where to write the best layout (.toml or .json), for --layout of the other commands.
    #[arg(long, value_name = "FILE", default_value = "optimized-layout.toml")]
    pub out: PathBuf,
}

#[derive(Args)]
pub struct WorkspaceArgs {
    /// Rotation-vector grid points per axis (odd); 125 gives about 1 million orientations.
    #[arg(long, default_value_t = 125)]
    pub grid: usize,
    /// Roll range +/-DEG for the largest tilt cone.
    #[arg(long, default_value_t = 20.0, value_name = "DEG")]
    pub roll: f64,
    /// Mechanical limit: orientations tilting the link axis further than this from +x (deg) are
    /// outside the workspace (the link would pass through the socket). 180 = none: then a thin
    /// neck through tilts of 60-90 deg joins home to poses with the link pointing back into the
    /// socket on fine grids only, and the connected part depends on --grid.
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    pub max_tilt: f64,
    /// Edges of the roll bands of the tilt maps (deg, increasing).
    #[arg(long, num_args = 2.., allow_negative_numbers = true, value_name = "DEG", default_values_t = [-45.0, -15.0, 15.0, 45.0])]
    pub roll_bands: Vec<f64>,
    /// Half-width of the tilt maps (deg).
    #[arg(long, default_value_t = 90.0, value_name = "DEG")]
    pub extent: f64,
    /// Write tilt maps per roll band (PNG, or SVG by extension).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Tension bounds T_MIN T_MAX (N): count only wrench-feasible poses.
    #[arg(long, num_args = 2, value_names = ["T_MIN", "T_MAX"])]
    pub tension: Option<Vec<f64>>,
    /// Load torque on the ball, in F (N.m), with --tension.
    #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["X", "Y", "Z"])]
    pub load: Option<Vec<f64>>,
    /// With --tension: add gravity on the link (the prototype's link mass, centre of mass and g).
    #[arg(long)]
    pub gravity: bool,
    /// Also estimate the workspace fraction by Monte Carlo with this many uniform orientations.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub monte_carlo: usize,
    /// Seed of the Monte-Carlo estimate.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

#[derive(Args)]
pub struct SensitivityArgs {
    /// Displacement of each origin or insertion (m), along the sphere, in the worst direction found.
    #[arg(
        long,
        default_value_t = 0.001,
        value_name = "M",
        allow_negative_numbers = true
    )]
    pub error: f64,
    /// Evenly spaced tangent directions tried per point.
    #[arg(long, default_value_t = 8)]
    pub directions: usize,
    /// Golden-section refinement simulations per point after those (0 = none).
    #[arg(long, default_value_t = 6)]
    pub refine: usize,
    /// A tension above this counts as an overload (N).
    #[arg(long, default_value_t = 100.0, value_name = "N")]
    pub t_max: f64,
    #[command(flatten)]
    pub sine: SineArgs,
    /// Simulated time (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub duration: f64,
    /// Communication step (s): the command is held over each.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub dt: f64,
    /// Minimum pretension of the nominal command (N), eqs. 9-10.
    #[arg(long, default_value_t = 5.0, value_name = "N")]
    pub t_min: f64,
}

/// The paper's open-loop sine (Figs. 4-5): which angle, how far, how fast.
#[derive(Args)]
pub struct SineArgs {
    /// Sine: driven angle (1, 2 or 3).
    #[arg(long, default_value_t = 1)]
    pub axis: usize,
    /// Sine: amplitude (deg).
    #[arg(long, default_value_t = 20.0, value_name = "DEG")]
    pub amplitude: f64,
    /// Sine: frequency (Hz).
    #[arg(long, default_value_t = 0.5, value_name = "HZ")]
    pub frequency: f64,
}

impl SineArgs {
    /// The reference, checked: axis 1..3, finite amplitude and frequency.
    pub fn reference(&self) -> Result<Reference, String> {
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

pub fn finite(v: f64, name: &str) -> Result<f64, String> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{name} = {v} is not finite"))
    }
}

#[derive(Args)]
pub struct PoseArgs {
    /// Angles theta1 theta2 theta3 (rad, or deg with --deg): about y, z and x (roll), fixed axes.
    #[arg(long, num_args = 3, required = true, allow_negative_numbers = true, value_names = ["T1", "T2", "T3"])]
    pub theta: Vec<f64>,
    /// The angles are in degrees.
    #[arg(long)]
    pub deg: bool,
}

impl PoseArgs {
    pub fn theta(&self) -> Result<[f64; 3], String> {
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
pub enum ScenarioKind {
    /// theta_axis = amplitude sin(2 pi f t), open loop (eqs. 1-2, plus pretension if --t-min > 0).
    Sine,
    /// A step to --theta at t = 0.
    Step,
}

#[derive(Args)]
pub struct SimArgs {
    /// Which scenario.
    #[arg(long, value_enum, default_value = "sine")]
    pub scenario: ScenarioKind,
    #[command(flatten)]
    pub sine: SineArgs,
    /// Step: target theta1 theta2 theta3 (rad, or deg with --deg).
    #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["T1", "T2", "T3"])]
    pub theta: Option<Vec<f64>>,
    /// --theta is in degrees.
    #[arg(long)]
    pub deg: bool,
    /// Simulated time (s).
    #[arg(long, default_value_t = 10.0, value_name = "S")]
    pub duration: f64,
    /// Communication step (s): inputs are held over each.
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub dt: f64,
    /// Minimum pretension (N), eqs. 9-10; 0 = the paper's eqs. 1-2 only.
    #[arg(long, default_value_t = 0.0, value_name = "N")]
    pub t_min: f64,
    /// CSV output file (time, theta, omega, q, t, L, h).
    #[arg(long, value_name = "FILE", default_value = "simulate.csv")]
    pub csv: PathBuf,
    /// Plot file (.png or .svg).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
}

/// The parameters of `--params FILE`, else the prototype's on `--layout FILE` (else on its own
/// layout); a params file is checked whole (it must make a valid model).
pub fn load_params(layout: &Option<PathBuf>, params: &Option<PathBuf>) -> Result<Params, String> {
    if let Some(p) = params {
        return RigParams::load(p)
            .map(|r| r.params)
            .map_err(|e| format!("--params: {e}"));
    }
    let layout = match layout {
        Some(p) => Layout::load(p).map_err(|e| e.to_string())?,
        None => Layout::prototype(),
    };
    Ok(Params {
        layout,
        ..Params::prototype()
    })
}

pub fn model_for(params: Params) -> Result<Model, String> {
    Model::new(params).map_err(|e| e.to_string())
}

pub fn vec3(v: &Option<Vec<f64>>, what: &str) -> Result<Vec3, String> {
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

/// An integrator by name.
fn parse_method(s: &str) -> Result<tendon_joint::Method, String> {
    use tendon_joint::Method;
    match s {
        "auto" => Ok(Method::Auto),
        "exponential" => Ok(Method::Exponential),
        "rodas4" => Ok(Method::Rodas4),
        "dopri5" => Ok(Method::Dopri5),
        _ => Err(format!(
            "method {s:?}: must be auto, exponential, rodas4 or dopri5"
        )),
    }
}

/// Options of `excite`.
#[derive(Args, Debug)]
pub struct ExciteArgs {
    /// The commands' CSV (t,h1..hN).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Length (s).
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub duration: f64,
    /// Command period (s).
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub dt: f64,
    /// Amplitude of theta1 and theta2 (deg).
    #[arg(long, default_value_t = tendon_joint::calibration::excite::DEFAULT_TILT_DEG, value_name = "DEG")]
    pub tilt: f64,
    /// Amplitude of theta3 (deg).
    #[arg(long, default_value_t = tendon_joint::calibration::excite::DEFAULT_ROLL_DEG, value_name = "DEG")]
    pub roll: f64,
    /// The minimum tension swept between these two levels (N). The default keeps every tendon
    /// of a rig whose actuator offsets are within +/-0.5 mm taut (docs/calibration.md).
    #[arg(long, num_args = 2, default_values_t = tendon_joint::calibration::ExciteOptions::default().pretension, value_names = ["LOW", "HIGH"])]
    pub pretension: Vec<f64>,
    /// Fade in and out (s).
    #[arg(long, default_value_t = 2.0, value_name = "S")]
    pub ramp: f64,
    /// The rig's position limit (m): refused, not clamped, when exceeded.
    #[arg(long, default_value_t = 0.01, value_name = "M")]
    pub pos_limit: f64,
    /// The rig's rate limit (m/s): refused, not clamped, when exceeded.
    #[arg(long, default_value_t = 0.05, value_name = "M_PER_S")]
    pub rate_limit: f64,
    /// Seed of the multisine's phases.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Options of `calibrate`.
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The recording: MCAP (`tendon-joint record`: measured/tendon and measured/joint of
    /// --rig-id) or CSV (t,h1..hN,theta1,theta2,theta3), by extension; see docs/calibration.md.
    pub recording: PathBuf,
    /// The rig whose keys an MCAP recording is read for.
    #[arg(long, default_value = "rig0", value_name = "RIG")]
    pub rig_id: String,
    /// The calibrated params file (.toml, or .json by extension).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The params as the FMU's start values, too.
    #[command(flatten)]
    pub fmu_files: FmuParamFiles,
    /// Keep these at their nominal values: points, offsets, EA, B, friction, mc, registration,
    /// or one name (O1.e2, h0_3, mc_x, reg_marker_z, ...); repeatable.
    #[arg(long, value_name = "WHAT")]
    pub fix: Vec<String>,
    /// Fit the tracker's registration too (six more unknowns, reg_base_x .. reg_marker_z). The
    /// gauge then moves to the points: their best-fit rotation from the nominal positions is
    /// held at the identity (docs/calibration.md, "The gauge").
    #[arg(long)]
    pub registration: bool,
    /// The residual after the fit, the standard errors and the identifiability analysis run the
    /// model's own integrator at a thousandth of this relative tolerance. The solver's runs take
    /// fixed steps instead, which are smooth in the parameters (docs/calibration.md, "The
    /// method").
    #[arg(long, default_value_t = 1e-4)]
    pub rtol: f64,
    /// A virtual rig's hidden truth (a params file): the report adds each unknown's true value
    /// and how many standard errors the estimate is from it (studies of the method).
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Plot the recording's angles against the nominal and the calibrated model's (the residual
    /// before and after; PNG, or SVG by extension).
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// With --truth: plot each determined estimate's error against the truth with its standard
    /// error bar (PNG, or SVG by extension).
    #[arg(long, value_name = "FILE", requires = "truth")]
    pub plot_estimates: Option<PathBuf>,
}

/// Where `calibrate` and `truth` also write their params for the TendonJoint FMU.
#[derive(Args, Debug)]
pub struct FmuParamFiles {
    /// Also write the params as the TendonJoint FMU's start values: a JSON object {name: value}
    /// for fmpy's `simulate_fmu(..., start_values=...)`.
    #[arg(long, value_name = "FILE")]
    pub start_values: Option<PathBuf>,
    /// Also write them as an SSP parameter set (.ssv, SSP 1.0), for OMSimulator, libcosim and
    /// other SSP tools.
    #[arg(long, value_name = "FILE")]
    pub ssv: Option<PathBuf>,
}

/// Options of `truth`.
#[derive(Args, Debug)]
pub struct TruthArgs {
    /// The params file to write (.toml, or .json by extension).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// The params as the FMU's start values, too.
    #[command(flatten)]
    pub fmu_files: FmuParamFiles,
    /// Seed of the departures.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Every origin and insertion moved along a random tangent by up to this (m).
    #[arg(long, default_value_t = 1e-3, value_name = "M")]
    pub point: f64,
    /// Every actuator offset uniform in [-this, this] (m).
    #[arg(long, default_value_t = 0.5e-3, value_name = "M")]
    pub offset: f64,
    /// EA multiplied by this.
    #[arg(long, default_value_t = 0.7)]
    pub ea_factor: f64,
    /// B multiplied by this.
    #[arg(long, default_value_t = 2.0)]
    pub damping_factor: f64,
    /// The truth's friction coefficients mu_s and mu_k (0 0: none).
    #[arg(long, num_args = 2, default_values_t = [0.3, 0.25], value_names = ["MU_S", "MU_K"])]
    pub friction: Vec<f64>,
    /// Each of the tracker's registrations (base and marker) turned about a random axis by up
    /// to this (deg); 0 keeps the nominal's.
    #[arg(long, default_value_t = 0.0, value_name = "DEG")]
    pub registration: f64,
}
