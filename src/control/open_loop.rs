//! The open-loop controller with pretension (paper section II.D, eqs. 1-2, 9-10):
//! `theta_ref -> h = h_kin(R_ref) + K^-1 t`.
//!
//! `h_kin = L0 - L(R_ref)` is the inextensible inverse kinematics (eqs. 1-2). The tensions `t` (N)
//! balance a torque `load` (N.m, in F; zero for eq. 9, `-Kg A t_ob` for eq. 11) at the reference pose:
//! `A(R_ref) t + load = 0`. `K^-1 t` (eq. 10) is the stretch that gives those tensions with the
//! contract's length-dependent stiffness `k_n = EA / (L_route + L0_n - h_n)`, solved exactly by
//! [`crate::mechanics::stretch_for_tension`].
//!
//! Two tension distributions:
//! * [`Distribution::MinPretension`]: the paper's iterative selection (eqs. 9-10), via
//!   [`crate::statics::min_pretension`]: the smallest tension is exactly `t_min`, the others are
//!   unbounded above. For N > 4 it is the LP vertex of least total tension, which can jump from one
//!   vertex to another along a smooth trajectory (measured in `tests/control.rs`: a 1.55 N jump on
//!   a symmetric 5-tendon layout that does not shrink with the sampling, against 0.016 N steps of
//!   the bounded distribution at 4000 samples per cycle).
//! * [`Distribution::Bounded`]: the minimal-norm tensions with `t_min <= t <= t_max`
//!   ([`bounded_tensions`]): unique (strictly convex), continuous in the pose and the load wherever it
//!   is feasible, and it never exceeds `t_max`.
//!
//! For N = 4 and `t_min > 0` the two coincide wherever the paper's set is within `t_max`: with
//! `t = t_p + lambda n` (`t_p` orthogonal to the positive null vector `n`, so it has entries of both
//! signs) every feasible `lambda` is positive, the minimal-norm one is the smallest, and that is the
//! paper's set, whose largest tension is then also the smallest possible. Where the paper's set
//! exceeds `t_max` the bounded problem is infeasible and refused ([`ControlError::Infeasible`]).

use super::error::{check_finite, ControlError};
use crate::geometry::kinematics::moment_arms;
use crate::geometry::rotation::rotation_from_angles;
use crate::mechanics::stretch_for_tension;
use crate::statics::min_pretension;
use crate::{Layout, Model, Vec3};
use nalgebra::{Matrix3, Matrix3xX, Rotation3, Vector3};

/// Largest N for which [`bounded_tensions`] runs its exact active-set enumeration (3^N cases).
pub const MAX_BOUNDED_TENDONS: usize = 10;

/// Which tension distribution the open-loop controller uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distribution {
    /// The paper's minimum pretension (eqs. 9-10): `min_n t_n = t_min`.
    MinPretension,
    /// Minimal `|t|` with `t_min <= t_n <= t_max` (N) for every tendon.
    Bounded {
        /// Upper bound on every tension (N), finite and `>= t_min`.
        t_max: f64,
    },
}

/// The open-loop controller: a minimum tension and a distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OpenLoop {
    t_min: f64,
    distribution: Distribution,
}

/// One command of the open-loop controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// Actuator positions `h = h_kin + K^-1 t` (m), a pull positive.
    pub h: Vec<f64>,
    /// The inextensible part `h_kin = L0 - L(R_ref)` (m), eqs. 1-2.
    pub h_kin: Vec<f64>,
    /// The tensions the command is designed to produce at the reference pose (N).
    pub tensions: Vec<f64>,
}

impl OpenLoop {
    /// A controller with minimum tension `t_min` (N, finite, >= 0) and `distribution`.
    /// `t_min = 0` with [`Distribution::MinPretension`] and no load is the paper's experiment: eqs. 1-2 alone.
    pub fn new(t_min: f64, distribution: Distribution) -> Result<OpenLoop, ControlError> {
        if !(t_min.is_finite() && t_min >= 0.0) {
            return Err(ControlError::bad(
                "t_min",
                t_min,
                "must be finite and >= 0 N",
            ));
        }
        if let Distribution::Bounded { t_max } = distribution {
            if !(t_max.is_finite() && t_max >= t_min) {
                return Err(ControlError::bad(
                    "t_max",
                    t_max,
                    "must be finite and >= t_min (N)",
                ));
            }
        }
        Ok(OpenLoop {
            t_min,
            distribution,
        })
    }

    /// The minimum tension (N).
    pub fn t_min(&self) -> f64 {
        self.t_min
    }

    /// The distribution.
    pub fn distribution(&self) -> Distribution {
        self.distribution
    }

    /// Tensions (N) with `A(rot) t + load = 0` (load in N.m, F) by the chosen distribution.
    pub fn tensions(
        &self,
        layout: &Layout,
        rot: &Rotation3<f64>,
        load: &Vec3,
    ) -> Result<Vec<f64>, ControlError> {
        check_load(load)?;
        match self.distribution {
            Distribution::MinPretension => {
                if self.t_min == 0.0 && *load == Vec3::zeros() {
                    // eqs. 1-2 alone: no tension is asked for, and none is needed
                    return Ok(vec![0.0; layout.len()]);
                }
                Ok(min_pretension(layout, rot, self.t_min, load)?)
            }
            Distribution::Bounded { t_max } => {
                bounded_tensions(layout, rot, self.t_min, t_max, load)
            }
        }
    }

