//! The force-closure workspace (paper section II.C): the orientations where tensions `t > 0` with
//! `A t = 0` exist (eq. 8), the part of it connected to home ("it must be reachable (with force
//! closure) from the rest of the workspace"), its volume as a fraction of SO(3), the largest tilt
//! cone for a range of roll, and tilt maps per roll band.
//!
//! Two samplings are used:
//! * a uniform grid in rotation vectors `v` (`R = exp([v]x)`, `|v| <= pi`), weighted by the Haar
//!   (uniform) measure of SO(3), whose density in these coordinates is
//!   `2 (1 - cos|v|) / |v|^2 / (8 pi^2)` (it integrates to 1 over the ball `|v| <= pi`). Connectivity is
//!   6-neighbour adjacency on that grid, flooded from home (`v = 0`, a grid point since the grid has an
//!   odd number of points per axis). The antipodal identification of `v` and `-v` at `|v| = pi` is not
//!   used: a workspace that reaches a half-turn is reported as if it stopped there.
//!   For the prototype without a tilt limit, the part connected to home is 7.4 % of SO(3) on grids up
//!   to 151^3 and 14.8 % on 201^3: a neck narrower than the grid spacing, through tilts of 60-90 deg,
//!   joins home to poses whose link points back into the socket (tilt > 90 deg). With the mechanical
//!   limit `max_tilt` = 90 deg the figure is stable (7.39-7.44 % from 61^3 to 201^3).
//! * tilt x roll: `R = Rot(a(beta), alpha) Rx(rho)`, a roll `rho` about the link's own axis x followed by
//!   a tilt by `alpha` about the axis `a = (0, -sin beta, cos beta)` of the y-z plane, which moves the
//!   link axis towards `(0, cos beta, sin beta)`. Used for tilt cones and maps.
//!
//! With [`TensionBounds`] a pose counts only if it is also wrench-feasible: tensions in
//! `[t_min, t_max]` balance a load torque plus gravity on the link (contract section 3,
//! `tau_g = (R c) x (m g)`).

use super::error::AnalysisError;
use super::par::*;
use super::par::{report, Progress};
use crate::statics::{force_closure, min_pretension};
use crate::{Layout, Vec3};
use nalgebra::{Rotation3, Unit};
use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};

/// Tension limits and the load they must carry (wrench feasibility).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TensionBounds {
    /// Lowest tension allowed (N), `>= 0`.
    pub t_min: f64,
    /// Highest tension allowed (N), `> t_min`.
    pub t_max: f64,
    /// Constant external torque on the ball, in F (N.m).
    pub load: Vec3,
    /// Link mass m (kg).
    pub link_mass: f64,
    /// Centre of mass c of the link, in M (m).
    pub com: Vec3,
    /// Gravity g, in F (m/s^2).
    pub gravity: Vec3,
}

impl TensionBounds {
    /// Checks the bounds; the error names the offending argument.
    pub fn validate(&self) -> Result<(), AnalysisError> {
        if !(self.t_min.is_finite() && self.t_min >= 0.0) {
            return Err(AnalysisError::option(
                "t_min",
                format!("t_min = {} N must be finite and >= 0", self.t_min),
            ));
        }
        if !(self.t_max.is_finite() && self.t_max > self.t_min) {
            return Err(AnalysisError::option(
                "t_max",
                format!(
                    "t_max = {} N must be finite and > t_min = {} N",
                    self.t_max, self.t_min
                ),
            ));
        }
        for (name, v) in [
            ("load", &self.load),
            ("com", &self.com),
            ("gravity", &self.gravity),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return Err(AnalysisError::option(
                    name,
                    format!("{name} = {v:?} is not finite"),
                ));
            }
        }
        if !(self.link_mass.is_finite() && self.link_mass >= 0.0) {
            return Err(AnalysisError::option(
                "link mass",
                format!("link mass = {} kg must be finite and >= 0", self.link_mass),
            ));
        }
        Ok(())
    }
}

