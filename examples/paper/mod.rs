//! Shared code of the examples `fig4`, `fig5` and `fig6`: the paper's experiments (section II.F,
//! section III, Figs. 4-6) run on the model under two sets of conditions, measured, written as CSV
//! and PNG, and compared with the paper's statements in a table.
//!
//! # Conditions
//! * **Reference**: `theta_axis = 20 deg sin(2 pi 0.5 t)`, the other two angles 0. The paper gives
//!   neither amplitude nor frequency of its sine (Figs. 4-6 show them only graphically); these are
//!   the repository's benchmark values ([`tendon_joint::scenario::Scenario::paper_sine`]).
//!   10 s (five cycles), plant steps of 1 ms with the command held over each step.
//! * **Ideal model**: the model the controller assumes: the prototype's geometry
//!   ([`Params::prototype`]) with a weightless link and no dry friction, only the viscous damping
//!   of the model. Open loop "with no pretension" (section II.F): eqs. 1-2 alone, `t_min = 0`.
//! * **Prototype conditions**: the same joint with the aluminium link's weight (gravity along the
//!   vertical base axis, [`Params::prototype`]) and ball-socket dry friction with stiction,
//!   `mu_s = 0.3`, `mu_k = 0.25` ([`MU_STATIC`], [`MU_KINETIC`]). The paper gives no friction
//!   coefficients (section III.A attributes the peak undershoot and the plateaus to "stiction of
//!   the joint ... due to dry friction" without a value). The values are neither measured nor fitted:
//!   0.3/0.25 is a moderate pair for a machined metal ball in a socket with a braided tendon pressing
//!   it in, and is the pair `tests/friction.rs` and `benches/friction` already use (cheap to
//!   integrate: 1.48x the frictionless run). They were fixed before the experiments were run and
//!   not changed after.
//! * **Visual servo** (Fig. 6, eq. 12): the paper's gains ([`ServoGains::paper`]) around the same
//!   open loop without pretension, the controller assuming the ideal model, the paper's tracker
//!   noise ([`TrackerSpec::paper`]: 0.24 deg / 1 deg bounds read as 2 sigma, 20 Hz), latency
//!   `--latency` (default 0: the paper gives none).
//!
//! # Measures (all from the series written to the CSV)
//! With `e = theta_axis - theta_ref,axis` on the driven axis: the largest `|e|`; the phase lag of the
//! fundamental (a least-squares fit of `a sin + b cos + c` over whole cycles); the undershoot at each
//! reference peak, `A - s max(s theta_axis)` over the half period centred on the peak
//! (`s` the peak's sign); the largest `|theta|` of each zero-reference angle; `|e|` over the first half
//! cycle and after the first cycle.
//!
//! A paper statement "about X" is taken to hold when ours is within X/2..3X/2; "halved" (section
//! III.B) when the ratio to the open loop is at most 0.75, and is not tested (`-`) where the open
//! loop has no error to halve. These criteria were set before the runs.

#![allow(dead_code)]

use clap::Parser;
use std::io::Write;
use std::path::{Path, PathBuf};
use tendon_joint::control::{
    run_visual_servo, Distribution, LoopSample, OpenLoop, OpticalTracker, ServoGains, TrackerSpec,
    VisualServo,
};
use tendon_joint::scenario::{run, Reference, Scenario};
use tendon_joint::{Friction, Model, Params};
use tendon_joint_cli::plot::{plot_angle_runs, AngleRun};

/// Amplitude of the reference sine (deg); not given by the paper.
pub const AMPLITUDE_DEG: f64 = 20.0;
/// Frequency of the reference sine (Hz); not given by the paper.
pub const FREQUENCY: f64 = 0.5;
/// Static friction coefficient of the prototype conditions (assumed, see the module comment).
pub const MU_STATIC: f64 = 0.3;
/// Kinetic friction coefficient of the prototype conditions (assumed).
pub const MU_KINETIC: f64 = 0.25;