    /// The command for reference angles `theta_ref = [theta1, theta2, theta3]` (rad) balancing
    /// `load` (N.m, F) at the reference pose: `h = h_kin + K^-1 t` (eqs. 1-2, 9-10), `h_kin` with
    /// the model's actuator offsets ([`Model::actuator_positions`]).
    pub fn command(
        &self,
        model: &Model,
        theta_ref: [f64; 3],
        load: &Vec3,
    ) -> Result<Command, ControlError> {
        check_finite("theta_ref", &theta_ref)?;
        let rot = rotation_from_angles(theta_ref);
        let layout = model.layout();
        let h_kin = model.actuator_positions(&rot);
        let tensions = self.tensions(layout, &rot, load)?;
        Ok(Command {
            h: apply_stretch(model, &h_kin, &tensions),
            h_kin,
            tensions,
        })
    }
}

/// `h = h_kin + K^-1 t` (eq. 10) with the exact length-dependent stiffness.
pub(crate) fn apply_stretch(model: &Model, h_kin: &[f64], tensions: &[f64]) -> Vec<f64> {
    let p = model.params();
    h_kin
        .iter()
        .zip(tensions)
        .zip(model.rest_lengths())
        .map(|((h, t), l0)| h + stretch_for_tension(*t, p.ea, p.l_route, *l0, *h))
        .collect()
}

/// The bounded, minimal-norm tension distribution: the unique `t` (N) that minimises `|t|` subject to
/// `A(rot) t = -load` and `t_min <= t_n <= t_max` for every tendon (load in N.m, F).
///
/// * N = 4: the null space of A is one-dimensional, `t = t_p + lambda n` with the minimal-norm
///   particular solution `t_p = A^T (A A^T)^-1 (-load)` (orthogonal to n) and the unit null vector
///   `n` (cofactors of A, as in eq. 8). `|t|^2 = |t_p|^2 + lambda^2`, so the answer is
///   `lambda = clamp(0, lambda_lo, lambda_hi)` with the interval the bounds allow: exact, no iteration,
///   and continuous because `t_p`, `n` and the interval ends are.
/// * 4 < N <= [`MAX_BOUNDED_TENDONS`]: the same strictly convex QP solved exactly by enumerating which
///   tendons sit at `t_min`, at `t_max` or between, and checking the KKT conditions
///   (`t_F = A_F^T mu`, `A^T mu <= t_min` on the lower set, `>= t_max` on the upper set).
///
/// Force closure is not required: only feasibility. Errors: bad bounds (naming `t_min` / `t_max`),
/// a rank-deficient A, no feasible tensions ([`ControlError::Infeasible`]), N too large.
pub fn bounded_tensions(
    layout: &Layout,
    rot: &Rotation3<f64>,
    t_min: f64,
    t_max: f64,
    load: &Vec3,
) -> Result<Vec<f64>, ControlError> {
    let n = check_bounded(layout, t_min, t_max, load)?;
    let a = moment_arms(layout, rot);
    let aat = &a * a.transpose();
    let scale = aat.norm();
    if scale.is_nan() || scale <= 0.0 || aat.determinant().abs() <= 1e-12 * scale.powi(3) {
        return Err(ControlError::RankDeficient);
    }
    let b = -load;
    if n == 4 {
        bounded4(&a, &aat, &b, t_min, t_max)
    } else {
        bounded_enumerate(&a, &b, t_min, t_max)
    }
}

/// The N = 4 closed form (see [`bounded_tensions`]).
fn bounded4(
    a: &Matrix3xX<f64>,
    aat: &Matrix3<f64>,
    b: &Vec3,
    t_min: f64,
    t_max: f64,
) -> Result<Vec<f64>, ControlError> {
    let c = |j: usize| -> Vector3<f64> { a.column(j).into_owned() };
    let mut nv = [
        c(1).dot(&c(2).cross(&c(3))),
        -c(0).dot(&c(2).cross(&c(3))),
        c(0).dot(&c(1).cross(&c(3))),
        -c(0).dot(&c(1).cross(&c(2))),
    ];
    let norm = nv.iter().map(|v| v * v).sum::<f64>().sqrt();
    let sign = if nv.iter().sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    for v in nv.iter_mut() {
        *v *= sign / norm;
    }
    let mu = aat.lu().solve(b).ok_or(ControlError::RankDeficient)?;
    let tp: Vec<f64> = (0..4).map(|j| c(j).dot(&mu)).collect();
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let tol = 1e-12 * (1.0 + t_max);
    for j in 0..4 {
        let (l, u) = ((t_min - tp[j]) / nv[j], (t_max - tp[j]) / nv[j]);
        if nv[j].abs() < 1e-14 {
            if tp[j] < t_min - tol || tp[j] > t_max + tol {
                return Err(ControlError::Infeasible { t_min, t_max });
            }
        } else if nv[j] > 0.0 {
            lo = lo.max(l);
            hi = hi.min(u);
        } else {
            lo = lo.max(u);
            hi = hi.min(l);
        }
    }
    if lo > hi + tol {
        return Err(ControlError::Infeasible { t_min, t_max });
    }
    let lambda = if lo > hi {
        0.5 * (lo + hi)
    } else {
        0.0f64.clamp(lo, hi)
    };
    Ok((0..4).map(|j| tp[j] + lambda * nv[j]).collect())
}