/// Whether orientation `rot` belongs to the workspace: force closure (eq. 8), and, with `bounds`,
/// tensions within `[t_min, t_max]` that balance the load and gravity.
///
/// Wrench feasibility uses [`min_pretension`] (eqs. 9-10 with a load): for N = 4 the balancing
/// tensions form a line `t0 + lambda n` with `n > 0`, so the set with smallest entry `t_min` also has
/// the smallest largest entry and the test is exact. For N > 4 the least-total-tension vertex is
/// tested, which is sufficient but not necessary (conservative).
pub fn in_workspace(layout: &Layout, rot: &Rotation3<f64>, bounds: Option<&TensionBounds>) -> bool {
    if !force_closure(layout, rot) {
        return false;
    }
    let Some(b) = bounds else {
        return true;
    };
    let load = b.load + (rot * b.com).cross(&(b.gravity * b.link_mass));
    match min_pretension(layout, rot, b.t_min, &load) {
        Ok(t) => t.iter().all(|v| *v <= b.t_max),
        Err(_) => false,
    }
}

/// Cell states of a [`WorkspaceGrid`].
const OUTSIDE: u8 = 0;
const EXCLUDED: u8 = 1;
const FEASIBLE: u8 = 2;
const CONNECTED: u8 = 3;
/// Points checked on the segment between two face-neighbours before they are joined.
const EDGE_CHECKS: usize = 7;

/// The workspace sampled on a uniform grid of rotation vectors.
#[derive(Debug, Clone)]
pub struct WorkspaceGrid {
    n: usize,
    step: f64,
    cells: Vec<u8>,
    max_tilt: f64,
}

/// The volumes of a [`WorkspaceGrid`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Volumes {
    /// Grid points per axis.
    pub grid: usize,
    /// Orientations sampled (grid points with `|v| <= pi`).
    pub samples: usize,
    /// Of them, in the workspace (force closure, and tension bounds if given).
    pub feasible_samples: usize,
    /// Of them, connected to home.
    pub connected_samples: usize,
    /// Haar-measure fraction of SO(3) with force closure (and tension bounds).
    pub feasible_fraction: f64,
    /// Haar-measure fraction of SO(3) in the part connected to home (section II.C's workspace).
    pub connected_fraction: f64,
    /// Whether home itself is in the workspace.
    pub home_feasible: bool,
    /// The mechanical tilt limit (rad): orientations tilting the link axis further are excluded.
    pub max_tilt: f64,
    /// Haar fraction of SO(3) within that limit, `(1 - cos max_tilt) / 2` (the link axis `R x` is
    /// uniform on the sphere under the Haar measure).
    pub available_fraction: f64,
}

/// Haar density (unnormalised) in rotation-vector coordinates: `2 (1 - cos t) / t^2`, 1 at t = 0.
#[inline]
fn haar_weight(theta: f64) -> f64 {
    if theta < 1e-4 {
        1.0 - theta * theta / 12.0
    } else {
        2.0 * (1.0 - theta.cos()) / (theta * theta)
    }
}

impl WorkspaceGrid {
    /// Samples the workspace of `layout` on an `n x n x n` grid of rotation vectors in
    /// `[-pi, pi]^3` (`n` odd, >= 3; points outside `|v| <= pi` are skipped), on all cores. Only
    /// orientations within the mechanically available set count (section II.C: "the portion of the
    /// mechanically available workspace that has force closure"): the link axis tilted by at most
    /// `max_tilt` (rad, in (0, pi]; pi = no limit) from +x. Calls `progress(n * n)` after each slab of
    /// constant first coordinate.
    pub fn sample(
        layout: &Layout,
        n: usize,
        max_tilt: f64,
        bounds: Option<&TensionBounds>,
        progress: Progress,
    ) -> Result<WorkspaceGrid, AnalysisError> {
        if !(max_tilt.is_finite() && max_tilt > 0.0 && max_tilt <= PI) {
            return Err(AnalysisError::option(
                "max tilt",
                format!("max tilt = {max_tilt} rad: must be in (0, pi]"),
            ));
        }
        if n < 3 || n % 2 == 0 || n > 1001 {
            return Err(AnalysisError::option(
                "grid",
                format!("grid = {n}: must be odd and in 3..=1001"),
            ));
        }
        if let Some(b) = bounds {
            b.validate()?;
        }
        Self::sample_with(
            n,
            max_tilt,
            &|rot: &Rotation3<f64>| in_workspace(layout, rot, bounds),
            progress,
        )
    }