/// Command line of the three examples.
#[derive(Parser, Debug, Clone)]
pub struct Cli {
    /// Directory for the CSV, PNG and table (created if missing).
    #[arg(long, default_value = "target/experiments")]
    pub out: PathBuf,
    /// Also copy the PNG to docs/figN.png of the repository.
    #[arg(long)]
    pub docs: bool,
    /// Simulated time (s).
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Plant step (s); the open-loop command is held over each step.
    #[arg(long, default_value_t = 1e-3)]
    pub dt: f64,
    /// Tracker noise seed (Fig. 6).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Tracker latency (s) (Fig. 6).
    #[arg(long, default_value_t = 0.0)]
    pub latency: f64,
}

impl Default for Cli {
    fn default() -> Cli {
        Cli::parse_from(["paper"])
    }
}

/// The ideal model: prototype geometry, weightless link, no dry friction.
pub fn ideal_model() -> Model {
    Model::new(Params {
        link_mass: 0.0,
        friction: Friction::OFF,
        ..Params::prototype()
    })
    .expect("valid parameters")
}

/// The prototype conditions: the link's weight and dry friction [`MU_STATIC`] / [`MU_KINETIC`].
pub fn prototype_model() -> Model {
    Model::new(Params {
        friction: Friction {
            mu_static: MU_STATIC,
            mu_kinetic: MU_KINETIC,
        },
        ..Params::prototype()
    })
    .expect("valid parameters")
}

/// The reference sine on `axis` (0 = theta1, 2 = theta3).
pub fn sine(axis: usize) -> Reference {
    Reference::Sine {
        axis,
        amplitude: AMPLITUDE_DEG.to_radians(),
        frequency: FREQUENCY,
    }
}

/// One simulated trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Column prefix in the CSV (`ideal`, `proto`, ...).
    pub key: &'static str,
    /// Legend label.
    pub label: String,
    /// Angles (rad), one per time.
    pub theta: Vec<[f64; 3]>,
    /// Whether the joint was stuck (omega exactly 0) at each time; empty when not recorded.
    pub stuck: Vec<bool>,
}

/// One driven axis: its reference and simulated series.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The driven axis (0..3).
    pub axis: usize,
    /// Reference angles (rad), one per time.
    pub reference: Vec<[f64; 3]>,
    /// The simulated trajectories.
    pub series: Vec<Series>,
}

impl Run {
    /// The series with CSV prefix `key`.
    pub fn series(&self, key: &str) -> &Series {
        self.series
            .iter()
            .find(|s| s.key == key)
            .unwrap_or_else(|| panic!("no series {key}"))
    }
    /// CSV prefix of the run: `th1`, `th3`.
    pub fn prefix(&self) -> String {
        format!("th{}", self.axis + 1)
    }
}

/// An experiment: one or more runs on a common time base.
#[derive(Debug, Clone, PartialEq)]
pub struct Experiment {
    /// File stem (`fig4`, ...).
    pub name: &'static str,
    /// Plot title.
    pub title: String,
    /// Times (s).
    pub t: Vec<f64>,
    /// The runs.
    pub runs: Vec<Run>,
}

impl Experiment {
    /// The CSV header: `t` (s), then per run `th{axis}_ref_theta{i}_deg` and
    /// `th{axis}_{series}_theta{i}_deg` (i = 1..3), followed by `th{axis}_{series}_stuck` (1 when
    /// omega is exactly 0) for a series that records it.
    pub fn csv_header(&self) -> Vec<String> {
        let mut h = vec!["t".to_string()];
        for r in &self.runs {
            let p = r.prefix();
            h.extend((1..=3).map(|i| format!("{p}_ref_theta{i}_deg")));
            for s in &r.series {
                h.extend((1..=3).map(|i| format!("{p}_{}_theta{i}_deg", s.key)));
                if !s.stuck.is_empty() {
                    h.push(format!("{p}_{}_stuck", s.key));
                }
            }
        }
        h
    }

    /// Writes the CSV: one row per time, angles in deg with 6 decimals.
    pub fn write_csv(&self, w: &mut impl Write) -> std::io::Result<()> {
        writeln!(w, "{}", self.csv_header().join(","))?;
        let deg = |th: &[f64; 3]| th.map(|v| format!("{:.6}", v.to_degrees()));
        for (k, t) in self.t.iter().enumerate() {
            let mut cells = vec![format!("{t:.6}")];
            for r in &self.runs {
                cells.extend(deg(&r.reference[k]));
                for s in &r.series {
                    cells.extend(deg(&s.theta[k]));
                    if !s.stuck.is_empty() {
                        cells.push(u8::from(s.stuck[k]).to_string());
                    }
                }
            }
            writeln!(w, "{}", cells.join(","))?;
        }
        Ok(())
    }

