//! The fit: nonlinear least squares of the simulated against the measured joint angles, through
//! the dynamics the FMU runs ([`predict`](super::predict): eq. 7 through [`Model::step`](crate::Model::step)), by
//! the Levenberg-Marquardt method (the `levenberg-marquardt` crate, a MINPACK port over nalgebra),
//! with forward-difference Jacobians (on all cores with the feature `parallel`).
//!
//! * **Residuals.** For each frame and angle, `(theta_measured - theta_predicted) / sigma` with the
//!   tracker's standard deviation of that angle, through Huber's loss (`k` sigmas: quadratic within,
//!   linear beyond, so an outlier pulls with a bounded force): the residual handed to the solver is
//!   `sign(r) sqrt(2 rho(r))`, whose squares sum to the loss. Dropouts are frames that are absent.
//! * **Prior.** Each fit coordinate `z` (see [`super::unknowns`]) also has the residual
//!   `z / PRIOR_SIGMA`: a weak prior (3 prior ranges) that holds what the data cannot see near the
//!   nominal value instead of letting it drift, and leaves what the data sees alone.
//! * **Standard errors** from the data's Jacobian at the optimum and the prior, the posterior's
//!   `cov = (J^T J / s^2 + I / PRIOR_SIGMA^2)^-1` (in prior ranges), `s^2` the residual variance
//!   per degree of freedom, through the singular value decomposition of J. The data alone's,
//!   `s^2 (J^T J)^+`, is reported beside it ([`Estimate::data_relative_error`]): an estimate that
//!   moves by a thousandth of a combination the data leave free (EA with `m c`, say) has a huge
//!   one, although the prior holds that combination within a few prior ranges.
//! * **Identifiability.** Each right singular vector is a combination of unknowns whose standard
//!   error by the data alone is `s / sigma_k` (in prior ranges). A combination is undetermined
//!   when that exceeds [`UNDETERMINED`], and is named in words; each unknown whose own
//!   (posterior) standard error exceeds it is reported undetermined (value `None`).

use super::error::CalibrationError;
use super::recording::{angle_errors, predict_seen_with, Integration, Recording};
use super::rig::RigParams;
use super::unknowns::{apply, gauged, points_rotation, Tracked, Unknown, POINT_SCALE};
use crate::control::tracker::TrackerSpec;
use crate::{FixedPlan, Method};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{storage::Owned, DMatrix, DVector, Dyn};
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// The prior's standard deviation, in prior ranges.
pub const PRIOR_SIGMA: f64 = 3.0;
/// A combination (or an unknown) whose standard error exceeds this many prior ranges is
/// undetermined by the recording.
pub const UNDETERMINED: f64 = 0.3;
/// The forward-difference step of the solver's Jacobians, in prior ranges.
const FD_STEP: f64 = 1e-3;
/// The central-difference step of the Jacobian the standard errors and the identifiability
/// analysis are drawn from, in prior ranges. It is 10x the solver's so that the integrator's
/// adaptive-step noise (about its tolerance, and not smooth in the parameters) is divided by a
/// 10x larger step: with the solver's step, that noise alone adds singular values of a few
/// (prior ranges) to combinations the data does not determine, and they would pass as determined.
const ANALYSIS_STEP: f64 = 1e-2;
/// The analysis Jacobian's integrator tolerance, as a fraction of the fit's: the adaptive steps'
/// noise is about the tolerance, and it adds to every column of a finite-difference Jacobian a
/// random part that grows with the number of residuals as the data's own columns do. On a
/// recording of 8,000 frames, a fit at rtol 1e-3 with this Jacobian at 1e-5 called EA determined
/// (1,866 +/- 171 N, the truth 4,200 N) and an offset 76 standard errors from its truth; at
/// 1e-4 and 1e-6 both were undetermined, as they are.
pub const ANALYSIS_RTOL_FACTOR: f64 = 1e-3;
/// How the solver's simulations integrate by default: exponential steps of at most 1 ms (one a
/// hold of the rig's 1 ms commands), the linearisation formed every 20 steps. At 10 ms a step
/// (a 100 Hz rig's holds, one step each) the predictions were 7e-5 rad off and the finite
/// differences of EA and B 3-4 % off. On the 60 s `excite` of seed 3's truth, its predictions
/// were within 1.7e-8 rad of DOPRI5's at rtol 1e-10 and its finite differences within 1e-4 of
/// theirs, for about a quarter of the time DOPRI5 takes at the fit's rtol 1e-4 (stability limits
/// it to 5 steps a 1 ms hold there); with the error-controlled exponential method (Auto at rtol
/// 1e-5) the finite differences of EA and B were 40-60 % off, because its steps and
/// linearisations are chosen by an error estimate that moves with the parameters.
pub const FIT_INTEGRATION: Integration = Integration::Fixed(FixedPlan::new(20, 1e-3));
/// The weight of a gauge row (a component of the points' best-fit rotation, in prior ranges of a
/// point over the radius): the gauge is a constraint, held a thousand times tighter than the
/// prior ranges, and its rows stay in the analysis so that the directions it fixes are not
/// reported undetermined.
const GAUGE_WEIGHT: f64 = 1e3;
/// The whitened residual of a trial point the model refuses (the trust region then shrinks).
const REFUSED: f64 = 1e3;

