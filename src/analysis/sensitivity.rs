//! Sensitivity of the open-loop trajectory to errors in the tendon layout (paper section III:
//! "Errors in the supposed origin or insertion location of about 1 mm could dramatically affect the
//! trajectory of the joint, on the order of 20 deg").
//!
//! The controller believes the nominal layout: its command is the open-loop command of the nominal
//! model (eqs. 1-2, plus the minimum-pretension stretch of eqs. 9-10), computed once. The plant is
//! the same model with one point (origin `O_n` or insertion `I_n`) moved by `error` metres along the
//! sphere: `p' = r (p + error d) / |p + error d|` with `d` a unit tangent at `p`. The plant is
//! integrated with the command held over each communication step (eq. 7 generalised, as an FMU
//! importer does), and its orientation is compared with the nominal plant's under the same command,
//! so that the figure is the effect of the layout error alone (zero for zero error). The tangent
//! direction is searched for the largest error: `directions` evenly spaced directions, then a
//! golden-section refinement around the best of them.

use super::error::AnalysisError;
use super::par::*;
use crate::geometry::layout::Point;
use crate::model::ModelError;
use crate::scenario::{commands, Scenario, ScenarioError};
use crate::{Inputs, Layout, Model, Params, Vec3};
use std::f64::consts::PI;

/// Options of [`analyse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensitivityOptions {
    /// Displacement of each point (m), >= 0.
    pub error: f64,
    /// The open-loop run.
    pub scenario: Scenario,
    /// Evenly spaced tangent directions tried per point (>= 3).
    pub directions: usize,
    /// Simulations of the golden-section refinement after that (0 = none; 1 counts as 2).
    pub refine: usize,
    /// A tension above this (N) counts as an overload.
    pub t_max: f64,
}

impl Default for SensitivityOptions {
    fn default() -> Self {
        SensitivityOptions {
            error: 1e-3,
            scenario: Scenario::paper_sine(),
            directions: 8,
            refine: 6,
            t_max: 100.0,
        }
    }
}

impl SensitivityOptions {
    /// Checks the options; the error names the offending option.
    pub fn validate(&self, layout: &Layout) -> Result<(), AnalysisError> {
        if !(self.error.is_finite() && self.error >= 0.0) {
            return Err(AnalysisError::option(
                "--error",
                format!("--error = {} m: must be finite and >= 0", self.error),
            ));
        }
        if self.error >= layout.radius() {
            return Err(AnalysisError::option(
                "--error",
                format!(
                    "--error = {} m: must be smaller than the ball radius r = {} m",
                    self.error,
                    layout.radius()
                ),
            ));
        }
        if self.directions < 3 || self.directions > 360 {
            return Err(AnalysisError::option(
                "--directions",
                format!("--directions = {}: must be in 3..=360", self.directions),
            ));
        }
        if self.refine > 60 {
            return Err(AnalysisError::option(
                "--refine",
                format!("--refine = {}: must be <= 60", self.refine),
            ));
        }
        if !(self.t_max.is_finite() && self.t_max > 0.0) {
            return Err(AnalysisError::option(
                "--t-max",
                format!("--t-max = {} N: must be finite and > 0", self.t_max),
            ));
        }
        let sc = &self.scenario;
        if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.dt.is_finite() && sc.dt > 0.0) {
            return Err(AnalysisError::option(
                "--duration",
                format!(
                    "--duration = {} s and --dt = {} s: must be finite and > 0",
                    sc.duration, sc.dt
                ),
            ));
        }
        if sc.duration / sc.dt > 1e7 {
            return Err(AnalysisError::option(
                "--duration / --dt",
                "--duration / --dt: at most 1e7 steps".into(),
            ));
        }
        if !(sc.t_min.is_finite() && sc.t_min >= 0.0) {
            return Err(AnalysisError::option(
                "--t-min",
                format!("--t-min = {} N: must be finite and >= 0", sc.t_min),
            ));
        }
        Ok(())
    }
}

/// A run of the plant under the nominal command.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Orientation after each step.
    pub q: Vec<nalgebra::UnitQuaternion<f64>>,
    /// Smallest tension of each tendon over the run (N).
    pub min_tension: Vec<f64>,
    /// Largest tension of each tendon over the run (N).
    pub max_tension: Vec<f64>,
}

