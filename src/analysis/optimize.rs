//! Tendon-layout design: a search over origin and insertion placements that maximises the
//! force-closure workspace connected to home (paper section II.C, eq. 8), where the paper changed
//! the layout by hand.
//!
//! A layout of N tendons is parametrised by spherical angles on the ball of radius r: origin n at
//! polar angle `op_n` from +x and azimuth `oa_n` (from +y towards +z), insertion n at `ip_n`, `ia_n`.
//! Constraints:
//! * origins on the socket side, `op_n` in `origin_polar` (default 92..170 deg, i.e. x < 0), and
//!   insertions on the ball's distal side, `ip_n` in `insertion_polar` (default 10..88 deg, x > 0),
//!   held by construction (reflection at the bounds);
//! * origin 1 keeps its azimuth, so the contract's frame (section 1: the x-y plane passes through
//!   the origin of tendon 1) is preserved;
//! * the layout is valid ([`Layout::new`]: no singularity at home) and has force closure at home;
//! * singularity margin at home `min sin(phi_n) >= min_singularity_margin` (section II.B);
//! * tension ratio at home `max t / min t <= max_tension_ratio` for the minimum-pretension
//!   distribution of eqs. 9-10 without load (how unevenly the pretension loads the tendons).
//!
//! Objective: the fraction of the mechanically available orientations (link axis tilted by at most
//! `max_tilt`, default 90 deg, any roll; Haar measure) that has force closure and is connected to
//! home, on a coarse rotation-vector grid ([`super::workspace::WorkspaceGrid`]); ties are broken by
//! the force-closure margin at home. An orientation counts only if its singularity margin is at
//! least `workspace_singularity_margin` (default 0.1) and its force-closure margin at least
//! `workspace_closure_margin` (default 0.05) too: without them the search exploits thin sheets of
//! marginal or lost closure that a coarse grid steps over (it found layouts with 93 % of the
//! tilt <= 90 deg set "connected" and a tilt cone of 4 deg). Without the tilt limit the search finds layouts with force
//! closure over nearly all of SO(3), poses the link cannot reach past the socket.
//!
//! Search: a (1 + lambda) evolution strategy with the one-fifth success rule for its step size,
//! started from the given layout, all random numbers drawn sequentially from a seeded generator
//! and the lambda candidates of a generation evaluated in parallel, so that a seed gives the same
//! result on any number of cores. Plus-selection never loses the incumbent, so a feasible start is
//! never made worse on the objective.

use super::error::AnalysisError;
use super::par::*;
use super::par::{no_progress, report, Progress};
use super::random::SplitMix64;
use super::workspace::WorkspaceGrid;
use crate::geometry::kinematics::singularity_margin;
use crate::statics::{closure_margin, force_closure, min_pretension, require_closure_at_home};
use crate::{Layout, Vec3};
use nalgebra::Rotation3;
use std::f64::consts::PI;

/// Options of [`optimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct OptimizeOptions {
    /// Generations of the evolution strategy.
    pub generations: usize,
    /// Candidates per generation (lambda).
    pub population: usize,
    /// Rotation-vector grid points per axis for the objective (odd).
    pub grid: usize,
    /// Seed of the random generator.
    pub seed: u64,
    /// Smallest singularity margin allowed at home (min sin(phi_n), section II.B).
    pub min_singularity_margin: f64,
    /// Largest ratio max t / min t of the pretension distribution at home (eqs. 9-10).
    pub max_tension_ratio: f64,
    /// Allowed polar angles of the origins from +x (rad), within (pi/2, pi).
    pub origin_polar: (f64, f64),
    /// Allowed polar angles of the insertions from +x (rad), within (0, pi/2).
    pub insertion_polar: (f64, f64),
    /// Initial step size (rad) of the angle perturbations.
    pub initial_step: f64,
    /// Mechanical tilt limit of the link (rad): the workspace counted is within it.
    pub max_tilt: f64,
    /// Singularity margin required at every orientation counted (min sin(phi_n), section II.B):
    /// poses where a tendon is nearly collinear with the centre have force closure only on paper.
    pub workspace_singularity_margin: f64,
    /// Force-closure margin required at every orientation counted ([`closure_margin`]): tensions
    /// summing to T must resist any torque up to `margin r T`. A positive margin also keeps thin
    /// sheets of marginal closure, which a coarse grid steps over, out of the objective.
    pub workspace_closure_margin: f64,
}

