//! Joint dynamics (paper eq. 7, generalised as in contract section 3) and its integrator.
//!
//! ```text
//! J_F domega/dt = A t - B omega + tau_ext + tau_g + tau_f - gamma omega x (J_F omega),   J_F = R J_M R^T
//! dq/dt = 0.5 (0, omega) * q
//! ```
//!
//! The state is the unit quaternion q (M to F) and omega (rad/s, in F); the simulation never
//! integrates Euler angles. The integrator is an embedded Runge-Kutta 5(4) pair (Dormand-Prince)
//! with a PI step-size controller: the error control keeps it inside its stability region for the
//! stiff tendon modes and shortens the steps where a tendon goes slack or taut (the tension's
//! derivative jumps there). `q` is projected back to unit norm at the end of each call of [`Model::step`]. The choice
//! was made by measurement (README, "Integrator").

use crate::kinematics::tendon_geometry;
use crate::mechanics::{free_length, stiffness, stretch, tension};
use crate::rotation::{angles_from_quaternion, quaternion_from_angles, quaternion_wxyz};
use crate::{Mat3, Model, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};
use smallvec::SmallVec;

/// The mutable state of a run (everything that changes; the model holds the rest).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Orientation M to F.
    pub q: UnitQuaternion<f64>,
    /// Angular velocity of M relative to F, in F (rad/s).
    pub omega: Vec3,
    /// Simulation time (s).
    pub time: f64,
    /// Integrator memory: the step size (s) the error control proposes for the next step (0 = none yet).
    pub step_hint: f64,
}

/// Inputs, held constant over a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// Actuator positions h_n (m), a pull positive. Length N.
    pub h: Vec<f64>,
    /// External torque on the ball, in F (N.m).
    pub tau_ext: Vec3,
}

impl Inputs {
    /// All actuators at 0 and no external torque.
    pub fn zeros(n: usize) -> Inputs {
        Inputs {
            h: vec![0.0; n],
            tau_ext: Vec3::zeros(),
        }
    }
}

/// The observable quantities at a state.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// `[theta1, theta2, theta3]` (rad), contract section 1.
    pub theta: [f64; 3],
    /// Angular velocity in F (rad/s).
    pub omega: Vec3,
    /// `[w, x, y, z]`, `w >= 0`.
    pub q: [f64; 4],
    /// Tendon tensions (N).
    pub tensions: Vec<f64>,
    /// Arc lengths on the ball L_n (m), eq. 1.
    pub arc_lengths: Vec<f64>,
    /// `min_n sin(phi_n)`.
    pub singularity_margin: f64,
}

/// What a step did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepReport {
    /// Accepted internal steps.
    pub accepted: u32,
    /// Rejected internal steps.
    pub rejected: u32,
    /// Right-hand-side evaluations.
    pub evaluations: u32,
}

/// Why a step or an evaluation was refused. The state is left as it was.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// An input or state value is NaN or infinite.
    #[error("{name} = {value} is not finite")]
    NotFinite {
        /// Variable name (`h2`, `tau_ext_x`, `q_w`, `omega_y`, `dt`).
        name: String,
        /// Its value.
        value: f64,
    },
    /// Wrong number of actuator positions.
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
        /// h (m).
        h: f64,
        /// The free length (m).
        free: f64,
    },
    /// dt must be finite and > 0.
    #[error("step size dt = {0} s is invalid: it must be finite and > 0")]
    BadStep(f64),
    /// The quaternion state is zero or not finite.
    #[error("the orientation quaternion has zero norm")]
    ZeroQuaternion,
    /// The error control could not meet the tolerance.
    #[error("the integrator could not meet its tolerance at t = {time} s (step size fell to {step:.3e} s)")]
    StepTooSmall {
        /// Time reached (s).
        time: f64,
        /// Last step size tried (s).
        step: f64,
    },
}

/// Per-tendon quantities fixed while the inputs are held: h_n, k_n(h_n), L0_n.
#[derive(Debug, Clone, Copy)]
struct Drive {
    h: f64,
    k: f64,
    l0: f64,
}

type Drives = SmallVec<[Drive; 8]>;
type Y = [f64; 7];

/// Maximum accepted + rejected internal steps in one call of [`Model::step`].
pub const MAX_INTERNAL_STEPS: u32 = 10_000_000;

impl Model {
    /// A state at rest or moving: orientation from `theta = [theta1, theta2, theta3]` (rad), angular
    /// velocity `omega` (rad/s, F), time 0.
    pub fn initial_state(&self, theta: [f64; 3], omega: Vec3) -> State {
        State {
            q: quaternion_from_angles(theta),
            omega,
            time: 0.0,
            step_hint: 0.0,
        }
    }