/// Runs `plant` under the precomputed `cmds` of `sc` from rest at the reference's initial pose.
pub fn run(plant: &Model, sc: &Scenario, cmds: &[Vec<f64>]) -> Result<Run, ScenarioError> {
    let n = plant.n_tendons();
    let mut state = plant.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(n);
    let mut out = Run {
        q: Vec::with_capacity(cmds.len()),
        min_tension: vec![f64::INFINITY; n],
        max_tension: vec![0.0; n],
    };
    for (k, h) in cmds.iter().enumerate() {
        inputs.h.copy_from_slice(h);
        plant
            .step(&mut state, sc.dt, &inputs)
            .map_err(|source| ScenarioError::Step {
                time: k as f64 * sc.dt,
                source,
            })?;
        let o = plant.outputs(&state, &inputs);
        for (i, t) in o.tensions.iter().enumerate() {
            out.min_tension[i] = out.min_tension[i].min(*t);
            out.max_tension[i] = out.max_tension[i].max(*t);
        }
        out.q.push(state.q);
    }
    Ok(out)
}

/// Two unit tangents at `p` (orthogonal to it and to each other), chosen deterministically.
pub fn tangent_basis(p: &Vec3) -> (Vec3, Vec3) {
    let n = p.normalize();
    let a = if n.x.abs() <= n.y.abs() && n.x.abs() <= n.z.abs() {
        Vec3::x()
    } else if n.y.abs() <= n.z.abs() {
        Vec3::y()
    } else {
        Vec3::z()
    };
    let e1 = n.cross(&a).normalize();
    let e2 = n.cross(&e1);
    (e1, e2)
}

/// `layout` with point `which` of tendon `tendon` (from 0) moved by `error` (m) along the unit
/// tangent `d` and put back on the sphere.
pub fn displaced(
    layout: &Layout,
    tendon: usize,
    which: Point,
    d: &Vec3,
    error: f64,
) -> Result<Layout, crate::LayoutError> {
    if error == 0.0 {
        return Ok(layout.clone()); // exactly the nominal layout, not a re-normalised copy
    }
    let r = layout.radius();
    let mut o = layout.origins().to_vec();
    let mut i = layout.insertions().to_vec();
    let p = match which {
        Point::Origin => &mut o[tendon],
        Point::Insertion => &mut i[tendon],
    };
    *p = (*p + d * error).normalize() * r;
    Layout::new(r, o, i)
}

/// The effect of one displaced point.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PointSensitivity {
    /// Tendon number, from 1.
    pub tendon: usize,
    /// `"origin"` (in F) or `"insertion"` (in M).
    pub point: &'static str,
    /// The worst tangent direction found (unit, in the point's frame).
    pub direction: [f64; 3],
    /// Largest rotation angle between the displaced and the nominal plant over the run (rad).
    pub max_error_rad: f64,
    /// RMS of that angle over the run (rad).
    pub rms_error_rad: f64,
    /// Largest rotation angle between the displaced plant and the reference (rad).
    pub max_tracking_error_rad: f64,
    /// Smallest tension of each tendon (N).
    pub min_tension: Vec<f64>,
    /// Largest tension of each tendon (N).
    pub max_tension: Vec<f64>,
    /// Tendons (from 1) that went slack (zero tension) at some step.
    pub slack: Vec<usize>,
    /// Of them, those that never went slack in the nominal run.
    pub newly_slack: Vec<usize>,
    /// Tendons (from 1) whose tension exceeded `t_max`.
    pub overloaded: Vec<usize>,
    /// The error of each of the evenly spaced directions tried (rad), in order of angle.
    pub direction_errors_rad: Vec<f64>,
}

/// The whole analysis.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SensitivityReport {
    /// The displacement (m).
    pub error_m: f64,
    /// Largest rotation angle between the nominal plant and the reference (rad): the open-loop
    /// tracking error without layout errors.
    pub nominal_tracking_error_rad: f64,
    /// Smallest tension of each tendon in the nominal run (N).
    pub nominal_min_tension: Vec<f64>,
    /// Largest tension of each tendon in the nominal run (N).
    pub nominal_max_tension: Vec<f64>,
    /// Tendons (from 1) that went slack in the nominal run.
    pub nominal_slack: Vec<usize>,
    /// One entry per tendon and point: origin 1, insertion 1, origin 2, ...
    pub points: Vec<PointSensitivity>,
    /// Index into `points` of the worst case.
    pub worst: usize,
    /// Simulations run.
    pub simulations: usize,
}