impl Default for OptimizeOptions {
    fn default() -> Self {
        OptimizeOptions {
            generations: 200,
            population: 16,
            grid: 41,
            seed: 1,
            min_singularity_margin: 0.25,
            max_tension_ratio: 3.0,
            origin_polar: (92f64.to_radians(), 170f64.to_radians()),
            insertion_polar: (10f64.to_radians(), 88f64.to_radians()),
            initial_step: 5f64.to_radians(),
            max_tilt: 90f64.to_radians(),
            workspace_singularity_margin: 0.1,
            workspace_closure_margin: 0.05,
        }
    }
}

impl OptimizeOptions {
    /// Checks the options; the error names the offending option by its `layout optimize` flag.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        if self.generations == 0 || self.generations > 100_000 {
            return Err(AnalysisError::option(
                "--generations",
                format!(
                    "--generations = {}: must be in 1..=100000",
                    self.generations
                ),
            ));
        }
        if self.population == 0 || self.population > 10_000 {
            return Err(AnalysisError::option(
                "--population",
                format!("--population = {}: must be in 1..=10000", self.population),
            ));
        }
        if self.grid < 9 || self.grid % 2 == 0 || self.grid > 301 {
            return Err(AnalysisError::option(
                "--grid",
                format!("--grid = {}: must be odd and in 9..=301", self.grid),
            ));
        }
        if !(self.min_singularity_margin.is_finite()
            && (0.0..1.0).contains(&self.min_singularity_margin))
        {
            return Err(AnalysisError::option(
                "--min-singularity-margin",
                format!(
                    "--min-singularity-margin = {}: must be in [0, 1)",
                    self.min_singularity_margin
                ),
            ));
        }
        if !(self.max_tension_ratio.is_finite() && self.max_tension_ratio >= 1.0) {
            return Err(AnalysisError::option(
                "--max-tension-ratio",
                format!(
                    "--max-tension-ratio = {}: must be finite and >= 1",
                    self.max_tension_ratio
                ),
            ));
        }
        let (a, b) = self.origin_polar;
        if !(a.is_finite() && b.is_finite() && a > PI / 2.0 && b < PI && a < b) {
            return Err(AnalysisError::option("--origin-polar", format!(
                "--origin-polar = {:.3}..{:.3} deg: must satisfy 90 < min < max < 180 (socket side)",
                a.to_degrees(),
                b.to_degrees()
            )));
        }
        let (a, b) = self.insertion_polar;
        if !(a.is_finite() && b.is_finite() && a > 0.0 && b < PI / 2.0 && a < b) {
            return Err(AnalysisError::option("--insertion-polar", format!(
                "--insertion-polar = {:.3}..{:.3} deg: must satisfy 0 < min < max < 90 (distal side)",
                a.to_degrees(),
                b.to_degrees()
            )));
        }
        if !(self.initial_step.is_finite() && self.initial_step > 0.0 && self.initial_step < PI) {
            return Err(AnalysisError::option(
                "initial step",
                format!(
                    "initial step = {} rad: must be in (0, pi)",
                    self.initial_step
                ),
            ));
        }
        if !(self.workspace_singularity_margin.is_finite()
            && (0.0..1.0).contains(&self.workspace_singularity_margin))
        {
            return Err(AnalysisError::option(
                "--workspace-singularity-margin",
                format!(
                    "--workspace-singularity-margin = {}: must be in [0, 1)",
                    self.workspace_singularity_margin
                ),
            ));
        }
        if !(self.workspace_closure_margin.is_finite()
            && (0.0..1.0).contains(&self.workspace_closure_margin))
        {
            return Err(AnalysisError::option(
                "--workspace-closure-margin",
                format!(
                    "--workspace-closure-margin = {}: must be in [0, 1)",
                    self.workspace_closure_margin
                ),
            ));
        }
        if !(self.max_tilt.is_finite() && self.max_tilt > 0.0 && self.max_tilt <= PI) {
            return Err(AnalysisError::option(
                "--max-tilt",
                format!(
                    "--max-tilt = {:.3} deg: must be in (0, 180]",
                    self.max_tilt.to_degrees()
                ),
            ));
        }
        Ok(())
    }
}