    /// Checks inputs: length N, finite, and a positive free length for every tendon.
    pub fn check_inputs(&self, inputs: &Inputs) -> Result<(), StepError> {
        self.drives(inputs).map(|_| ())
    }

    fn drives(&self, inputs: &Inputs) -> Result<Drives, StepError> {
        let n = self.n_tendons();
        if inputs.h.len() != n {
            return Err(StepError::WrongLength {
                expected: n,
                got: inputs.h.len(),
            });
        }
        for (name, v) in ["tau_ext_x", "tau_ext_y", "tau_ext_z"].iter().zip(inputs.tau_ext.iter()) {
            if !v.is_finite() {
                return Err(StepError::NotFinite {
                    name: name.to_string(),
                    value: *v,
                });
            }
        }
        let p = &self.params;
        let mut d = Drives::new();
        for (i, (&h, &l0)) in inputs.h.iter().zip(&self.rest_lengths).enumerate() {
            if !h.is_finite() {
                return Err(StepError::NotFinite {
                    name: format!("h{}", i + 1),
                    value: h,
                });
            }
            let free = free_length(p.l_route, l0, h);
            if free <= 0.0 {
                return Err(StepError::NoFreeLength {
                    tendon: i + 1,
                    h,
                    free,
                });
            }
            d.push(Drive {
                h,
                k: stiffness(p.ea, p.l_route, l0, h),
                l0,
            });
        }
        Ok(d)
    }

    /// The tendon torque `A t` (N.m, F) at rotation matrix `rm` (M to F): normalised eq. 3 summed (eq. 6).
    #[inline(always)]
    fn tendon_torque(&self, rm: &Mat3, drives: &Drives) -> Vec3 {
        let layout = &self.params.layout;
        let r = layout.radius();
        let mut tau = Vec3::zeros();
        for ((o, i), d) in layout.origins().iter().zip(layout.insertions()).zip(drives) {
            let a = rm * i;
            let w = a.cross(o);
            let wn = w.norm();
            let l = r * wn.atan2(a.dot(o));
            let s = stretch(d.h, d.l0, l);
            if s > 0.0 && wn > 0.0 {
                tau += w * (r * d.k * s / wn);
            }
        }
        tau
    }

    /// The right-hand side of eq. 7 (generalised) on `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]`.
    #[inline(always)]
    fn rhs(&self, y: &Y, drives: &Drives, tau_ext: &Vec3) -> Y {
        let p = &self.params;
        let qr = Quaternion::new(y[0], y[1], y[2], y[3]);
        let rm = UnitQuaternion::new_normalize(qr).to_rotation_matrix().into_inner();
        let omega = Vec3::new(y[4], y[5], y[6]);
        let mut tau = self.tendon_torque(&rm, drives) + tau_ext - p.damping.component_mul(&omega);
        if p.link_mass != 0.0 {
            tau += (rm * p.com).cross(&self.weight);
        }
        if p.gyroscopic {
            let jw = rm * (p.inertia * (rm.transpose() * omega));
            tau -= omega.cross(&jw);
        }
        let domega = rm * (self.inertia_inv * (rm.transpose() * tau));
        // dq/dt = 0.5 (0, omega) * q  (omega in F: left multiplication)
        let dq = Quaternion::from_parts(0.0, omega) * qr * 0.5;
        [dq.w, dq.i, dq.j, dq.k, domega.x, domega.y, domega.z]
    }

    /// Model exchange: `dy/dt` for `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` at the given
    /// inputs. The rotation uses the normalised q; dq/dt is that of the q given.
    pub fn derivatives(&self, y: &[f64; 7], inputs: &Inputs) -> Result<[f64; 7], StepError> {
        check_state(y)?;
        let drives = self.drives(inputs)?;
        Ok(self.rhs(y, &drives, &inputs.tau_ext))
    }

    /// Stretches `s_n` (m) at orientation q and inputs (contract section 2): tendon n is slack when
    /// `s_n <= 0`. Their sign changes are the model-exchange event indicators.
    pub fn stretches(&self, q: &UnitQuaternion<f64>, inputs: &Inputs) -> Vec<f64> {
        let rot = q.to_rotation_matrix();
        (0..self.n_tendons())
            .map(|n| {
                let g = tendon_geometry(self.layout(), &rot, n);
                stretch(inputs.h[n], self.rest_lengths[n], g.arc_length)
            })
            .collect()
    }