fn angle_error(
    a: &[nalgebra::UnitQuaternion<f64>],
    b: &[nalgebra::UnitQuaternion<f64>],
) -> (f64, f64) {
    let mut max: f64 = 0.0;
    let mut sq = 0.0;
    for (x, y) in a.iter().zip(b) {
        // equal orientations are 0 apart exactly (angle_to leaves a rounding residue ~1e-17)
        let e = if x == y { 0.0 } else { x.angle_to(y) };
        max = max.max(e);
        sq += e * e;
    }
    (max, (sq / a.len().max(1) as f64).sqrt())
}

/// The model of `params` with `layout` instead of its own.
fn with_layout(params: &Params, layout: Layout) -> Result<Model, ModelError> {
    Model::new(Params {
        layout,
        ..params.clone()
    })
}

/// Runs the sensitivity analysis of `nominal` (controller and reference plant) under `opts`, on all
/// cores. Calls `progress(1)` after every simulation.
pub fn analyse(
    nominal: &Model,
    opts: &SensitivityOptions,
    progress: super::par::Progress,
) -> Result<SensitivityReport, AnalysisError> {
    let layout = nominal.layout();
    opts.validate(layout)?;
    let sc = &opts.scenario;
    let cmds = commands(nominal, sc)?;
    let base =
        run(nominal, sc, &cmds).map_err(|e| AnalysisError::from(e).context("nominal run"))?;
    super::par::report(progress, 1)?;
    let reference: Vec<nalgebra::UnitQuaternion<f64>> = (0..cmds.len())
        .map(|k| {
            crate::geometry::rotation::quaternion_from_angles(
                sc.reference.theta((k + 1) as f64 * sc.dt),
            )
        })
        .collect();
    let nominal_tracking = angle_error(&base.q, &reference).0;
    let params = nominal.params();
    let n = layout.len();
    let jobs: Vec<(usize, Point)> = (0..n)
        .flat_map(|t| [(t, Point::Origin), (t, Point::Insertion)])
        .collect();
    let results: Vec<Result<(PointSensitivity, usize), AnalysisError>> = jobs
        .par_iter()
        .map(|&(tendon, which)| {
            let p = match which {
                Point::Origin => layout.origins()[tendon],
                Point::Insertion => layout.insertions()[tendon],
            };
            let (e1, e2) = tangent_basis(&p);
            let dir = |psi: f64| e1 * psi.cos() + e2 * psi.sin();
            let name = match which {
                Point::Origin => "origin",
                Point::Insertion => "insertion",
            };
            let context = || format!("tendon {} {name} displaced", tendon + 1);
            let eval = |psi: f64| -> Result<(f64, Run), AnalysisError> {
                let l = displaced(layout, tendon, which, &dir(psi), opts.error)
                    .map_err(|e| AnalysisError::from(e).context(context()))?;
                let plant = with_layout(params, l)
                    .map_err(|e| AnalysisError::from(e).context(context()))?;
                let r = run(&plant, sc, &cmds)
                    .map_err(|e| AnalysisError::from(e).context(context()))?;
                super::par::report(progress, 1)?;
                Ok((angle_error(&r.q, &base.q).0, r))
            };
            let k = opts.directions;
            let psis: Vec<f64> = (0..k).map(|i| 2.0 * PI * i as f64 / k as f64).collect();
            let first: Vec<(f64, Run)> = psis
                .par_iter()
                .map(|&psi| eval(psi))
                .collect::<Result<_, _>>()?;
            let errors: Vec<f64> = first.iter().map(|(e, _)| *e).collect();
            let ib = errors
                .iter()
                .enumerate()
                .fold(
                    (0, f64::NEG_INFINITY),
                    |a, (i, e)| if *e > a.1 { (i, *e) } else { a },
                )
                .0;
            let mut best_psi = psis[ib];
            let mut best_err = errors[ib];
            let mut best = first.into_iter().nth(ib).map(|x| x.1).expect("k >= 3");
            let mut sims = k;
            let mut keep = |e: f64, psi: f64, r: Run| {
                if e > best_err {
                    best_err = e;
                    best_psi = psi;
                    best = r;
                }
            };
            if opts.refine > 0 {
                // golden section on [psi_b - h, psi_b + h], h the spacing of the first directions
                let h = 2.0 * PI / k as f64;
                let g = (5f64.sqrt() - 1.0) / 2.0;
                let (mut a, mut b) = (psis[ib] - h, psis[ib] + h);
                let mut c = b - g * (b - a);
                let mut d = a + g * (b - a);
                let (mut fc, rc) = eval(c)?;
                let (mut fd, rd) = eval(d)?;
                keep(fc, c, rc);
                keep(fd, d, rd);
                sims += 2;
                for _ in 2..opts.refine {
                    if fc > fd {
                        b = d;
                        d = c;
                        fd = fc;
                        c = b - g * (b - a);
                        let (f, r) = eval(c)?;
                        fc = f;
                        keep(f, c, r);
                    } else {
                        a = c;
                        c = d;
                        fc = fd;
                        d = a + g * (b - a);
                        let (f, r) = eval(d)?;
                        fd = f;
                        keep(f, d, r);
                    }
                    sims += 1;
                }
            }
            let rms = angle_error(&best.q, &base.q).1;
            let tracking = angle_error(&best.q, &reference).0;
            let d = dir(best_psi);
            let slack: Vec<usize> = (0..n)
                .filter(|i| best.min_tension[*i] <= 0.0)
                .map(|i| i + 1)
                .collect();
            let newly_slack = slack
                .iter()
                .copied()
                .filter(|i| base.min_tension[i - 1] > 0.0)
                .collect();
            let overloaded = (0..n)
                .filter(|i| best.max_tension[*i] > opts.t_max)
                .map(|i| i + 1)
                .collect();
            Ok((
                PointSensitivity {
                    tendon: tendon + 1,
                    point: name,
                    direction: [d.x, d.y, d.z],
                    max_error_rad: best_err,
                    rms_error_rad: rms,
                    max_tracking_error_rad: tracking,
                    min_tension: best.min_tension,
                    max_tension: best.max_tension,
                    slack,
                    newly_slack,
                    overloaded,
                    direction_errors_rad: errors,
                },
                sims,
            ))
        })
        .collect();
    let mut points = Vec::with_capacity(results.len());
    let mut simulations = 1;
    for r in results {
        let (p, s) = r?;
        simulations += s;
        points.push(p);
    }
    let worst = points
        .iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |a, (i, p)| {
            if p.max_error_rad > a.1 {
                (i, p.max_error_rad)
            } else {
                a
            }
        })
        .0;
    let nominal_slack = (0..n)
        .filter(|i| base.min_tension[*i] <= 0.0)
        .map(|i| i + 1)
        .collect();
    Ok(SensitivityReport {
        error_m: opts.error,
        nominal_slack,
        nominal_tracking_error_rad: nominal_tracking,
        nominal_min_tension: base.min_tension,
        nominal_max_tension: base.max_tension,
        points,
        worst,
        simulations,
    })
}