/// Options of [`calibrate`].
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// What to fit (default: [`Unknown::all`], friction when the nominal model has it on).
    pub unknowns: Vec<Unknown>,
    /// Standard deviation of each measured angle (rad).
    pub sigma: [f64; 3],
    /// Huber's threshold (in sigmas); infinity = plain least squares.
    pub huber: f64,
    /// At most this many evaluations of the residuals (Jacobian columns included).
    pub max_evaluations: usize,
    /// How the solver's simulations integrate (default: [`FIT_INTEGRATION`]).
    pub integration: Integration,
    /// The relative tolerance of the simulations integrated by the model's own integrator (the
    /// nominal's absolute tolerance and method stay, with DOPRI5 for `Auto`): the solver's, with
    /// [`Integration::Model`], and at a thousandth of it ([`ANALYSIS_RTOL_FACTOR`]) always those
    /// of the residual after the fit and of the Jacobian of the standard errors.
    pub rtol: f64,
    /// The solver stops when an iteration lowers the loss by less than this fraction.
    pub ftol: f64,
}

impl FitOptions {
    /// The defaults for `nominal`: every unknown, the paper's tracker noise, Huber at 2 sigma.
    pub fn for_rig(nominal: &RigParams) -> FitOptions {
        FitOptions {
            unknowns: Unknown::all(nominal.params.layout.len(), nominal.params.friction.is_on()),
            sigma: TrackerSpec::paper().angle_sigmas(),
            huber: 2.0,
            max_evaluations: 2000,
            integration: FIT_INTEGRATION,
            rtol: 1e-4,
            ftol: 1e-5,
        }
    }

    /// Keeps the unknowns `names` name at their nominal values: `points`, `offsets`, `friction`,
    /// `mc`, or one unknown's name (`EA`, `B`, `O1.e2`, `h0_3`, ...). A name that fixes nothing,
    /// or fixing everything, is refused (option `--fix`).
    pub fn fix(&mut self, names: &[String]) -> Result<(), CalibrationError> {
        for name in names {
            let before = self.unknowns.len();
            self.unknowns.retain(|u| !u.fixed_by(name));
            if self.unknowns.len() == before {
                return Err(CalibrationError::option(
                    "--fix",
                    format!("{name}: no such unknown (points, offsets, EA, B, friction, mc, or a name such as O1.e2)"),
                ));
            }
        }
        if self.unknowns.is_empty() {
            return Err(CalibrationError::option("--fix", "nothing is left to fit"));
        }
        Ok(())
    }
}

/// One unknown's estimate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Estimate {
    /// Short name (`O1.e1`, `EA`, ...).
    pub name: String,
    /// Unit of `nominal`, `value` and `standard_error`.
    pub unit: &'static str,
    /// The nominal value.
    pub nominal: f64,
    /// The estimate; `None` when the recording does not determine it.
    pub value: Option<f64>,
    /// Its standard error; `None` with `value`.
    pub standard_error: Option<f64>,
    /// The standard error in prior ranges (what [`UNDETERMINED`] bounds): the posterior's, of
    /// the data and the prior together, so that it counts how far the unknowns the data leave
    /// free may plausibly lie (the prior's 3 prior ranges), not how far they could go unbounded.
    pub relative_error: f64,
    /// The standard error of the data alone, in prior ranges: infinite (in practice, tens to
    /// hundreds) when the estimate moves with a combination the data do not determine.
    pub data_relative_error: f64,
}