/// How a layout scores.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Evaluation {
    /// Fraction of the mechanically available orientations (tilt <= `max_tilt`, Haar measure) with
    /// force closure and connected to home, on the objective grid.
    pub objective: f64,
    /// Force-closure margin at home ([`closure_margin`]).
    pub closure_margin_home: f64,
    /// Singularity margin at home (min sin(phi_n)).
    pub singularity_margin_home: f64,
    /// max t / min t of the minimum-pretension distribution at home (infinite without closure).
    pub tension_ratio_home: f64,
    /// Whether every constraint holds.
    pub feasible: bool,
    /// The constraints that fail, in words.
    pub violations: Vec<String>,
}

fn polar_azimuth(p: &Vec3, r: f64) -> (f64, f64) {
    ((p.x / r).clamp(-1.0, 1.0).acos(), p.z.atan2(p.y))
}

fn point(r: f64, polar: f64, azimuth: f64) -> Vec3 {
    Vec3::new(
        r * polar.cos(),
        r * polar.sin() * azimuth.cos(),
        r * polar.sin() * azimuth.sin(),
    )
}

/// The angles `[op_1, oa_1, ip_1, ia_1, ...]` (rad) of a layout.
pub fn parameters(layout: &Layout) -> Vec<f64> {
    let r = layout.radius();
    layout
        .origins()
        .iter()
        .zip(layout.insertions())
        .flat_map(|(o, i)| {
            let (op, oa) = polar_azimuth(o, r);
            let (ip, ia) = polar_azimuth(i, r);
            [op, oa, ip, ia]
        })
        .collect()
}

/// The layout of radius `r` with angles `x` (see [`parameters`]).
pub fn layout_from(r: f64, x: &[f64]) -> Result<Layout, crate::LayoutError> {
    let origins = x.chunks(4).map(|c| point(r, c[0], c[1])).collect();
    let insertions = x.chunks(4).map(|c| point(r, c[2], c[3])).collect();
    let layout = Layout::new(r, origins, insertions)?;
    require_closure_at_home(&layout)?;
    Ok(layout)
}

/// Scores `layout` against the constraints and objective of `opts`.
pub fn evaluate(layout: &Layout, opts: &OptimizeOptions) -> Evaluation {
    let home = Rotation3::identity();
    let sing = singularity_margin(layout, &home);
    let ratio = match min_pretension(layout, &home, 1.0, &Vec3::zeros()) {
        Ok(t) => {
            let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = t.iter().copied().fold(0.0, f64::max);
            hi / lo
        }
        Err(_) => f64::INFINITY,
    };
    let mut violations = Vec::new();
    if sing < opts.min_singularity_margin {
        violations.push(format!(
            "singularity margin at home {sing:.4} < {:.4}",
            opts.min_singularity_margin
        ));
    }
    if ratio.is_nan() || ratio > opts.max_tension_ratio {
        violations.push(format!(
            "tension ratio at home {ratio:.4} > {:.4}",
            opts.max_tension_ratio
        ));
    }
    let r = layout.radius();
    let tol = 1e-9;
    for (n, (o, i)) in layout.origins().iter().zip(layout.insertions()).enumerate() {
        let (op, _) = polar_azimuth(o, r);
        let (ip, _) = polar_azimuth(i, r);
        if op < opts.origin_polar.0 - tol || op > opts.origin_polar.1 + tol {
            violations.push(format!(
                "origin {} at polar {:.2} deg outside {:.2}..{:.2} deg",
                n + 1,
                op.to_degrees(),
                opts.origin_polar.0.to_degrees(),
                opts.origin_polar.1.to_degrees()
            ));
        }
        if ip < opts.insertion_polar.0 - tol || ip > opts.insertion_polar.1 + tol {
            violations.push(format!(
                "insertion {} at polar {:.2} deg outside {:.2}..{:.2} deg",
                n + 1,
                ip.to_degrees(),
                opts.insertion_polar.0.to_degrees(),
                opts.insertion_polar.1.to_degrees()
            ));
        }
    }
    let s_ws = opts.workspace_singularity_margin;
    let m_ws = opts.workspace_closure_margin;
    let member = |rot: &Rotation3<f64>| {
        force_closure(layout, rot)
            && (s_ws == 0.0 || singularity_margin(layout, rot) >= s_ws)
            && (m_ws == 0.0 || closure_margin(layout, rot) >= m_ws)
    };
    let objective = WorkspaceGrid::sample_with(opts.grid, opts.max_tilt, &member, &no_progress)
        .map(|g| {
            let v = g.volumes();
            v.connected_fraction / v.available_fraction
        })
        .unwrap_or(0.0);
    Evaluation {
        objective,
        closure_margin_home: closure_margin(layout, &home),
        singularity_margin_home: sing,
        tension_ratio_home: ratio,
        feasible: violations.is_empty(),
        violations,
    }
}