/// The largest error (rad, as [`analyse`] measures it) of one point displaced along a given
/// direction `d` (m, need not be tangent: its tangent part is used, normalised).
pub fn error_along(
    nominal: &Model,
    opts: &SensitivityOptions,
    tendon: usize,
    which: Point,
    d: &Vec3,
) -> Result<f64, AnalysisError> {
    let layout = nominal.layout();
    opts.validate(layout)?;
    let p = match which {
        Point::Origin => layout.origins()[tendon],
        Point::Insertion => layout.insertions()[tendon],
    };
    let n = p.normalize();
    let t = d - n * n.dot(d);
    if t.norm() < 1e-12 {
        return Err(AnalysisError::option(
            "direction",
            "direction is normal to the sphere at that point".into(),
        ));
    }
    let t = t.normalize();
    let sc = &opts.scenario;
    let cmds = commands(nominal, sc)?;
    let base = run(nominal, sc, &cmds)?;
    let l = displaced(layout, tendon, which, &t, opts.error)?;
    let plant = with_layout(nominal.params(), l)?;
    let r = run(&plant, sc, &cmds)?;
    Ok(angle_error(&r.q, &base.q).0)
}

/// `layout` with every origin and every insertion moved by `error` (m) along a random tangent
/// direction of its own (uniform in angle on the tangent plane, [`tangent_basis`]) and put back on
/// the sphere. The angles are drawn in the order origin 1, insertion 1, origin 2, ... from a
/// [`SplitMix64`](super::random::SplitMix64) seeded with `seed`: a seed gives the same layout on
/// every machine.
pub fn perturbed(layout: &Layout, error: f64, seed: u64) -> Result<Layout, crate::LayoutError> {
    let mut rng = super::random::SplitMix64::new(seed);
    let mut out = layout.clone();
    for tendon in 0..layout.len() {
        for which in [Point::Origin, Point::Insertion] {
            let p = match which {
                Point::Origin => out.origins()[tendon],
                Point::Insertion => out.insertions()[tendon],
            };
            let (e1, e2) = tangent_basis(&p);
            let psi = 2.0 * PI * rng.uniform();
            out = displaced(
                &out,
                tendon,
                which,
                &(e1 * psi.cos() + e2 * psi.sin()),
                error,
            )?;
        }
    }
    Ok(out)
}