/// A combination of unknowns the recording does not determine.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Combination {
    /// Its standard error, in prior ranges.
    pub relative_error: f64,
    /// The unknowns that make it up (weight >= 0.2 in the unit combination), heaviest first.
    pub terms: Vec<(String, f64)>,
    /// The same in words.
    pub words: String,
    /// The whole unit combination: one weight per unknown, in the order of
    /// [`FitOptions::unknowns`], each in that unknown's prior ranges (a right singular vector of
    /// the whitened Jacobian).
    pub vector: Vec<f64>,
}

/// The result of [`calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationReport {
    /// The calibrated rig (undetermined unknowns held near nominal by the prior).
    pub rig: RigParams,
    /// Each unknown's estimate.
    pub estimates: Vec<Estimate>,
    /// The combinations the recording does not determine, weakest first.
    pub undetermined: Vec<Combination>,
    /// The singular values of the whitened Jacobian (prior ranges), largest first.
    pub singular_values: Vec<f64>,
    /// RMS of measured minus predicted, per angle, with the nominal parameters (deg).
    pub residual_before_deg: [f64; 3],
    /// The same with the calibrated parameters (deg).
    pub residual_after_deg: [f64; 3],
    /// Frames used.
    pub frames: usize,
    /// Samples the recording skipped (non-finite).
    pub skipped: usize,
    /// Residuals beyond Huber's threshold at the optimum (outliers, down-weighted).
    pub outliers: usize,
    /// Evaluations of the residuals.
    pub evaluations: usize,
    /// Trial points the model refused (the solver stepped back from them).
    pub refused_trials: usize,
    /// Why the solver stopped.
    pub termination: String,
    /// The gauge this calibration fixes.
    pub gauge: String,
}

/// What the report says of the gauge when the registration is not fitted.
pub const GAUGE: &str = "the tracker's base body is F and its end-effector body is M (registration fixed at the identity): a rotation of either frame is otherwise the same as a rotation of every origin (and gravity) or every insertion (and c)";

/// What the report says of the gauge of `unknowns`.
fn gauge_words(unknowns: &[Unknown], gauge: &[Tracked]) -> String {
    let fitted = |f: Tracked| {
        unknowns
            .iter()
            .any(|u| matches!(u, Unknown::Registration { frame, .. } if *frame == f))
    };
    if !fitted(Tracked::Base) && !fitted(Tracked::Marker) {
        return GAUGE.into();
    }
    let part = |f: Tracked, held: &str, points: &str| {
        if gauge.contains(&f) {
            format!("the {points}' best-fit rotation from their nominal positions is held at the identity and the tracker's {held} registration is fitted")
        } else if fitted(f) {
            format!("the tracker's {held} registration is fitted, and the {points} or offsets held fixed set its gauge")
        } else {
            format!("the tracker's {held} registration is held at its nominal value")
        }
    };
    format!(
        "{}; {} (a rotation of a registration is otherwise the same as the opposite rotation of its points, with gravity or c, the offsets taking up the rest lengths)",
        part(Tracked::Base, "base", "origins"),
        part(Tracked::Marker, "marker", "insertions")
    )
}

struct Problem<'a> {
    rec: &'a Recording,
    nominal: &'a RigParams,
    unknowns: &'a [Unknown],
    /// The registrations whose gauge is held on the points ([`gauged`]).
    gauge: Vec<Tracked>,
    times: Vec<f64>,
    sigma: [f64; 3],
    huber: f64,
    /// How the simulations integrate, and the tolerance of [`Integration::Model`]'s.
    integration: Integration,
    rtol: f64,
    z: DVector<f64>,
    /// The rows at `z` before Huber's loss ([`Problem::rows_at`]).
    raw: Option<DVector<f64>>,
    r: DVector<f64>,
    refused: AtomicUsize,
    evaluations: AtomicUsize,
}

