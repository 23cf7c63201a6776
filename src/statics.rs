//! Statics of the tendons (paper sections II.C-D): force closure (eq. 8) and the
//! minimum-pretension tension distribution (eqs. 9-10), functions of the layout and the pose alone.
//! Static forward kinematics, which needs the model's stiffness and load, is
//! [`crate::equilibrium`].

use crate::geometry::kinematics::{moment_arms, tendon_geometry};
use crate::geometry::{Layout, LayoutError};
use crate::Vec3;
use nalgebra::{Matrix3, Rotation3};

/// Why a statics problem has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StaticsError {
    /// No strictly positive tensions balance at this pose (eq. 8), so no pretension can be set.
    #[error("no force closure at this pose (eq. 8): no tensions t > 0 give A t = 0")]
    NoForceClosure,
    /// `t_min` must be finite and >= 0.
    #[error("t_min = {0} N is invalid: it must be finite and >= 0")]
    BadMinTension(f64),
    /// A torque or actuator position that is not finite.
    #[error("{name} = {value} is not finite")]
    NotFinite {
        /// Which input.
        name: String,
        /// Its value.
        value: f64,
    },
    /// The number of actuator positions differs from the number of tendons.
    #[error("expected {expected} actuator positions h, got {got}")]
    WrongLength {
        /// N.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// An actuator pulled beyond the whole free length of its tendon.
    #[error("h{tendon} = {h} m leaves no free tendon length (L_route + L0 - h = {free} m <= 0)")]
    NoFreeLength {
        /// Tendon number, from 1.
        tendon: usize,
        /// Its h (m).
        h: f64,
        /// The free length (m).
        free: f64,
    },
    /// Newton iteration for the equilibrium did not converge.
    #[error("static forward kinematics did not converge: |residual torque| = {residual:.3e} N.m after {iterations} iterations")]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Final residual torque (N.m).
        residual: f64,
    },
    /// The equilibrium found is not stable: some eigenvalue of the tangent stiffness has a real part
    /// <= 0 (too few taut tendons, or a load that tips the joint over).
    #[error("the equilibrium found is not stable (its tangent stiffness fails the Routh-Hurwitz test); {taut} tendons are taut")]
    Unstable {
        /// Number of taut tendons at the equilibrium.
        taut: usize,
    },
}

/// Unnormalised torque directions `w_n = R I_n x O_n` (m^2, F) of every tendon: `u_n = w_n / |w_n|`.
#[inline]
fn directions<'a>(layout: &'a Layout, rot: &'a Rotation3<f64>) -> impl Iterator<Item = Vec3> + 'a {
    layout
        .origins()
        .iter()
        .zip(layout.insertions())
        .map(move |(o, i)| (rot * i).cross(o))
}

/// The null vector of `[w_1 w_2 w_3 w_4]` by cofactors: `n_j = (-1)^j det(W without column j)`, so that
/// `sum_j n_j w_j = 0`. The 4-tendon tensions of eq. 8 are positive multiples of it (scaled per column).
#[inline]
fn null_vector4(w: &[Vec3; 4]) -> [f64; 4] {
    [
        w[1].dot(&w[2].cross(&w[3])),
        -w[0].dot(&w[2].cross(&w[3])),
        w[0].dot(&w[1].cross(&w[3])),
        -w[0].dot(&w[1].cross(&w[2])),
    ]
}

/// Force closure at orientation `rot` (eq. 8): tensions `t > 0` (all strictly positive) exist with
/// `A t = 0`, and A has rank 3. Works for any N >= 4.
///
/// For N = 4 the null space of A is one-dimensional and the test is the sign of its cofactor vector
/// (the paper's eq. 8 with `t_e > 0`, without a division). For N > 4 it is the dual test: no direction
/// `v != 0` has `v . u_n <= 0` for every tendon; such a `v`, if any, lies along `u_i x u_j` for some
/// pair (an extreme ray of the dual cone).
///
/// Inlined into vectorised callers (the Python package's map over poses), so that a rotation just
/// computed stays in registers.
#[inline]
pub fn force_closure(layout: &Layout, rot: &Rotation3<f64>) -> bool {
    if let Some((o, i)) = four_tendons(layout) {
        return closure4(o, i, rot);
    }
    let w: Vec<Vec3> = directions(layout, rot).collect();
    force_closure_general(&w)
}

/// Poses per call of [`force_closure_lanes`].
pub const LANES: usize = 8;