    /// Plots the experiment (one column per run).
    pub fn plot(&self, path: &Path) -> Result<(), String> {
        let titles: Vec<String> = self
            .runs
            .iter()
            .map(|r| format!("theta{} driven", r.axis + 1))
            .collect();
        let runs: Vec<AngleRun> = self
            .runs
            .iter()
            .zip(&titles)
            .map(|(r, title)| AngleRun {
                title,
                t: &self.t,
                reference: &r.reference,
                reference_label: "reference",
                series: r
                    .series
                    .iter()
                    .map(|s| (s.label.as_str(), s.theta.as_slice()))
                    .collect(),
                driven: Some(r.axis),
            })
            .collect();
        plot_angle_runs(path, &self.title, &runs).map_err(|e| e.to_string())
    }
}

/// The number of plant steps of a run.
pub fn steps(cli: &Cli) -> usize {
    (cli.duration / cli.dt).round() as usize
}

/// The times `k dt`, k = 0..steps.
pub fn times(cli: &Cli) -> Vec<f64> {
    (0..steps(cli)).map(|k| k as f64 * cli.dt).collect()
}

/// Open loop without pretension (eqs. 1-2 alone, section II.F) on `model`:
/// `(reference, series)` sampled at the start of each step.
pub fn open_loop(
    model: &Model,
    axis: usize,
    cli: &Cli,
    key: &'static str,
    label: &str,
) -> Result<(Vec<[f64; 3]>, Series), String> {
    let sc = Scenario {
        reference: sine(axis),
        duration: cli.duration,
        dt: cli.dt,
        t_min: 0.0,
    };
    let mut samples = run(model, &sc, |_| {}).map_err(|e| e.to_string())?;
    samples.truncate(steps(cli));
    let reference = samples.iter().map(|s| s.theta_ref).collect();
    let series = Series {
        key,
        label: label.into(),
        theta: samples.iter().map(|s| s.theta).collect(),
        stuck: samples.iter().map(|s| s.omega == [0.0; 3]).collect(),
    };
    Ok((reference, series))
}

/// The visual servo of eq. 12 (paper gains, no pretension) around `plant`, the controller assuming
/// the ideal model, with tracker `spec` and noise `seed`. With `servo_on = false`, open loop.
pub fn servo(
    plant: &Model,
    axis: usize,
    spec: TrackerSpec,
    cli: &Cli,
    servo_on: bool,
) -> Result<Vec<LoopSample>, String> {
    let mut gains = ServoGains::paper();
    gains.sample_period = 1.0 / spec.rate;
    let ol = OpenLoop::new(0.0, Distribution::MinPretension).map_err(|e| e.to_string())?;
    let controller = ideal_model();
    let mut servo =
        VisualServo::new(gains, ol, controller.n_tendons()).map_err(|e| e.to_string())?;
    let mut tracker = OpticalTracker::new(spec, cli.seed).map_err(|e| e.to_string())?;
    let reference = sine(axis);
    run_visual_servo(
        plant,
        &controller,
        &|t| reference.theta(t),
        &mut servo,
        &mut tracker,
        servo_on,
        cli.dt,
        cli.duration,
    )
    .map_err(|e| e.to_string())
}

/// A [`Series`] from closed-loop samples (true plant angles).
pub fn loop_series(key: &'static str, label: &str, samples: &[LoopSample]) -> Series {
    Series {
        key,
        label: label.into(),
        theta: samples.iter().map(|s| s.theta).collect(),
        stuck: Vec::new(),
    }
}