impl<'a> Problem<'a> {
    /// The problem of fitting `opts.unknowns` of `nominal` to `rec`, at the fit coordinates `z`.
    fn new(
        rec: &'a Recording,
        nominal: &'a RigParams,
        opts: &'a FitOptions,
        z: &[f64],
    ) -> Problem<'a> {
        let mut problem = Problem {
            rec,
            nominal,
            unknowns: &opts.unknowns,
            gauge: gauged(&opts.unknowns, nominal.params.layout.len()),
            times: rec.usable_frames().iter().map(|f| f.t).collect(),
            sigma: opts.sigma,
            huber: opts.huber,
            integration: opts.integration,
            rtol: opts.rtol,
            z: DVector::zeros(z.len()),
            raw: None,
            r: DVector::zeros(0),
            refused: AtomicUsize::new(0),
            evaluations: AtomicUsize::new(0),
        };
        problem.set_params(&DVector::from_column_slice(z));
        problem
    }

    /// Measured minus predicted angles (rad) with the fit coordinates `z`.
    fn raw(&self, z: &[f64]) -> Result<Vec<[f64; 3]>, CalibrationError> {
        self.errors(&apply(self.nominal, self.unknowns, z)?)
    }

    /// Measured minus predicted angles (rad) of `rig`, simulated as `self.integration` says.
    fn errors(&self, rig: &RigParams) -> Result<Vec<[f64; 3]>, CalibrationError> {
        self.evaluations.fetch_add(1, Relaxed);
        let mut rig = rig.clone();
        rig.params.tolerance.rtol = self.rtol;
        if rig.params.tolerance.method == Method::Auto {
            // Auto would take the exponential method for the held calls at the fit's rtol,
            // whose steps and linearisations an error estimate chooses, so its predictions are
            // not smooth in the parameters (FIT_INTEGRATION); DOPRI5's steps are set by its
            // stability there
            rig.params.tolerance.method = Method::Dopri5;
        }
        let poses = predict_seen_with(&rig, &self.rec.commands, &self.times, self.integration)?;
        Ok(angle_errors(self.rec.usable_frames(), &poses))
    }

    /// Rows of the data and the gauge (those the analysis keeps; the prior's follow).
    fn constrained_rows(&self) -> usize {
        3 * self.times.len() + 3 * self.gauge.len()
    }

    /// The gauge's rows of `rig`: each gauged frame's points' best-fit rotation, weighted.
    fn gauge_rows(&self, rig: &RigParams) -> Vec<f64> {
        let scale = GAUGE_WEIGHT * rig.params.layout.radius() / POINT_SCALE;
        self.gauge
            .iter()
            .flat_map(|&f| {
                let w = points_rotation(rig, self.nominal, f) * scale;
                [w.x, w.y, w.z]
            })
            .collect()
    }

    /// The rows before Huber's loss: the whitened data, the gauge and the prior (`None` when
    /// the model refuses `z`).
    fn rows_at(&self, z: &[f64]) -> Option<DVector<f64>> {
        let rows = apply(self.nominal, self.unknowns, z)
            .and_then(|rig| Ok((self.errors(&rig)?, self.gauge_rows(&rig))));
        let Ok((d, g)) = rows else {
            self.refused.fetch_add(1, Relaxed);
            return None;
        };
        let mut r = DVector::zeros(self.constrained_rows() + z.len());
        for (j, dj) in d.iter().enumerate() {
            for i in 0..3 {
                r[3 * j + i] = dj[i] / self.sigma[i];
            }
        }
        let data = 3 * self.times.len();
        for (k, gk) in g.iter().enumerate() {
            r[data + k] = *gk;
        }
        for (k, zk) in z.iter().enumerate() {
            r[self.constrained_rows() + k] = zk / PRIOR_SIGMA;
        }
        Some(r)
    }

    /// The solver's residuals of the rows `raw` ([`Problem::rows_at`]): the data's through
    /// Huber's loss; a refused trial's all [`REFUSED`].
    fn residuals_of(&self, raw: Option<&DVector<f64>>) -> DVector<f64> {
        let m = self.constrained_rows() + self.z.len();
        let Some(raw) = raw else {
            return DVector::from_element(m, REFUSED);
        };
        let data = 3 * self.times.len();
        let mut r = raw.clone();
        for x in r.rows_mut(0, data).iter_mut() {
            *x = huber(*x, self.huber);
        }
        r
    }
}