/// [`force_closure`] of [`LANES`] poses at once, given as their rotations' entries across the
/// poses: `r[k][l]` is entry `k` (row-major, `R[k / 3][k % 3]`) of pose `l`. Each pose gives the
/// same result as [`force_closure`], bit for bit (the same operations in the same order); laid out
/// like this, a layout of 4 tendons is tested for all the poses together in vector registers
/// (the vectorised callers: the Python package over M poses).
pub fn force_closure_lanes(layout: &Layout, r: &[[f64; LANES]; 9]) -> [bool; LANES] {
    let rot = |l: usize| {
        Rotation3::from_matrix_unchecked(Matrix3::new(
            r[0][l], r[1][l], r[2][l], r[3][l], r[4][l], r[5][l], r[6][l], r[7][l], r[8][l],
        ))
    };
    // the tendon count tested once for all the lanes, not in each (which keeps them in vectors)
    match four_tendons(layout) {
        Some((o, i)) => std::array::from_fn(|l| closure4(o, i, &rot(l))),
        None => std::array::from_fn(|l| force_closure(layout, &rot(l))),
    }
}

/// The origins and insertions of a layout of 4 tendons.
#[inline]
fn four_tendons(layout: &Layout) -> Option<(&[Vec3; 4], &[Vec3; 4])> {
    Some((
        layout.origins().try_into().ok()?,
        layout.insertions().try_into().ok()?,
    ))
}

/// Force closure of 4 tendons at `rot`: [`force_closure4`] of `w_n = R I_n x O_n`.
#[inline(always)]
fn closure4(o: &[Vec3; 4], i: &[Vec3; 4], rot: &Rotation3<f64>) -> bool {
    let w = |n: usize| (rot * i[n]).cross(&o[n]);
    force_closure4(&[w(0), w(1), w(2), w(3)])
}

/// Refuses a layout whose tendons have no force closure at home (eq. 8): no pretension could hold
/// the ball there. [`crate::model::Model::new`], the layout files and the layout search use it.
pub fn require_closure_at_home(layout: &Layout) -> Result<(), LayoutError> {
    if force_closure(layout, &Rotation3::identity()) {
        Ok(())
    } else {
        Err(LayoutError::NoForceClosureAtHome)
    }
}

/// The N = 4 test on unnormalised directions.
#[inline]
pub fn force_closure4(w: &[Vec3; 4]) -> bool {
    let n = null_vector4(w);
    // comparisons joined by `&`: no branch on the pose
    ((n[0] > 0.0) & (n[1] > 0.0) & (n[2] > 0.0) & (n[3] > 0.0))
        | ((n[0] < 0.0) & (n[1] < 0.0) & (n[2] < 0.0) & (n[3] < 0.0))
}

/// The dual-cone test for any N (see [`force_closure`]).
pub fn force_closure_general(w: &[Vec3]) -> bool {
    let mut any_pair = false;
    for i in 0..w.len() {
        for j in (i + 1)..w.len() {
            let v = w[i].cross(&w[j]);
            let vn = v.norm();
            if vn <= 1e-14 * w[i].norm() * w[j].norm() {
                continue;
            }
            any_pair = true;
            for s in [1.0, -1.0] {
                let separates = w.iter().all(|wk| s * v.dot(wk) <= 1e-12 * vn * wk.norm());
                if separates {
                    return false;
                }
            }
        }
    }
    any_pair
}

/// The force-closure margin at `rot` (dimensionless, < 1): the signed distance from the origin to
/// the boundary of the convex hull of the unit torque directions `u_n`. Positive exactly when the
/// pose has force closure. With tensions summing to T, the tendons can then produce (and so resist)
/// any torque of magnitude up to `margin * r * T` in every direction.
pub fn closure_margin(layout: &Layout, rot: &Rotation3<f64>) -> f64 {
    let n = layout.len();
    let u: Vec<Vec3> = (0..n)
        .map(|k| tendon_geometry(layout, rot, k).direction)
        .collect();
    let mut best = f64::INFINITY;
    let mut found = false;
    for i in 0..n {
        for j in (i + 1)..n {
            for k in (j + 1)..n {
                let nrm = (u[j] - u[i]).cross(&(u[k] - u[i]));
                let len = nrm.norm();
                if len < 1e-12 {
                    continue;
                }
                let nrm = nrm / len;
                let d = nrm.dot(&u[i]);
                let side: Vec<f64> = (0..n)
                    .filter(|m| *m != i && *m != j && *m != k)
                    .map(|m| nrm.dot(&u[m]) - d)
                    .collect();
                let tol = 1e-12;
                let (dist, facet) = if side.iter().all(|s| *s <= tol) {
                    (d, true) // inside is nrm.x <= d: origin is inside by d
                } else if side.iter().all(|s| *s >= -tol) {
                    (-d, true)
                } else {
                    (0.0, false)
                };
                if facet {
                    found = true;
                    best = best.min(dist);
                }
            }
        }
    }
    if found {
        best
    } else {
        -1.0
    }
}