/// What the measures of a sine run are (deg and ms), see the module comment.
#[derive(Debug, Clone, PartialEq)]
pub struct SineMetrics {
    /// Largest `|theta_axis - ref_axis|` (deg).
    pub max_error: f64,
    /// Phase lag of the fundamental (deg of the cycle), positive behind the reference.
    pub lag_deg: f64,
    /// The same lag in ms.
    pub lag_ms: f64,
    /// Amplitude of the fundamental (deg).
    pub fundamental: f64,
    /// Undershoot at each reference peak in the run (deg), positive short of the peak.
    pub undershoot: Vec<f64>,
    /// The extreme `s max(s theta_axis)` at each peak (deg).
    pub peak: Vec<f64>,
    /// Largest `|theta_i|` of each angle (deg); of the driven one too.
    pub max_abs: [f64; 3],
    /// Largest `|e|` for `t < 1 / (2 f)`, the first half cycle (deg).
    pub first_half_error: f64,
    /// Largest `|e|` for `t >= 1 / f`, after the first cycle (deg).
    pub later_error: f64,
}

impl SineMetrics {
    /// Largest `|theta|` of the angles with zero reference (deg).
    pub fn cross_axis(&self, axis: usize) -> f64 {
        (0..3)
            .filter(|&i| i != axis)
            .map(|i| self.max_abs[i])
            .fold(0.0, f64::max)
    }
    /// Mean undershoot at the peaks (deg).
    pub fn mean_undershoot(&self) -> f64 {
        mean(&self.undershoot)
    }
}

/// Mean of a slice (NaN when empty).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The measures of a run of the driven `axis` (reference amplitude [`AMPLITUDE_DEG`] at
/// [`FREQUENCY`]).
pub fn sine_metrics(
    t: &[f64],
    reference: &[[f64; 3]],
    theta: &[[f64; 3]],
    axis: usize,
) -> SineMetrics {
    let f = FREQUENCY;
    let amp = AMPLITUDE_DEG;
    let w = 2.0 * std::f64::consts::PI * f;
    let d = |th: &[f64; 3], i: usize| th[i].to_degrees();
    let err: Vec<f64> = theta
        .iter()
        .zip(reference)
        .map(|(th, r)| d(th, axis) - d(r, axis))
        .collect();
    let max_in = |pred: &dyn Fn(f64) -> bool| {
        t.iter()
            .zip(&err)
            .filter(|(t, _)| pred(**t))
            .map(|(_, e)| e.abs())
            .fold(0.0, f64::max)
    };
    let mut max_abs = [0.0f64; 3];
    for th in theta {
        for (i, m) in max_abs.iter_mut().enumerate() {
            *m = m.max(d(th, i).abs());
        }
    }
    // fundamental over whole cycles: theta = a sin wt + b cos wt + c, least squares
    let t_end = t.last().copied().unwrap_or(0.0);
    let cycles = ((t_end + 0.5 * (t[1] - t[0])) * f).floor();
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (ti, th) in t.iter().zip(theta) {
        if *ti < cycles / f - 1e-9 {
            let row = nalgebra::Vector3::new((w * ti).sin(), (w * ti).cos(), 1.0);
            ata += row * row.transpose();
            atb += row * d(th, axis);
        }
    }
    let x = ata
        .lu()
        .solve(&atb)
        .unwrap_or_else(nalgebra::Vector3::zeros);
    let phase = x[1].atan2(x[0]);
    let mut undershoot = Vec::new();
    let mut peak = Vec::new();
    let quarter = 0.25 / f;
    let mut n = 0;
    loop {
        let tp = (2 * n + 1) as f64 * quarter;
        if tp + quarter > t_end + 1e-9 {
            break;
        }
        let s = if n % 2 == 0 { 1.0 } else { -1.0 };
        let extreme = t
            .iter()
            .zip(theta)
            .filter(|(ti, _)| (**ti - tp).abs() <= quarter)
            .map(|(_, th)| s * d(th, axis))
            .fold(f64::NEG_INFINITY, f64::max);
        peak.push(extreme);
        undershoot.push(amp - extreme);
        n += 1;
    }
    SineMetrics {
        max_error: max_in(&|_| true),
        lag_deg: -phase.to_degrees(),
        lag_ms: -phase / w * 1e3,
        fundamental: x[0].hypot(x[1]),
        undershoot,
        peak,
        max_abs,
        first_half_error: max_in(&|ti| ti < 0.5 / f - 1e-9),
        later_error: max_in(&|ti| ti >= 1.0 / f - 1e-9),
    }
}