/// Checks the arguments of the bounded distributions; returns N.
fn check_bounded(
    layout: &Layout,
    t_min: f64,
    t_max: f64,
    load: &Vec3,
) -> Result<usize, ControlError> {
    if !(t_min.is_finite() && t_min >= 0.0) {
        return Err(ControlError::bad(
            "t_min",
            t_min,
            "must be finite and >= 0 N",
        ));
    }
    if !(t_max.is_finite() && t_max >= t_min) {
        return Err(ControlError::bad(
            "t_max",
            t_max,
            "must be finite and >= t_min (N)",
        ));
    }
    check_load(load)?;
    let n = layout.len();
    if n > MAX_BOUNDED_TENDONS {
        return Err(ControlError::TooManyTendons {
            n,
            max: MAX_BOUNDED_TENDONS,
        });
    }
    Ok(n)
}

/// The same problem as [`bounded_tensions`] solved by the exact active-set enumeration for any
/// 4 <= N <= [`MAX_BOUNDED_TENDONS`] (the method [`bounded_tensions`] uses for N > 4; for N = 4 it
/// cross-checks the closed form).
pub fn bounded_tensions_enumerated(
    layout: &Layout,
    rot: &Rotation3<f64>,
    t_min: f64,
    t_max: f64,
    load: &Vec3,
) -> Result<Vec<f64>, ControlError> {
    check_bounded(layout, t_min, t_max, load)?;
    let a = moment_arms(layout, rot);
    bounded_enumerate(&a, &-load, t_min, t_max)
}

/// The exact active-set enumeration (see [`bounded_tensions`]).
fn bounded_enumerate(
    a: &Matrix3xX<f64>,
    b: &Vec3,
    t_min: f64,
    t_max: f64,
) -> Result<Vec<f64>, ControlError> {
    let n = a.ncols();
    let tol = 1e-9 * (1.0 + t_max);
    let mut best: Option<(f64, Vec<f64>)> = None;
    // state digit per tendon: 0 free, 1 at t_min, 2 at t_max
    let total = 3usize.pow(n as u32);
    let mut state = vec![0u8; n];
    for code in 0..total {
        let mut c = code;
        for s in state.iter_mut() {
            *s = (c % 3) as u8;
            c /= 3;
        }
        if t_max == t_min && state.contains(&2) {
            continue; // the same point as the lower bound
        }
        let mut m = Matrix3::zeros();
        let mut rhs = *b;
        let mut free = 0;
        for (j, st) in state.iter().enumerate() {
            let col: Vector3<f64> = a.column(j).into_owned();
            match st {
                0 => {
                    m += col * col.transpose();
                    free += 1;
                }
                1 => rhs -= col * t_min,
                _ => rhs -= col * t_max,
            }
        }
        let t: Vec<f64> = if free == 0 {
            if rhs.norm() > tol * (1.0 + b.norm()) {
                continue;
            }
            state
                .iter()
                .map(|s| if *s == 1 { t_min } else { t_max })
                .collect()
        } else {
            let scale = m.norm();
            if free < 3 || m.determinant().abs() <= 1e-12 * scale.powi(3) {
                continue;
            }
            let Some(mu) = m.lu().solve(&rhs) else {
                continue;
            };
            let mut t = Vec::with_capacity(n);
            let mut ok = true;
            for (j, st) in state.iter().enumerate() {
                let g = a.column(j).dot(&mu);
                let v = match st {
                    0 => {
                        ok &= g >= t_min - tol && g <= t_max + tol;
                        g
                    }
                    1 => {
                        ok &= g <= t_min + tol;
                        t_min
                    }
                    _ => {
                        ok &= g >= t_max - tol;
                        t_max
                    }
                };
                t.push(v);
            }
            if !ok {
                continue;
            }
            t
        };
        let norm2: f64 = t.iter().map(|v| v * v).sum();
        if best.as_ref().is_none_or(|(bn, _)| norm2 < *bn) {
            best = Some((norm2, t));
        }
    }
    best.map(|(_, t)| t)
        .ok_or(ControlError::Infeasible { t_min, t_max })
}

/// Refuses a load torque that is not finite, naming its component (`load_x`, ...).
fn check_load(load: &Vec3) -> Result<(), ControlError> {
    for (name, v) in ["load_x", "load_y", "load_z"].iter().zip(load.iter()) {
        if !v.is_finite() {
            return Err(ControlError::NotFinite {
                name: name.to_string(),
                value: *v,
            });
        }
    }
    Ok(())
}