/// The minimum-pretension tension distribution (eqs. 9-10): tensions `t` (N) with `A t + load = 0`
/// and `min_n t_n = t_min`, where `load` (N.m, F) is the torque that other causes apply to the ball
/// (zero for the paper's eq. 9).
///
/// For N = 4 this is the paper's iterative method: pin an arbitrary tendon `e` at `t_min`, solve the
/// remaining three from `t_r = P_r^-1 (-load - t_min f_e)` (eq. 9), and re-pin the tendon with the
/// smallest tension until none is below `t_min` (at most N rounds: each round moves along the
/// one-dimensional null space in the same direction). For N > 4, where `P_r` is not square, it is
/// the same idea as a linear programme: the vertex of `{A t = -load, t >= t_min}` with the least total
/// tension, found by enumerating which three tendons are free.
pub fn min_pretension(
    layout: &Layout,
    rot: &Rotation3<f64>,
    t_min: f64,
    load: &Vec3,
) -> Result<Vec<f64>, StaticsError> {
    if !(t_min.is_finite() && t_min >= 0.0) {
        return Err(StaticsError::BadMinTension(t_min));
    }
    for (name, v) in ["load_x", "load_y", "load_z"].iter().zip(load.iter()) {
        if !v.is_finite() {
            return Err(StaticsError::NotFinite {
                name: name.to_string(),
                value: *v,
            });
        }
    }
    if !force_closure(layout, rot) {
        return Err(StaticsError::NoForceClosure);
    }
    let a = moment_arms(layout, rot);
    let n = layout.len();
    if n == 4 {
        let mut e = 0usize;
        for _ in 0..=n {
            let t = solve_pinned(&a, &[e], t_min, load).ok_or(StaticsError::NoForceClosure)?;
            let (imin, tmin_found) =
                t.iter()
                    .enumerate()
                    .fold(
                        (0, f64::INFINITY),
                        |acc, (i, v)| if *v < acc.1 { (i, *v) } else { acc },
                    );
            if tmin_found >= t_min - 1e-12 * (1.0 + t_min) || imin == e {
                return Ok(t);
            }
            e = imin;
        }
        return Err(StaticsError::NoForceClosure);
    }
    min_total_tension(&a, t_min, load).ok_or(StaticsError::NoForceClosure)
}

/// Tensions with the tendons in `pinned` at `t_min` and the other three solved from `A t = -load`
/// (eq. 9 generalised). `None` when the free three are linearly dependent.
fn solve_pinned(
    a: &nalgebra::Matrix3xX<f64>,
    pinned: &[usize],
    t_min: f64,
    load: &Vec3,
) -> Option<Vec<f64>> {
    let n = a.ncols();
    let free: Vec<usize> = (0..n).filter(|i| !pinned.contains(i)).collect();
    debug_assert_eq!(free.len(), 3);
    let pr = Matrix3::from_columns(&[a.column(free[0]), a.column(free[1]), a.column(free[2])]);
    let mut rhs = -load;
    for &p in pinned {
        rhs -= a.column(p) * t_min;
    }
    let tr = pr.lu().solve(&rhs)?;
    let mut t = vec![t_min; n];
    for (k, &f) in free.iter().enumerate() {
        t[f] = tr[k];
    }
    Some(t)
}

/// The LP vertex with least total tension (N > 4).
fn min_total_tension(a: &nalgebra::Matrix3xX<f64>, t_min: f64, load: &Vec3) -> Option<Vec<f64>> {
    let n = a.ncols();
    let mut best: Option<(f64, Vec<f64>)> = None;
    for i in 0..n {
        for j in (i + 1)..n {
            for k in (j + 1)..n {
                let pinned: Vec<usize> = (0..n).filter(|m| ![i, j, k].contains(m)).collect();
                let Some(t) = solve_pinned(a, &pinned, t_min, load) else {
                    continue;
                };
                if t.iter().all(|v| *v >= t_min - 1e-9 * (1.0 + t_min)) {
                    let total: f64 = t.iter().sum();
                    if best.as_ref().is_none_or(|(b, _)| total < *b) {
                        best = Some((total, t));
                    }
                }
            }
        }
    }
    best.map(|(_, t)| t.into_iter().map(|v| v.max(t_min)).collect())
}