/// The measures of series `key` of run `r` of experiment `e`.
pub fn metrics_of(e: &Experiment, r: &Run, key: &str) -> SineMetrics {
    sine_metrics(&e.t, &r.reference, &r.series(key).theta, r.axis)
}

/// The number of reference peaks followed by a plateau: a stuck interval (omega exactly 0) longer
/// than 4 ms starting within 50 ms of the peak (the stiction of section III.A).
pub fn plateaus_after_peaks(t: &[f64], stuck: &[bool]) -> (usize, usize) {
    let quarter = 0.25 / FREQUENCY;
    let t_end = t.last().copied().unwrap_or(0.0);
    let mut intervals = Vec::new();
    let mut start: Option<f64> = None;
    for (ti, s) in t.iter().zip(stuck) {
        match (*s, start) {
            (true, None) => start = Some(*ti),
            (false, Some(t0)) => {
                if ti - t0 > 4e-3 {
                    intervals.push(t0);
                }
                start = None;
            }
            _ => {}
        }
    }
    let mut peaks = 0;
    let mut with = 0;
    let mut n = 0;
    loop {
        let tp = (2 * n + 1) as f64 * quarter;
        if tp + quarter > t_end + 1e-9 {
            break;
        }
        peaks += 1;
        if intervals.iter().any(|t0| (t0 - tp).abs() <= 0.05) {
            with += 1;
        }
        n += 1;
    }
    (with, peaks)
}

/// One line of the comparison table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// What is compared.
    pub quantity: String,
    /// The paper's figure, quoted.
    pub paper: String,
    /// Where in the paper.
    pub source: &'static str,
    /// Our value (the number the table shows, in `unit`).
    pub value: f64,
    /// Unit and detail of our value.
    pub ours: String,
    /// Whether the paper's statement holds for us (None: no statement to test).
    pub holds: Option<bool>,
    /// Decimals of `value` in the table.
    pub decimals: usize,
}

impl Row {
    /// A row; `ours` is appended to the value printed with 2 decimals.
    pub fn new(
        quantity: impl Into<String>,
        paper: impl Into<String>,
        source: &'static str,
        value: f64,
        ours: impl Into<String>,
        holds: Option<bool>,
    ) -> Row {
        Row {
            quantity: quantity.into(),
            paper: paper.into(),
            source,
            value,
            ours: ours.into(),
            holds,
            decimals: 2,
        }
    }
    /// The same row printed with `n` decimals.
    pub fn decimals(self, n: usize) -> Row {
        Row {
            decimals: n,
            ..self
        }
    }
}

/// Whether `v` is "about" `x` (within x/2..3x/2).
pub fn about(v: f64, x: f64) -> bool {
    v >= 0.5 * x && v <= 1.5 * x
}

/// The table as markdown.
pub fn table(rows: &[Row]) -> String {
    let mut s =
        String::from("| quantity | paper | source | ours | holds? |\n|---|---|---|---|---|\n");
    for r in rows {
        let holds = match r.holds {
            Some(true) => "yes",
            Some(false) => "**no**",
            None => "-",
        };
        s.push_str(&format!(
            "| {} | {} | {} | {:.*} {} | {} |\n",
            r.quantity, r.paper, r.source, r.decimals, r.value, r.ours, holds
        ));
    }
    s
}

/// Writes `<out>/<name>.csv`, `<out>/<name>.png` and `<out>/<name>_table.md`, prints the table,
/// and with `--docs` copies the PNG to `docs/<name>.png`.
pub fn publish(e: &Experiment, rows: &[Row], cli: &Cli) -> Result<(), String> {
    std::fs::create_dir_all(&cli.out).map_err(|x| format!("{}: {x}", cli.out.display()))?;
    let csv = cli.out.join(format!("{}.csv", e.name));
    let mut w = std::io::BufWriter::new(
        std::fs::File::create(&csv).map_err(|x| format!("{}: {x}", csv.display()))?,
    );
    e.write_csv(&mut w).map_err(|x| x.to_string())?;
    w.flush().map_err(|x| x.to_string())?;
    let png = cli.out.join(format!("{}.png", e.name));
    e.plot(&png)?;
    let tab = table(rows);
    let md = cli.out.join(format!("{}_table.md", e.name));
    std::fs::write(&md, &tab).map_err(|x| format!("{}: {x}", md.display()))?;
    println!("{}\n\n{tab}", e.title);
    println!(
        "wrote {}, {}, {}",
        csv.display(),
        png.display(),
        md.display()
    );
    if cli.docs {
        let dst = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("docs")
            .join(format!("{}.png", e.name));
        std::fs::copy(&png, &dst).map_err(|x| format!("{}: {x}", dst.display()))?;
        println!("copied to {}", dst.display());
    }
    Ok(())
}