    /// [`WorkspaceGrid::sample`] for any membership test `member` (within the tilt limit): the
    /// grid, its Haar weights and the flood fill do not depend on what the set is.
    pub fn sample_with(
        n: usize,
        max_tilt: f64,
        member: &(dyn Fn(&Rotation3<f64>) -> bool + Sync),
        progress: Progress,
    ) -> Result<WorkspaceGrid, AnalysisError> {
        if !(max_tilt.is_finite() && max_tilt > 0.0 && max_tilt <= PI) {
            return Err(AnalysisError::option(
                "max tilt",
                format!("max tilt = {max_tilt} rad: must be in (0, pi]"),
            ));
        }
        if n < 3 || n % 2 == 0 || n > 1001 {
            return Err(AnalysisError::option(
                "grid",
                format!("grid = {n}: must be odd and in 3..=1001"),
            ));
        }
        let cos_max = max_tilt.cos();
        let step = 2.0 * PI / n as f64;
        let half = (n / 2) as f64;
        let mut cells = vec![OUTSIDE; n * n * n];
        let stopped = AtomicBool::new(false);
        cells
            .par_chunks_mut(n * n)
            .enumerate()
            .for_each(|(i, slab)| {
                if stopped.load(Ordering::Relaxed) {
                    return;
                }
                let x = (i as f64 - half) * step;
                for j in 0..n {
                    let y = (j as f64 - half) * step;
                    for k in 0..n {
                        let z = (k as f64 - half) * step;
                        let v = Vec3::new(x, y, z);
                        if v.norm_squared() > PI * PI {
                            continue;
                        }
                        let rot = Rotation3::new(v);
                        let available = rot[(0, 0)] >= cos_max;
                        slab[j * n + k] = if available && member(&rot) {
                            FEASIBLE
                        } else {
                            EXCLUDED
                        };
                    }
                }
                if report(progress, (n * n) as u64).is_err() {
                    stopped.store(true, Ordering::Relaxed);
                }
            });
        if stopped.into_inner() {
            return Err(AnalysisError::Cancelled);
        }
        let mut grid = WorkspaceGrid {
            n,
            step,
            cells,
            max_tilt,
        };
        grid.flood_from_home(member);
        Ok(grid)
    }

    fn index(&self, i: usize, j: usize, k: usize) -> usize {
        (i * self.n + j) * self.n + k
    }

    /// Marks the component of feasible cells that contains home. Two face-neighbours are joined only
    /// if [`EDGE_CHECKS`] evenly spaced points of the segment between their rotation vectors are in the workspace too, so that
    /// two regions touching along a surface without force closure are not merged by the grid.
    fn flood_from_home(&mut self, member: &(dyn Fn(&Rotation3<f64>) -> bool + Sync)) {
        let n = self.n;
        let half = (n / 2) as f64;
        let step = self.step;
        let cos_max = self.max_tilt.cos();
        let joined = |a: (usize, usize, usize), b: (usize, usize, usize)| {
            let va = Vec3::new(a.0 as f64 - half, a.1 as f64 - half, a.2 as f64 - half) * step;
            let vb = Vec3::new(b.0 as f64 - half, b.1 as f64 - half, b.2 as f64 - half) * step;
            (1..EDGE_CHECKS + 1).all(|s| {
                let f = s as f64 / (EDGE_CHECKS + 1) as f64;
                let rot = Rotation3::new(va + (vb - va) * f);
                rot[(0, 0)] >= cos_max && member(&rot)
            })
        };
        let c = n / 2;
        let home = self.index(c, c, c);
        if self.cells[home] != FEASIBLE {
            return;
        }
        self.cells[home] = CONNECTED;
        let mut stack = vec![(c, c, c)];
        while let Some((i, j, k)) = stack.pop() {
            let from = (i, j, k);
            let mut visit =
                |i: usize, j: usize, k: usize, stack: &mut Vec<(usize, usize, usize)>| {
                    let idx = (i * n + j) * n + k;
                    if self.cells[idx] == FEASIBLE && joined(from, (i, j, k)) {
                        self.cells[idx] = CONNECTED;
                        stack.push((i, j, k));
                    }
                };
            if i > 0 {
                visit(i - 1, j, k, &mut stack);
            }
            if i + 1 < n {
                visit(i + 1, j, k, &mut stack);
            }
            if j > 0 {
                visit(i, j - 1, k, &mut stack);
            }
            if j + 1 < n {
                visit(i, j + 1, k, &mut stack);
            }
            if k > 0 {
                visit(i, j, k - 1, &mut stack);
            }
            if k + 1 < n {
                visit(i, j, k + 1, &mut stack);
            }
        }
    }