/// One plant of a Monte Carlo over layout errors ([`MonteCarlo::sample`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MonteCarloSample {
    /// The seed of the perturbed layout ([`perturbed`]).
    pub seed: u64,
    /// Largest rotation angle between the perturbed and the nominal plant over the run (rad).
    pub max_error_rad: f64,
    /// RMS of that angle over the run (rad).
    pub rms_error_rad: f64,
    /// Smallest tension of any tendon over the run (N).
    pub min_tension: f64,
    /// Largest tension of any tendon over the run (N).
    pub max_tension: f64,
}

/// A Monte Carlo over layout errors (section III's "about 1 mm"): plants whose every origin and
/// insertion is off by `opts.error` in a random direction ([`perturbed`]), each driven by the
/// nominal model's open-loop commands of `opts.scenario` and compared with the nominal plant. The
/// commands and the nominal run are computed once, by [`MonteCarlo::new`]; each
/// [`MonteCarlo::sample`] is one independent simulation, a pure function of its seed, so samples
/// can be computed in any order, on any machine, with the same results.
#[derive(Debug, Clone)]
pub struct MonteCarlo {
    nominal: Model,
    opts: SensitivityOptions,
    cmds: Vec<Vec<f64>>,
    base: Run,
}

impl MonteCarlo {
    /// Checks `opts` and runs the nominal plant.
    pub fn new(nominal: &Model, opts: &SensitivityOptions) -> Result<MonteCarlo, AnalysisError> {
        opts.validate(nominal.layout())?;
        let cmds = commands(nominal, &opts.scenario)?;
        let base = run(nominal, &opts.scenario, &cmds)
            .map_err(|e| AnalysisError::from(e).context("nominal run"))?;
        Ok(MonteCarlo {
            nominal: nominal.clone(),
            opts: *opts,
            cmds,
            base,
        })
    }

    /// The options.
    pub fn options(&self) -> &SensitivityOptions {
        &self.opts
    }

    /// The plant of layout `perturbed(nominal layout, opts.error, seed)`, run and compared with the
    /// nominal plant.
    pub fn sample(&self, seed: u64) -> Result<MonteCarloSample, AnalysisError> {
        let context = || format!("layout of seed {seed}");
        let layout = perturbed(self.nominal.layout(), self.opts.error, seed)
            .map_err(|e| AnalysisError::from(e).context(context()))?;
        let plant = with_layout(self.nominal.params(), layout)
            .map_err(|e| AnalysisError::from(e).context(context()))?;
        let r = run(&plant, &self.opts.scenario, &self.cmds)
            .map_err(|e| AnalysisError::from(e).context(context()))?;
        let (max_error_rad, rms_error_rad) = angle_error(&r.q, &self.base.q);
        Ok(MonteCarloSample {
            seed,
            max_error_rad,
            rms_error_rad,
            min_tension: r.min_tension.iter().copied().fold(f64::INFINITY, f64::min),
            max_tension: r.max_tension.iter().copied().fold(0.0, f64::max),
        })
    }
}