/// The rows common to the open-loop Figs. 4 and 5 for the driven axis: error, lag, undershoot,
/// cross-axis motion, and the zero-reference angles of simulation and prototype.
pub fn open_loop_rows(e: &Experiment, fig: &'static str) -> Vec<Row> {
    let r = &e.runs[0];
    let a = r.axis + 1;
    let ideal = metrics_of(e, r, "ideal");
    let proto = metrics_of(e, r, "proto");
    let src = fig;
    vec![
        Row::new(
            format!("max driven-angle error abs(theta{a} - ref), prototype conditions"),
            "< 5 deg",
            src,
            proto.max_error,
            "deg",
            Some(proto.max_error < 5.0),
        ),
        Row::new(
            format!("max driven-angle error abs(theta{a} - ref), ideal model"),
            "(not stated)",
            src,
            ideal.max_error,
            "deg",
            None,
        ),
        Row::new(
            format!("phase lag of theta{a} (fundamental), prototype conditions"),
            "visible (> 0)",
            src,
            proto.lag_ms,
            format!("ms ({:.2} deg of the cycle)", proto.lag_deg),
            Some(proto.lag_ms > 0.0),
        ),
        Row::new(
            format!(
                "undershoot at the reference peaks, prototype conditions (mean of {})",
                proto.undershoot.len()
            ),
            "consistently undershoots (> 0 at every peak)",
            src,
            proto.mean_undershoot(),
            format!(
                "deg (min {:.2}, max {:.2})",
                proto
                    .undershoot
                    .iter()
                    .cloned()
                    .fold(f64::INFINITY, f64::min),
                proto
                    .undershoot
                    .iter()
                    .cloned()
                    .fold(f64::NEG_INFINITY, f64::max)
            ),
            Some(proto.undershoot.iter().all(|u| *u > 0.0)),
        ),
        Row::new(
            "cross-axis motion: max abs(theta) of the zero-reference angles, prototype conditions",
            if r.axis == 0 {
                "approximately 4 deg"
            } else {
                "similar to Fig. 4 (approximately 4 deg)"
            },
            if r.axis == 0 {
                "III, Fig. 4"
            } else {
                "III.A, Fig. 5"
            },
            proto.cross_axis(r.axis),
            format!(
                "deg (theta1 {:.2}, theta2 {:.2}, theta3 {:.2})",
                proto.max_abs[0], proto.max_abs[1], proto.max_abs[2]
            ),
            Some(about(proto.cross_axis(r.axis), 4.0)),
        ),
        Row::new(
            "cross-axis motion, ideal model",
            "(not stated)",
            src,
            ideal.cross_axis(r.axis),
            "deg",
            None,
        ),
        match_row(e),
    ]
}

/// The rows only Fig. 4 has (section III.A): the simulated peak above the prototype's, and a
/// stiction plateau after each reversal.
pub fn fig4_rows(e: &Experiment) -> Vec<Row> {
    let r = &e.runs[0];
    let a = r.axis + 1;
    let ideal = metrics_of(e, r, "ideal");
    let proto = metrics_of(e, r, "proto");
    let mut rows = Vec::new();
    let diffs: Vec<f64> = ideal
        .peak
        .iter()
        .zip(&proto.peak)
        .map(|(i, p)| i - p)
        .collect();
    rows.push(Row::new(
        format!("simulated peak of theta{a} above the prototype's (mean over peaks)"),
        "simulated consistently higher (> 0 at every peak)",
        "III.A, Fig. 4",
        mean(&diffs),
        format!(
            "deg (min {:.2})",
            diffs.iter().cloned().fold(f64::INFINITY, f64::min)
        ),
        Some(diffs.iter().all(|d| *d > 0.0)),
    ));
    let (with, peaks) = plateaus_after_peaks(&e.t, &r.series("proto").stuck);
    rows.push(
        Row::new(
            "reference peaks followed by a stiction plateau, prototype conditions",
            "plateau after each reversal",
            "III.A, Fig. 4",
            with as f64,
            format!("of {peaks} peaks"),
            Some(peaks > 0 && with == peaks),
        )
        .decimals(0),
    );
    rows
}