    /// Grid points per axis.
    pub fn size(&self) -> usize {
        self.n
    }

    /// The rotation vector of grid point `(i, j, k)` (rad).
    pub fn rotation_vector(&self, i: usize, j: usize, k: usize) -> Vec3 {
        let half = (self.n / 2) as f64;
        Vec3::new(
            (i as f64 - half) * self.step,
            (j as f64 - half) * self.step,
            (k as f64 - half) * self.step,
        )
    }

    /// Whether grid point `(i, j, k)` is sampled (`|v| <= pi`), in the workspace, and connected to home.
    pub fn cell(&self, i: usize, j: usize, k: usize) -> (bool, bool, bool) {
        let c = self.cells[self.index(i, j, k)];
        (c != OUTSIDE, c >= FEASIBLE, c == CONNECTED)
    }

    /// Counts and Haar-weighted fractions. The weights are normalised by the grid's own total, so the
    /// fractions are exactly 1 for a workspace that is all of SO(3).
    pub fn volumes(&self) -> Volumes {
        let n = self.n;
        let (mut total, mut feas, mut conn) = (0.0, 0.0, 0.0);
        let (mut ns, mut nf, mut nc) = (0, 0, 0);
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    let c = self.cells[self.index(i, j, k)];
                    if c == OUTSIDE {
                        continue;
                    }
                    let w = haar_weight(self.rotation_vector(i, j, k).norm());
                    total += w;
                    ns += 1;
                    if c >= FEASIBLE {
                        feas += w;
                        nf += 1;
                    }
                    if c == CONNECTED {
                        conn += w;
                        nc += 1;
                    }
                }
            }
        }
        let c = n / 2;
        Volumes {
            grid: n,
            samples: ns,
            feasible_samples: nf,
            connected_samples: nc,
            feasible_fraction: feas / total,
            connected_fraction: conn / total,
            home_feasible: self.cells[self.index(c, c, c)] == CONNECTED,
            max_tilt: self.max_tilt,
            available_fraction: (1.0 - self.max_tilt.cos()) / 2.0,
        }
    }
}

/// The orientation with tilt `alpha` (rad) towards azimuth `beta` (rad, from +y towards +z) after a
/// roll `rho` (rad) about the link axis x: `R = Rot(a, alpha) Rx(rho)`, `a = (0, -sin beta, cos beta)`.
pub fn tilt_roll(alpha: f64, beta: f64, rho: f64) -> Rotation3<f64> {
    let a = Unit::new_unchecked(Vec3::new(0.0, -beta.sin(), beta.cos()));
    Rotation3::from_axis_angle(&a, alpha) * Rotation3::from_axis_angle(&Vec3::x_axis(), rho)
}

/// Sampling of the tilt-cone search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeOptions {
    /// Roll range `[-roll, +roll]` (rad), `>= 0`.
    pub roll: f64,
    /// Roll samples over that range (>= 1; 1 means roll 0 only).
    pub roll_samples: usize,
    /// Tilt azimuths sampled over a full turn (>= 4).
    pub azimuths: usize,
    /// Tilt step (rad) of the outward march, > 0.
    pub tilt_step: f64,
    /// The march stops here (rad, in (0, pi]): the mechanical tilt limit.
    pub max_tilt: f64,
}