    /// The outputs at a state and inputs (inputs are needed for the tensions).
    pub fn outputs(&self, state: &State, inputs: &Inputs) -> Outputs {
        let rot = state.q.to_rotation_matrix();
        let p = &self.params;
        let mut tensions = Vec::with_capacity(self.n_tendons());
        let mut arc_lengths = Vec::with_capacity(self.n_tendons());
        let mut margin = f64::INFINITY;
        for n in 0..self.n_tendons() {
            let g = tendon_geometry(self.layout(), &rot, n);
            let l0 = self.rest_lengths[n];
            let h = inputs.h.get(n).copied().unwrap_or(0.0);
            let k = stiffness(p.ea, p.l_route, l0, h);
            tensions.push(tension(k, stretch(h, l0, g.arc_length)));
            arc_lengths.push(g.arc_length);
            margin = margin.min(g.sin_phi);
        }
        Outputs {
            theta: angles_from_quaternion(&state.q),
            omega: state.omega,
            q: quaternion_wxyz(&state.q),
            tensions,
            arc_lengths,
            singularity_margin: margin,
        }
    }

    /// Total mechanical energy (J) at fixed inputs: kinetic `0.5 omega . J_F omega`, elastic
    /// `sum 0.5 k_n max(0, s_n)^2`, and gravitational `-m g . (R c)`. Conserved with B = 0, gamma = 1,
    /// no external torque and the inputs held.
    pub fn energy(&self, state: &State, inputs: &Inputs) -> Result<f64, StepError> {
        let drives = self.drives(inputs)?;
        let p = &self.params;
        let rot = state.q.to_rotation_matrix();
        let rm = rot.matrix();
        let jf_w = rm * (p.inertia * (rm.transpose() * state.omega));
        let mut e = 0.5 * state.omega.dot(&jf_w) - self.weight.dot(&(rm * p.com));
        for (n, d) in drives.iter().enumerate() {
            let g = tendon_geometry(self.layout(), &rot, n);
            let s = stretch(d.h, d.l0, g.arc_length).max(0.0);
            e += 0.5 * d.k * s * s;
        }
        Ok(e)
    }