/// `sign(r) sqrt(2 rho(r))` of Huber's loss with threshold `k`.
fn huber(r: f64, k: f64) -> f64 {
    if r.abs() <= k {
        r
    } else {
        r.signum() * (2.0 * k * r.abs() - k * k).sqrt()
    }
}

/// The derivative of [`huber`] in `r`.
fn huber_slope(r: f64, k: f64) -> f64 {
    if r.abs() <= k {
        1.0
    } else {
        k / (2.0 * k * r.abs() - k * k).sqrt()
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, z: &DVector<f64>) {
        self.z.copy_from(z);
        self.raw = self.rows_at(z.as_slice());
        self.r = self.residuals_of(self.raw.as_ref());
    }
    fn params(&self) -> DVector<f64> {
        self.z.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.r.clone())
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        Some(self.differences(FD_STEP, false))
    }
}

impl Problem<'_> {
    /// The Jacobian of the residuals by forward (or central) differences of `step`: of the
    /// rows before Huber's loss, times the loss's slope at `z` (the chain rule). Differences of
    /// the rows after the loss would carry its curvature: forward ones of 1e-3 prior ranges,
    /// through the residuals beyond the threshold, turned the gradient's component towards a
    /// recording's truth from -50 to +62, and the solver stopped 42 (in half the squared
    /// residuals) above the truth's minimum (docs/calibration.md, "Where the solver stopped").
    fn differences(&self, step: f64, central: bool) -> DMatrix<f64> {
        let n = self.z.len();
        let m = self.constrained_rows() + n;
        let Some(raw) = &self.raw else {
            return DMatrix::zeros(m, n);
        };
        let column = |k: usize| {
            let mut z = self.z.clone();
            z[k] += step;
            let Some(plus) = self.rows_at(z.as_slice()) else {
                return DVector::from_element(m, REFUSED / step);
            };
            if central {
                z[k] -= 2.0 * step;
                match self.rows_at(z.as_slice()) {
                    Some(minus) => (plus - minus) / (2.0 * step),
                    None => DVector::from_element(m, REFUSED / step),
                }
            } else {
                (plus - raw) / step
            }
        };
        #[cfg(feature = "parallel")]
        let cols: Vec<DVector<f64>> = {
            use rayon::prelude::*;
            (0..n).into_par_iter().map(column).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let cols: Vec<DVector<f64>> = (0..n).map(column).collect();
        let mut j = DMatrix::from_columns(&cols);
        for i in 0..3 * self.times.len() {
            let slope = huber_slope(raw[i], self.huber);
            j.row_mut(i).scale_mut(slope);
        }
        j
    }
}

fn rms_deg(d: &[[f64; 3]]) -> [f64; 3] {
    let mut out = [0.0; 3];
    for (i, o) in out.iter_mut().enumerate() {
        let s: f64 = d.iter().map(|x| x[i] * x[i]).sum();
        *o = (s / d.len().max(1) as f64).sqrt().to_degrees();
    }
    out
}