impl Default for ConeOptions {
    fn default() -> Self {
        ConeOptions {
            roll: 20f64.to_radians(),
            roll_samples: 9,
            azimuths: 72,
            tilt_step: 0.25f64.to_radians(),
            max_tilt: PI,
        }
    }
}

/// The largest tilt cone (rad) around home for which every sampled orientation with roll in
/// `[-roll, roll]` is in the workspace and connected to home along the sampled path (roll first at
/// zero tilt, then tilt outwards at that roll). `None` when some roll of the range already fails at
/// zero tilt. Each ray is marched outwards in steps of `tilt_step` up to `max_tilt`; the cone is the
/// smallest last feasible tilt over all rays (so `max_tilt` when no ray fails).
pub fn tilt_cone(
    layout: &Layout,
    opts: &ConeOptions,
    bounds: Option<&TensionBounds>,
) -> Result<Option<f64>, AnalysisError> {
    if !(opts.roll.is_finite() && opts.roll >= 0.0 && opts.roll <= PI) {
        return Err(AnalysisError::option(
            "roll",
            format!("roll = {} rad must be in [0, pi]", opts.roll),
        ));
    }
    if opts.roll_samples == 0 || opts.azimuths < 4 {
        return Err(AnalysisError::option(
            "roll samples / azimuths",
            "roll samples must be >= 1 and azimuths >= 4".into(),
        ));
    }
    if !(opts.tilt_step.is_finite() && opts.tilt_step > 1e-6) {
        return Err(AnalysisError::option(
            "tilt step",
            format!("tilt step = {} rad must be > 1e-6", opts.tilt_step),
        ));
    }
    let rolls: Vec<f64> = if opts.roll_samples == 1 {
        vec![0.0]
    } else {
        (0..opts.roll_samples)
            .map(|i| -opts.roll + 2.0 * opts.roll * i as f64 / (opts.roll_samples - 1) as f64)
            .collect()
    };
    // roll path at zero tilt, from 0 outwards to the extremes of the range
    let fine = (opts.roll / opts.tilt_step).ceil() as usize;
    for s in [-1.0, 1.0] {
        for i in 0..=fine {
            let rho = s * opts.roll * i as f64 / fine.max(1) as f64;
            if !in_workspace(layout, &tilt_roll(0.0, 0.0, rho), bounds) {
                return Ok(None);
            }
        }
    }
    if !(opts.max_tilt.is_finite() && opts.max_tilt > 0.0 && opts.max_tilt <= PI) {
        return Err(AnalysisError::option(
            "max tilt",
            format!("max tilt = {} rad must be in (0, pi]", opts.max_tilt),
        ));
    }
    let steps = (opts.max_tilt / opts.tilt_step + 1e-9).floor() as usize;
    let rays: Vec<(f64, f64)> = rolls
        .iter()
        .flat_map(|&rho| {
            (0..opts.azimuths).map(move |b| (rho, 2.0 * PI * b as f64 / opts.azimuths as f64))
        })
        .collect();
    let cone = rays
        .par_iter()
        .map(|&(rho, beta)| {
            let mut last = 0.0;
            for s in 1..=steps {
                let alpha = s as f64 * opts.tilt_step;
                if !in_workspace(layout, &tilt_roll(alpha, beta, rho), bounds) {
                    break;
                }
                last = alpha;
            }
            last
        })
        .collect::<Vec<f64>>()
        .into_iter()
        .fold(f64::INFINITY, f64::min);
    Ok(Some(cone))
}

/// Tilt maps, one per roll band: the fraction of sampled rolls of the band that are in the workspace,
/// over the tilt plane.
#[derive(Debug, Clone, PartialEq)]
pub struct TiltMaps {
    /// Half-width of the plotted tilt plane (rad).
    pub extent: f64,
    /// Cells per side.
    pub cells: usize,
    /// Roll bands `(from, to)` (rad).
    pub bands: Vec<(f64, f64)>,
    /// `values[b][iy * cells + ix]`: fraction in [0, 1] for band b at the cell whose centre is
    /// `(alpha cos beta, alpha sin beta)` = `(-extent + (ix + 0.5) d, -extent + (iy + 0.5) d)`,
    /// `d = 2 extent / cells`; NaN outside the disc `alpha <= extent`.
    pub values: Vec<Vec<f64>>,
}