/// `a` is better than `b`: feasibility first, then objective, then the closure margin at home.
fn better(a: &Evaluation, b: &Evaluation) -> bool {
    match (a.feasible, b.feasible) {
        (true, false) => true,
        (false, true) => false,
        _ => {
            a.objective > b.objective
                || (a.objective == b.objective && a.closure_margin_home > b.closure_margin_home)
        }
    }
}

/// Reflects `v` into `[lo, hi]`.
fn reflect(mut v: f64, lo: f64, hi: f64) -> f64 {
    for _ in 0..8 {
        if v < lo {
            v = 2.0 * lo - v;
        } else if v > hi {
            v = 2.0 * hi - v;
        } else {
            return v;
        }
    }
    v.clamp(lo, hi)
}

/// The result of [`optimize`].
#[derive(Debug, Clone)]
pub struct OptimizeResult {
    /// The best layout found.
    pub best: Layout,
    /// Its evaluation.
    pub best_eval: Evaluation,
    /// The starting layout's evaluation.
    pub start_eval: Evaluation,
    /// Best objective after each generation.
    pub history: Vec<f64>,
    /// Layouts evaluated (including invalid candidates).
    pub evaluations: usize,
    /// Candidates that were not valid layouts.
    pub invalid: usize,
}

/// Searches layouts with as many tendons as `start`, from `start`, under `opts`. Calls
/// `progress(1)` after every generation.
///
/// The start is the first incumbent even if it violates a constraint; candidates are then drawn
/// inside the polar ranges, and any feasible candidate replaces an infeasible incumbent. A feasible
/// start is only ever replaced by a feasible layout with a larger objective (or an equal objective
/// and a larger closure margin at home).
pub fn optimize(
    start: &Layout,
    opts: &OptimizeOptions,
    progress: Progress,
) -> Result<OptimizeResult, AnalysisError> {
    opts.validate()?;
    let r = start.radius();
    let mut x = parameters(start);
    let start_eval = evaluate(start, opts);
    let mut best = start.clone();
    let mut best_eval = start_eval.clone();
    let mut rng = SplitMix64::new(opts.seed);
    let mut sigma = opts.initial_step;
    let (sig_lo, sig_hi) = (0.2f64.to_radians(), 30f64.to_radians());
    let mut history = Vec::with_capacity(opts.generations);
    let mut evaluations = 1;
    let mut invalid = 0;
    for _ in 0..opts.generations {
        // all random numbers first, sequentially: reproducible whatever the thread count
        let candidates: Vec<Vec<f64>> = (0..opts.population)
            .map(|_| {
                let mut y = x.clone();
                for (p, v) in y.iter_mut().enumerate() {
                    if p == 1 {
                        continue; // origin 1 keeps its azimuth (frame convention)
                    }
                    *v += sigma * rng.normal();
                    match p % 4 {
                        0 => *v = reflect(*v, opts.origin_polar.0, opts.origin_polar.1),
                        2 => *v = reflect(*v, opts.insertion_polar.0, opts.insertion_polar.1),
                        _ => *v = (*v + PI).rem_euclid(2.0 * PI) - PI,
                    }
                }
                y
            })
            .collect();
        let scored: Vec<Option<(Layout, Evaluation, Vec<f64>)>> = candidates
            .into_par_iter()
            .map(|y| {
                let l = layout_from(r, &y).ok()?;
                let e = evaluate(&l, opts);
                Some((l, e, y))
            })
            .collect();
        evaluations += scored.len();
        invalid += scored.iter().filter(|c| c.is_none()).count();
        let mut improved = false;
        for (l, e, y) in scored.into_iter().flatten() {
            if better(&e, &best_eval) {
                best = l;
                best_eval = e;
                x = y;
                improved = true;
            }
        }
        sigma = if improved {
            (sigma * 1.5).min(sig_hi)
        } else {
            (sigma * 0.9).max(sig_lo)
        };
        history.push(best_eval.objective);
        report(progress, 1)?;
    }
    Ok(OptimizeResult {
        best,
        best_eval,
        start_eval,
        history,
        evaluations,
        invalid,
    })
}