/// Zero-reference angles of the ideal model against the prototype conditions (section III.A:
/// "theta1 and theta2 matching within at least 5 deg").
fn match_row(e: &Experiment) -> Row {
    let r = &e.runs[0];
    let worst = (0..3)
        .filter(|&i| i != r.axis)
        .map(|i| {
            r.series("ideal")
                .theta
                .iter()
                .zip(&r.series("proto").theta)
                .map(|(x, y)| (x[i] - y[i]).to_degrees().abs())
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max);
    Row::new(
        "zero-reference angles, simulation vs prototype: max difference",
        "match (within at least 5 deg)",
        "III.A, Figs. 4-5",
        worst,
        "deg",
        Some(worst < 5.0),
    )
}

/// Runs the open-loop experiment of Fig. 4 (`axis` 0) or Fig. 5 (`axis` 2): ideal model and
/// prototype conditions.
pub fn open_loop_experiment(
    name: &'static str,
    title: &str,
    axis: usize,
    cli: &Cli,
) -> Result<Experiment, String> {
    let (reference, ideal) = open_loop(&ideal_model(), axis, cli, "ideal", "ideal model")?;
    let (_, proto) = open_loop(
        &prototype_model(),
        axis,
        cli,
        "proto",
        &format!("prototype conditions (gravity, mu_s {MU_STATIC}, mu_k {MU_KINETIC})"),
    )?;
    Ok(Experiment {
        name,
        title: title.into(),
        t: times(cli),
        runs: vec![Run {
            axis,
            reference,
            series: vec![ideal, proto],
        }],
    })
}

/// Fig. 5's "the peak tracking error in theta3 is consistently overestimated in simulation by about
/// 3 deg" (section III.A): the mean undershoot at the peaks of the ideal model minus that of the
/// prototype conditions; holds when about 3 deg and positive at every peak.
pub fn overestimate_row(e: &Experiment) -> Row {
    let r = &e.runs[0];
    let ideal = metrics_of(e, r, "ideal");
    let proto = metrics_of(e, r, "proto");
    let diffs: Vec<f64> = ideal
        .undershoot
        .iter()
        .zip(&proto.undershoot)
        .map(|(i, p)| i - p)
        .collect();
    let m = mean(&diffs);
    Row::new(
        format!(
            "peak error of theta{} at the peaks, simulation minus prototype (mean over peaks)",
            r.axis + 1
        ),
        "simulation overestimates by about 3 deg",
        "III.A, Fig. 5",
        m,
        format!(
            "deg (min {:.2}, max {:.2})",
            diffs.iter().cloned().fold(f64::INFINITY, f64::min),
            diffs.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        ),
        Some(about(m, 3.0) && diffs.iter().all(|d| *d > 0.0)),
    )
}

/// Runs the visual-servo experiment of Fig. 6 (section III.B) for the driven `axis`: the servo on
/// the ideal model with an exact tracker (`ideal`), and under prototype conditions the open loop
/// (`proto_ol`), the servo with an exact tracker (`proto_servo_exact`) and the servo with the
/// paper's tracker noise (`proto_servo`), all with the tracker latency `cli.latency`.
pub fn servo_run(axis: usize, cli: &Cli) -> Result<Run, String> {
    let mut noisy = TrackerSpec::paper();
    noisy.latency = cli.latency;
    let mut exact = noisy;
    exact.position_error = 0.0;
    let proto = prototype_model();
    let ideal = servo(&ideal_model(), axis, exact, cli, true)?;
    let ol = servo(&proto, axis, noisy, cli, false)?;
    let sv_exact = servo(&proto, axis, exact, cli, true)?;
    let sv = servo(&proto, axis, noisy, cli, true)?;
    Ok(Run {
        axis,
        reference: ideal.iter().map(|s| s.theta_ref).collect(),
        // the noisy run first, so that the plot draws the others over it
        series: vec![
            loop_series(
                "proto_servo",
                "servo, prototype conditions, paper's tracker noise",
                &sv,
            ),
            loop_series("ideal", "servo, ideal model, exact tracker", &ideal),
            loop_series("proto_ol", "open loop, prototype conditions", &ol),
            loop_series(
                "proto_servo_exact",
                "servo, prototype conditions, exact tracker",
                &sv_exact,
            ),
        ],
    })
}

/// The rows of Fig. 6 for one run (section III.B).
pub fn servo_rows(e: &Experiment, r: &Run) -> Vec<Row> {
    let a = r.axis + 1;
    let ol = metrics_of(e, r, "proto_ol");
    let sv = metrics_of(e, r, "proto_servo");
    let sx = metrics_of(e, r, "proto_servo_exact");
    let src = "III.B, Fig. 6";
    let open = ol.cross_axis(r.axis);
    let mut rows = Vec::new();
    for (m, what) in [(&sv, "paper's tracker noise"), (&sx, "exact tracker")] {
        let peak = m.cross_axis(r.axis);
        // a ratio only where the open loop's peak is not round-off
        let ratio = if open > 1e-6 {
            format!(", ratio {:.2}", peak / open)
        } else {
            String::new()
        };
        rows.push(Row::new(
            format!(
                "theta{a} driven: peak abs(theta) of the zero-reference angles, servo ({what})"
            ),
            "halved vs open loop (ratio about 0.5 or less: <= 0.75)",
            src,
            peak,
            format!("deg vs open loop {open:.2e} deg{ratio}"),
            // no open-loop error to halve: the statement cannot be tested
            (open > 1e-6).then_some(peak <= 0.75 * open),
        ));
    }
    for (m, what) in [(&sv, "noise"), (&sx, "exact tracker")] {
        rows.push(Row::new(
            format!("theta{a} driven: driven-angle error in the first half cycle, servo ({what})"),
            "about 2 deg",
            src,
            m.first_half_error,
            "deg",
            Some(about(m.first_half_error, 2.0)),
        ));
    }
    rows.push(Row::new(
        format!("theta{a} driven: that first-half-cycle error below the open loop's peak error"),
        "smaller than the open-loop peak error",
        src,
        sv.first_half_error,
        format!("deg vs open loop {:.2} deg", ol.max_error),
        Some(sv.first_half_error < ol.max_error),
    ));
    for (m, what) in [(&sv, "noise"), (&sx, "exact tracker")] {
        rows.push(Row::new(
            format!("theta{a} driven: driven-angle error after the first cycle, servo ({what})"),
            "more accurate than open loop",
            src,
            m.later_error,
            format!("deg vs open loop {:.2} deg", ol.later_error),
            Some(m.later_error < ol.later_error),
        ));
    }
    rows
}

/// The table of an experiment, by its name: `fig4`, `fig5` or `fig6`.
pub fn rows(e: &Experiment) -> Vec<Row> {
    match e.name {
        "fig4" => {
            let mut rows = open_loop_rows(e, "III, Fig. 4");
            rows.extend(fig4_rows(e));
            rows
        }
        "fig5" => {
            let mut rows = open_loop_rows(e, "III.A, Fig. 5");
            rows.push(overestimate_row(e));
            rows
        }
        "fig6" => e.runs.iter().flat_map(|r| servo_rows(e, r)).collect(),
        other => panic!("no table for experiment {other}"),
    }
}

/// The visual-servo experiment of Fig. 6: theta1 driven, then theta3.
pub fn servo_experiment(cli: &Cli) -> Result<Experiment, String> {
    let runs = [0, 2]
        .into_iter()
        .map(|axis| servo_run(axis, cli))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Experiment {
        name: "fig6",
        title: format!(
            "Fig. 6: visual servoing (eq. 12), 20 deg sine at 0.5 Hz, tracker latency {} ms",
            cli.latency * 1e3
        ),
        t: times(cli),
        runs,
    })
}