/// Computes [`TiltMaps`] for `bands` (rad), sampling `rolls_per_band` rolls in each band, on all
/// cores. Calls `progress(cells)` after each row of each band.
pub fn tilt_maps(
    layout: &Layout,
    bands: &[(f64, f64)],
    extent: f64,
    cells: usize,
    rolls_per_band: usize,
    bounds: Option<&TensionBounds>,
    progress: Progress,
) -> Result<TiltMaps, AnalysisError> {
    if !(extent.is_finite() && extent > 0.0 && extent <= PI) {
        return Err(AnalysisError::option(
            "map extent",
            format!("map extent = {extent} rad must be in (0, pi]"),
        ));
    }
    if !(2..=2000).contains(&cells) || rolls_per_band == 0 {
        return Err(AnalysisError::option(
            "map cells",
            format!("map cells = {cells} must be in 2..=2000 and rolls per band >= 1"),
        ));
    }
    for (a, b) in bands {
        if !(a.is_finite() && b.is_finite() && a <= b) {
            return Err(AnalysisError::option(
                "roll band",
                format!("roll band ({a}, {b}) rad is invalid"),
            ));
        }
    }
    let d = 2.0 * extent / cells as f64;
    let mut values = Vec::with_capacity(bands.len());
    for &(lo, hi) in bands {
        let rolls: Vec<f64> = (0..rolls_per_band)
            .map(|i| lo + (hi - lo) * (i as f64 + 0.5) / rolls_per_band as f64)
            .collect();
        let rows: Vec<Vec<f64>> = (0..cells)
            .into_par_iter()
            .map(|iy| -> Result<Vec<f64>, AnalysisError> {
                let y = -extent + (iy as f64 + 0.5) * d;
                let row = (0..cells)
                    .map(|ix| {
                        let x = -extent + (ix as f64 + 0.5) * d;
                        let alpha = x.hypot(y);
                        if alpha > extent {
                            return f64::NAN;
                        }
                        let beta = y.atan2(x);
                        let ok = rolls
                            .iter()
                            .filter(|&&rho| {
                                in_workspace(layout, &tilt_roll(alpha, beta, rho), bounds)
                            })
                            .count();
                        ok as f64 / rolls.len() as f64
                    })
                    .collect();
                report(progress, cells as u64)?;
                Ok(row)
            })
            .collect::<Result<_, _>>()?;
        values.push(rows.into_iter().flatten().collect());
    }
    Ok(TiltMaps {
        extent,
        cells,
        bands: bands.to_vec(),
        values,
    })
}

/// An independent Monte-Carlo estimate of the workspace fraction of SO(3) (no connectivity):
/// `samples` uniformly distributed orientations (unit quaternions from normalised 4-D Gaussians),
/// seeded. Returns `(fraction, standard error)`.
pub fn monte_carlo_fraction(
    layout: &Layout,
    samples: usize,
    seed: u64,
    bounds: Option<&TensionBounds>,
) -> (f64, f64) {
    let chunk = 4096;
    let chunks = samples.div_ceil(chunk);
    let hits: usize = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = super::random::SplitMix64::new(
                seed ^ (c as u64).wrapping_mul(0xA076_1D64_78BD_642F),
            );
            let m = chunk.min(samples - c * chunk);
            let mut hits = 0;
            for _ in 0..m {
                let q = nalgebra::Quaternion::new(
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                    rng.normal(),
                );
                let q = nalgebra::UnitQuaternion::from_quaternion(q);
                if in_workspace(layout, &q.to_rotation_matrix(), bounds) {
                    hits += 1;
                }
            }
            hits
        })
        .sum();
    let p = hits as f64 / samples.max(1) as f64;
    (p, (p * (1.0 - p) / samples.max(1) as f64).sqrt())
}