/// Calibrates `nominal` to `rec`: see the module's documentation.
pub fn calibrate(
    rec: &Recording,
    nominal: &RigParams,
    opts: &FitOptions,
) -> Result<CalibrationReport, CalibrationError> {
    nominal.model()?;
    if rec.n_tendons() != nominal.params.layout.len() {
        return Err(CalibrationError::option(
            "recording",
            format!(
                "{} actuators, the params have {} tendons",
                rec.n_tendons(),
                nominal.params.layout.len()
            ),
        ));
    }
    super::recording::check_sigmas(&opts.sigma)?;
    // EA and B are fitted as factors on the nominal's (log scale): a nominal of 0 has none
    let p = &nominal.params;
    for (unknown, value, name) in [
        (Unknown::Stiffness, p.ea, "EA"),
        (Unknown::Damping, p.damping.x, "damping[0] (B_x)"),
    ] {
        if opts.unknowns.contains(&unknown) && !(value.is_finite() && value > 0.0) {
            return Err(CalibrationError::option(
                name,
                format!(
                    "{value}: the fit scales the nominal {}, which must be > 0: start from a nominal > 0, or --fix {}",
                    unknown.name(),
                    unknown.name()
                ),
            ));
        }
    }
    if opts.huber.is_nan() || opts.huber <= 0.0 {
        return Err(CalibrationError::option(
            "huber",
            format!("{}: must be > 0 sigmas", opts.huber),
        ));
    }
    let frames = rec.usable_frames();
    let n = opts.unknowns.len();
    if frames.len() * 3 < n + 1 {
        return Err(CalibrationError::option(
            "recording",
            format!(
                "{} frames within the commands' span: too few for {n} unknowns",
                frames.len()
            ),
        ));
    }
    let z0: Vec<f64> = opts
        .unknowns
        .iter()
        .map(|u| u.z_of(nominal, nominal))
        .collect();
    let problem = Problem::new(rec, nominal, opts, &z0);
    let before = problem.raw(&z0)?;
    let (problem, report) = LevenbergMarquardt::new()
        .with_patience(opts.max_evaluations.div_ceil(n + 1).max(1))
        .with_ftol(opts.ftol)
        .minimize(problem);
    let z = problem.z.clone();
    let rig = apply(nominal, &opts.unknowns, z.as_slice())?;

    // the residual, and the Jacobian of the data and the gauge, at the optimum (without the
    // prior's rows), by the model's own integrator at a tight tolerance
    let mut problem = problem;
    problem.integration = Integration::Model;
    problem.rtol = opts.rtol * ANALYSIS_RTOL_FACTOR;
    let after = problem.raw(z.as_slice())?;
    problem.set_params(&z);
    let jac = problem.differences(ANALYSIS_STEP, true);
    let m_data = 3 * frames.len();
    let j = jac.rows(0, problem.constrained_rows()).into_owned();
    let r = problem.r.rows(0, m_data);
    let dof = (m_data + 3 * problem.gauge.len() - n).max(1) as f64;
    let s = (r.norm_squared() / dof).sqrt();
    let svd = j.svd(false, true);
    let v_t = svd.v_t.as_ref().expect("V^T was asked for");
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|a, b| svd.singular_values[*b].total_cmp(&svd.singular_values[*a]));
    let mut rel_var = vec![0.0; n];
    let mut data_var = vec![0.0; n];
    let mut undetermined = Vec::new();
    for &k in &order {
        let sk = svd.singular_values[k];
        let se = if sk > 0.0 { s / sk } else { f64::INFINITY };
        // the posterior's variance along this combination: the data's information and the
        // prior's, which bounds what the data leave free to its 3 prior ranges
        let post = 1.0 / (1.0 / (se * se) + 1.0 / (PRIOR_SIGMA * PRIOR_SIGMA));
        for i in 0..n {
            rel_var[i] += v_t[(k, i)].powi(2) * post;
            data_var[i] += (v_t[(k, i)] * se).powi(2);
        }
        if se > UNDETERMINED {
            let mut terms: Vec<(String, f64)> = (0..n)
                .filter(|&i| v_t[(k, i)].abs() >= 0.2)
                .map(|i| (opts.unknowns[i].name(), v_t[(k, i)]))
                .collect();
            terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            let words = (0..n)
                .filter(|&i| v_t[(k, i)].abs() >= 0.2)
                .map(|i| format!("{:+.2} x {}", v_t[(k, i)], opts.unknowns[i].words()))
                .collect::<Vec<_>>()
                .join(", ");
            undetermined.push(Combination {
                relative_error: se,
                terms,
                words: format!("not determined (standard error {se:.2} prior ranges): {words}"),
                vector: (0..n).map(|i| v_t[(k, i)]).collect(),
            });
        }
    }
    undetermined.reverse(); // weakest first
    let estimates = opts
        .unknowns
        .iter()
        .enumerate()
        .map(|(i, u)| {
            let rel = rel_var[i].sqrt();
            let se = rel * u.dvalue_dz(z[i], nominal).abs();
            let known = rel <= UNDETERMINED;
            Estimate {
                name: u.name(),
                unit: u.unit(),
                nominal: u.value(nominal, nominal),
                value: known.then(|| u.value(&rig, nominal)),
                standard_error: known.then_some(se),
                relative_error: rel,
                data_relative_error: data_var[i].sqrt(),
            }
        })
        .collect();
    let outliers = problem
        .raw(z.as_slice())?
        .iter()
        .flat_map(|d| (0..3).map(move |i| (d[i] / opts.sigma[i]).abs()))
        .filter(|x| *x > opts.huber)
        .count();
    Ok(CalibrationReport {
        rig,
        estimates,
        undetermined,
        singular_values: order.iter().map(|&k| svd.singular_values[k]).collect(),
        residual_before_deg: rms_deg(&before),
        residual_after_deg: rms_deg(&after),
        frames: frames.len(),
        skipped: rec.skipped,
        outliers,
        evaluations: problem.evaluations.load(Relaxed),
        refused_trials: problem.refused.load(Relaxed),
        termination: format!("{:?}", report.termination),
        gauge: gauge_words(&opts.unknowns, &problem.gauge),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::{excite, record_virtual, Departure, ExciteOptions};
    use crate::Friction;

    /// The gradient the solver sees (`J^T r`, its forward-difference Jacobian) is the loss's
    /// own, by central differences of the loss, at the truth, where a tracker at 200 Hz puts
    /// many residuals beyond Huber's threshold: the Gauss-Newton step they make differs by at
    /// most 0.05 standard errors. (Forward differences of the residuals after the loss, the
    /// solver's Jacobian until 2026-12-24, failed this.)
    #[test]
    fn the_solvers_gradient_is_the_losss() {
        let nominal = RigParams::prototype();
        let opts = ExciteOptions {
            duration: 6.0,
            ..Default::default()
        };
        let cmds = excite(&nominal.model().unwrap(), &opts).unwrap();
        let departure = Departure {
            friction: Friction::OFF,
            ..Default::default()
        };
        let truth = nominal.perturbed(&departure, 3).unwrap();
        let mut spec = TrackerSpec::paper();
        spec.rate = 200.0;
        let rec = record_virtual(&truth, &cmds, &spec, 1003).unwrap();
        let mut fit = FitOptions::for_rig(&nominal);
        fit.fix(&["EA".into(), "B".into(), "mc".into()]).unwrap();
        let z: Vec<f64> = fit
            .unknowns
            .iter()
            .map(|u| u.z_of(&truth, &nominal))
            .collect();
        let problem = Problem::new(&rec, &nominal, &fit, &z);
        let beyond = problem
            .raw
            .as_ref()
            .unwrap()
            .rows(0, 3 * problem.times.len());
        let beyond = beyond.iter().filter(|x| x.abs() > fit.huber).count();
        assert!(beyond > 100, "{beyond} residuals beyond the threshold");
        let g = problem.differences(FD_STEP, false).transpose() * &problem.r;
        let loss = |z: &[f64]| {
            0.5 * problem
                .residuals_of(problem.rows_at(z).as_ref())
                .norm_squared()
        };
        let h = 1e-4;
        let central: Vec<f64> = (0..z.len())
            .map(|k| {
                let (mut p, mut m) = (z.clone(), z.clone());
                p[k] += h;
                m[k] -= h;
                (loss(&p) - loss(&m)) / (2.0 * h)
            })
            .collect();
        let central = DVector::from_vec(central);
        // the error of the Gauss-Newton step it makes, in standard errors: |J^-T (g - central)|
        let j = problem.differences(h, true);
        let info = (j.transpose() * &j)
            .cholesky()
            .expect("J^T J (with the prior) is definite");
        let e = &g - &central;
        let in_se = e.dot(&info.solve(&e)).sqrt();
        assert!(
            in_se <= 0.05,
            "the step errs by {in_se} standard errors: J^T r = {g}, central differences of the loss {central}"
        );
    }
}