    /// Advances `state` by `dt` (s) with `inputs` held (zero-order hold), to the integrator's
    /// tolerance. Accurate for any dt (tested from 1e-5 s to 0.1 s): the internal steps adapt, and
    /// how a run is cut into calls changes the result only within the tolerance. On error the state is
    /// left unchanged.
    pub fn step(&self, state: &mut State, dt: f64, inputs: &Inputs) -> Result<StepReport, StepError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StepError::BadStep(dt));
        }
        let drives = self.drives(inputs)?;
        let y0 = pack(state);
        check_state(&y0)?;
        let (y, hint, report) =
            self.integrate(y0, state.time, dt, state.step_hint, &drives, &inputs.tau_ext)?;
        // project back onto unit quaternions (dq/dt = 0.5 (0, omega) q preserves |q| exactly, so this
        // removes only the integrator's round-off and truncation drift)
        let q = UnitQuaternion::new_normalize(Quaternion::new(y[0], y[1], y[2], y[3]));
        state.q = q;
        state.omega = Vec3::new(y[4], y[5], y[6]);
        state.time += dt;
        state.step_hint = hint;
        Ok(report)
    }

    #[allow(clippy::too_many_arguments)]
    fn integrate(
        &self,
        mut y: Y,
        t0: f64,
        dt: f64,
        hint: f64,
        drives: &Drives,
        tau_ext: &Vec3,
    ) -> Result<(Y, f64, StepReport), StepError> {
        let tol = self.params.tolerance;
        let mut rep = StepReport::default();
        let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
        let mut t = 0.0;
        let mut k1 = self.rhs(&y, drives, tau_ext);
        rep.evaluations += 1;
        let mut err_prev: f64 = 1e-4;
        let mut proposal = h;
        while t < dt {
            let remaining = dt - t;
            let last = h >= remaining * (1.0 - 1e-12);
            let hs = if last { remaining } else { h };
            let (y_new, k7, err) = self.dopri_step(&y, &k1, hs, drives, tau_ext, &tol);
            rep.evaluations += 6;
            if !err.is_finite() {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: hs,
                });
            }
            if err <= 1.0 {
                // PI controller (Hairer, Norsett & Wanner II.4), beta = 0.04
                let fac = (0.9 * err.max(1e-10).powf(-0.7 / 5.0) * err_prev.powf(0.4 / 5.0)).clamp(0.2, 5.0);
                err_prev = err.max(1e-4);
                proposal = hs * fac;
                t = if last { dt } else { t + hs };
                y = y_new;
                k1 = k7;
                rep.accepted += 1;
                if last && hs < h {
                    // the step was cut short to land on dt: keep the longer step the controller was on
                    proposal = proposal.max(h);
                }
                h = proposal;
            } else {
                rep.rejected += 1;
                let fac = (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
                h = hs * fac;
            }
            if rep.accepted + rep.rejected > MAX_INTERNAL_STEPS || h < 1e-14 * (1.0 + (t0 + t).abs()) {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: h,
                });
            }
        }
        Ok((y, proposal, rep))
    }

    /// One Dormand-Prince 5(4) step: the 5th-order solution, the derivative there (FSAL) and the
    /// scaled RMS error norm.
    #[inline(always)]
    fn dopri_step(&self, y: &Y, k1: &Y, h: f64, drives: &Drives, tau_ext: &Vec3, tol: &crate::Tolerance) -> (Y, Y, f64) {
        const C2: f64 = 1.0 / 5.0;
        const A21: f64 = 1.0 / 5.0;
        const A31: f64 = 3.0 / 40.0;
        const A32: f64 = 9.0 / 40.0;
        const A41: f64 = 44.0 / 45.0;
        const A42: f64 = -56.0 / 15.0;
        const A43: f64 = 32.0 / 9.0;
        const A51: f64 = 19372.0 / 6561.0;
        const A52: f64 = -25360.0 / 2187.0;
        const A53: f64 = 64448.0 / 6561.0;
        const A54: f64 = -212.0 / 729.0;
        const A61: f64 = 9017.0 / 3168.0;
        const A62: f64 = -355.0 / 33.0;
        const A63: f64 = 46732.0 / 5247.0;
        const A64: f64 = 49.0 / 176.0;
        const A65: f64 = -5103.0 / 18656.0;
        const B1: f64 = 35.0 / 384.0;
        const B3: f64 = 500.0 / 1113.0;
        const B4: f64 = 125.0 / 192.0;
        const B5: f64 = -2187.0 / 6784.0;
        const B6: f64 = 11.0 / 84.0;
        const E1: f64 = 71.0 / 57600.0;
        const E3: f64 = -71.0 / 16695.0;
        const E4: f64 = 71.0 / 1920.0;
        const E5: f64 = -17253.0 / 339200.0;
        const E6: f64 = 22.0 / 525.0;
        const E7: f64 = -1.0 / 40.0;
        let _ = C2;
        let comb = |f: &dyn Fn(usize) -> f64| -> Y { std::array::from_fn(f) };
        let y2 = comb(&|i| y[i] + h * A21 * k1[i]);
        let k2 = self.rhs(&y2, drives, tau_ext);
        let y3 = comb(&|i| y[i] + h * (A31 * k1[i] + A32 * k2[i]));
        let k3 = self.rhs(&y3, drives, tau_ext);
        let y4 = comb(&|i| y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]));
        let k4 = self.rhs(&y4, drives, tau_ext);
        let y5 = comb(&|i| y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]));
        let k5 = self.rhs(&y5, drives, tau_ext);
        let y6 = comb(&|i| y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]));
        let k6 = self.rhs(&y6, drives, tau_ext);
        let yn = comb(&|i| y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]));
        let k7 = self.rhs(&yn, drives, tau_ext);
        let mut acc = 0.0;
        for i in 0..7 {
            let e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = tol.atol + tol.rtol * y[i].abs().max(yn[i].abs());
            acc += (e / sc) * (e / sc);
        }
        (yn, k7, (acc / 7.0).sqrt())
    }
}

fn pack(s: &State) -> Y {
    [s.q.w, s.q.i, s.q.j, s.q.k, s.omega.x, s.omega.y, s.omega.z]
}

fn check_state(y: &Y) -> Result<(), StepError> {
    const NAMES: [&str; 7] = ["q_w", "q_x", "q_y", "q_z", "omega_x", "omega_y", "omega_z"];
    for (n, v) in NAMES.iter().zip(y) {
        if !v.is_finite() {
            return Err(StepError::NotFinite {
                name: n.to_string(),
                value: *v,
            });
        }
    }
    if y[0] == 0.0 && y[1] == 0.0 && y[2] == 0.0 && y[3] == 0.0 {
        return Err(StepError::ZeroQuaternion);
    }
    Ok(())
}
