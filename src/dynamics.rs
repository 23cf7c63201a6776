//! Joint dynamics (paper eq. 7, generalised as in contract section 3) and its integrator.
//!
//! ```text
//! J_F domega/dt = A t - B omega + tau_ext + tau_g + tau_f - gamma omega x (J_F omega),   J_F = R J_M R^T
//! dq/dt = 0.5 (0, omega) * q
//! ```
//!
//! (contract section 3; eq. 7 of the paper with the gyroscopic term, damping, gravity and an external
//! torque). The state is the unit quaternion q (M to F) and omega (rad/s, in F); the simulation never
//! integrates Euler angles.
//!
//! # Integrators
//!
//! The tendon modes are stiff (|lambda| ~ 2000-3000 1/s for the prototype) while the commanded motion
//! is slow. [`Method::Rodas4`] is the L-stable, stiffly accurate Rosenbrock method
//! of order 4(3) of Hairer & Wanner (rodas.f), with the Jacobian of the right-hand side formed once
//! per step (q columns by finite differences, omega columns analytically). Its step is limited by
//! accuracy, not stability, and the error control shortens it where a tendon goes slack or taut (the
//! tension's derivative jumps there). [`Method::Dopri5`], the explicit Dormand-Prince 5(4) pair with a
//! PI controller, stays selectable ([`crate::Tolerance::method`]); it is stability-limited to steps
//! of about 1 ms on the prototype, but its steps are cheaper. The default, [`Method::Auto`], picks the
//! measured winner: RODAS4 for smooth inputs ([`Model::advance`]) at `rtol >= 1e-3`, DOPRI5 for
//! held inputs ([`Model::step`]) and tighter tolerances. `q` is projected back to unit norm at the end of each call of
//! [`Model::step`] / [`Model::advance`]. Both are deterministic: the result depends only on the state
//! (including [`State::step_hint`]), the inputs and dt. The choice was made by measurement
//! (`cargo run --release --example integrator_study`).
//!
//! # Dry friction
//!
//! With [`crate::model::Friction`] set (`tau_f` of contract section 3; off by default, where the
//! code path above runs unchanged, bit for bit), the ball-socket friction the paper could not
//! simulate (sections II.C and III.A: the plateau at each reversal in Fig. 4) is integrated by
//! DOPRI5 with event location, whatever the method: `|tau_f| <= mu r N`, N = |net tendon force
//! on the ball| (`mu_s` stuck, `mu_k` sliding, isotropic in 3-D). Stuck is `omega == 0` exactly,
//! so [`State`] needs no new field. Sliding starts when the torque of everything else exceeds
//! `mu_s r N` and stops where the velocity reaches zero (located within the internal step).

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

/// The integration method ([`crate::Tolerance::method`]).
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
pub enum Method {
    /// The measured winner for each case (`cargo run --release --example integrator_study`):
    /// [`Method::Rodas4`] for [`Model::advance`] (smooth inputs) at `rtol >= 1e-3`, where its
    /// steps are no longer limited by the stiff modes; [`Method::Dopri5`] otherwise (held inputs
    /// restart a tendon transient at every call, and tight tolerances limit both methods by
    /// accuracy, where DOPRI5's cheaper steps win).
    #[default]
    Auto,
    /// Rosenbrock RODAS4 (order 4(3), L-stable, stiffly accurate): steps over the stiff tendon modes.
    Rodas4,
    /// Explicit Dormand-Prince 5(4) with PI step control: stability-limited on stiff tendons.
    Dopri5,
}
type Y = [f64; 7];

/// [`Method::Auto`] uses RODAS4 in [`Model::advance`] from this relative tolerance up (measured
/// crossover on the README benchmark: DOPRI5 is faster at 1e-4, RODAS4 at 1e-3).
pub const AUTO_RODAS_RTOL: f64 = 1e-3;

/// While stuck under a time-varying signal ([`Model::advance`]), the stick condition is checked at
/// this interval (s) and the breakaway time then bisected.
pub const STICK_SCAN: f64 = 1e-3;

/// Bisection steps for the breakaway direction with an anisotropic inertia.
const BREAKAWAY_ITERATIONS: usize = 60;

/// While sliding, a step of length h is taken with RODAS4 instead of DOPRI5 when
/// `h mu_k r N |J^-1| > FRICTION_STIFF |omega|`: DOPRI5's stability interval on the negative real
/// axis ends near 3.3, so beyond it the friction's stiffness, not the accuracy, would set the step.
pub const FRICTION_STIFF: f64 = 1.0;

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
        for (name, v) in ["tau_ext_x", "tau_ext_y", "tau_ext_z"]
            .iter()
            .zip(inputs.tau_ext.iter())
        {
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
        let rm = rotation_matrix(y);
        let omega = Vec3::new(y[4], y[5], y[6]);
        let tau = self.tendon_torque(&rm, drives) + tau_ext - p.damping.component_mul(&omega);
        self.derivative(y, &rm, &omega, self.with_body_torques(tau, &rm, &omega))
    }

    /// `tau` plus the link's weight `(R c) x W` and minus the gyroscopic torque
    /// `omega x (J_F omega)` (N.m, F).
    #[inline(always)]
    fn with_body_torques(&self, mut tau: Vec3, rm: &Mat3, omega: &Vec3) -> Vec3 {
        let p = &self.params;
        if p.link_mass != 0.0 {
            tau += (rm * p.com).cross(&self.weight);
        }
        if p.gyroscopic {
            let jw = rm * (p.inertia * (rm.transpose() * omega));
            tau -= omega.cross(&jw);
        }
        tau
    }

    /// `dy/dt` from the total torque `tau` (N.m, F): `domega = J_F^-1 tau` (eq. 7) and
    /// `dq/dt = 0.5 (0, omega) * q` (omega in F: left multiplication).
    #[inline(always)]
    fn derivative(&self, y: &Y, rm: &Mat3, omega: &Vec3, tau: Vec3) -> Y {
        let domega = rm * (self.inertia_inv * (rm.transpose() * tau));
        let (w, qx, qy, qz) = (y[0], y[1], y[2], y[3]);
        let (ox, oy, oz) = (0.5 * omega.x, 0.5 * omega.y, 0.5 * omega.z);
        [
            -(ox * qx + oy * qy + oz * qz),
            w * ox + (oy * qz - oz * qy),
            w * oy + (oz * qx - ox * qz),
            w * oz + (ox * qy - oy * qx),
            domega.x,
            domega.y,
            domega.z,
        ]
    }

    /// Model exchange: `dy/dt` for `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` at the given
    /// inputs. The rotation uses the normalised q; dq/dt is that of the q given.
    pub fn derivatives(&self, y: &[f64; 7], inputs: &Inputs) -> Result<[f64; 7], StepError> {
        check_state(y)?;
        let drives = self.drives(inputs)?;
        if self.params.friction.is_on() {
            let omega = Vec3::new(y[4], y[5], y[6]);
            let dir = if omega == Vec3::zeros() {
                match self.breakaway(y, &drives, &inputs.tau_ext) {
                    Some(d) => d,
                    None => return Ok([0.0; 7]),
                }
            } else {
                omega / omega.norm()
            };
            return Ok(self.rhs_friction(y, &drives, &inputs.tau_ext, &dir));
        }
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
    pub fn step(
        &self,
        state: &mut State,
        dt: f64,
        inputs: &Inputs,
    ) -> Result<StepReport, StepError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StepError::BadStep(dt));
        }
        let mut drives = self.drives(inputs)?;
        self.run_integrator(state, dt, &Held, &mut drives, inputs.tau_ext)
    }

    /// Advances `state` by `dt` (s) with actuator positions and external torque that vary within
    /// the step, as given by `signal` (evaluated at every stage of the integrator; times are absolute,
    /// from `state.time`). Use it for smooth commands: the error control then takes long steps where
    /// a held input would excite the tendon modes at every hold. On error the state is unchanged.
    pub fn advance<S: InputSignal>(
        &self,
        state: &mut State,
        dt: f64,
        signal: &S,
    ) -> Result<StepReport, StepError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(StepError::BadStep(dt));
        }
        let n = self.n_tendons();
        let mut inputs = Inputs::zeros(n);
        for t in [state.time, state.time + 0.5 * dt, state.time + dt] {
            signal.h(t, &mut inputs.h);
            inputs.tau_ext = signal.tau_ext(t);
            self.check_inputs(&inputs)?;
        }
        let mut drives = self.drives(&inputs)?;
        self.run_integrator(state, dt, &Signal(signal), &mut drives, inputs.tau_ext)
    }

    fn run_integrator<E: Excite>(
        &self,
        state: &mut State,
        dt: f64,
        e: &E,
        drives: &mut Drives,
        mut tau: Vec3,
    ) -> Result<StepReport, StepError> {
        let y0 = pack(state);
        check_state(&y0)?;
        let (y, hint, report) =
            self.integrate(y0, state.time, dt, state.step_hint, e, drives, &mut tau)?;
        // project back onto unit quaternions (dq/dt = 0.5 (0, omega) q preserves |q| exactly, so this
        // removes only the integrator's round-off and truncation drift)
        state.q = UnitQuaternion::new_normalize(Quaternion::new(y[0], y[1], y[2], y[3]));
        state.omega = Vec3::new(y[4], y[5], y[6]);
        state.time += dt;
        state.step_hint = hint;
        Ok(report)
    }

    /// Dispatches to the integrator chosen by [`crate::Tolerance::method`].
    #[allow(clippy::too_many_arguments)]
    fn integrate<E: Excite>(
        &self,
        y: Y,
        t0: f64,
        dt: f64,
        hint: f64,
        e: &E,
        drives: &mut Drives,
        tau: &mut Vec3,
    ) -> Result<(Y, f64, StepReport), StepError> {
        let tol = self.params.tolerance;
        if self.params.friction.is_on() {
            return self.integrate_friction(y, t0, dt, hint, e, drives, tau);
        }
        let rodas = match tol.method {
            Method::Auto => E::VARYING && tol.rtol >= AUTO_RODAS_RTOL,
            Method::Rodas4 => true,
            Method::Dopri5 => false,
        };
        if rodas {
            self.integrate_rodas(y, t0, dt, hint, e, drives, tau)
        } else {
            self.integrate_dopri(y, t0, dt, hint, e, drives, tau)
        }
    }

    /// The Jacobian `df/dy` of [`Model::rhs`] at `y` (with `f0 = f(y)`). `d(domega)/dq` by forward
    /// differences along the three rotations `q -> q + (delta/2) (0, e_j) * q` (3 evaluations; they
    /// carry the tendon stiffness, whose derivative jumps where a tendon goes slack), mapped to q by
    /// `dphi = 2 vec(dq * conj(q)) / |q|^2` (the rotation ignores |q|); everything else analytically
    /// (dq/dq = 0.5 L(omega), dq/domega, damping and the gyroscopic term).
    fn jacobian(&self, y: &Y, f0: &Y, drives: &Drives, tau_ext: &Vec3) -> [[f64; 7]; 7] {
        let (w, qv) = (y[0], Vec3::new(y[1], y[2], y[3]));
        let mut g = Mat3::zeros(); // d(domega)/dphi, phi a small rotation in F
        for j in 0..3 {
            let mut e = Vec3::zeros();
            e[j] = 0.5 * SQRT_EPS;
            // (0, e) * q = (-e . qv, w e + e x qv)
            let v = e * w + e.cross(&qv);
            let yp = [
                w - e.dot(&qv),
                qv.x + v.x,
                qv.y + v.y,
                qv.z + v.z,
                y[4],
                y[5],
                y[6],
            ];
            let fp = self.rhs(&yp, drives, tau_ext);
            for i in 0..3 {
                g[(i, j)] = (fp[4 + i] - f0[4 + i]) / SQRT_EPS;
            }
        }
        self.jacobian_with(y, &g, None)
    }

    /// The Jacobian from `g = d(domega)/d(phi)` (1/s^2, phi a small rotation in F, left
    /// multiplied): mapped to q, plus the analytic q and omega parts, and `dtau_domega`, a further
    /// `d tau/d omega` (N.m.s, F) such as the friction's, added to damping and the gyroscopic term.
    #[inline(always)]
    fn jacobian_with(&self, y: &Y, g: &Mat3, dtau_domega: Option<Mat3>) -> [[f64; 7]; 7] {
        let mut jac = [[0.0; 7]; 7];
        let (w, qv) = (y[0], Vec3::new(y[1], y[2], y[3]));
        // dphi/dq (3x4): columns -qv (for q_w) and w e_i + qv x e_i (for q_i), times 2/|q|^2
        let s2 = 2.0 / (w * w + qv.norm_squared());
        let mut pm = nalgebra::Matrix3x4::<f64>::zeros();
        pm.set_column(0, &(-qv * s2));
        for i in 0..3 {
            let mut e = Vec3::zeros();
            e[i] = 1.0;
            pm.set_column(1 + i, &((e * w + qv.cross(&e)) * s2));
        }
        let dwq = g * pm;
        let (ox, oy, oz) = (0.5 * y[4], 0.5 * y[5], 0.5 * y[6]);
        let lq = [
            [0.0, -ox, -oy, -oz],
            [ox, 0.0, -oz, oy],
            [oy, oz, 0.0, -ox],
            [oz, -oy, ox, 0.0],
        ];
        for i in 0..4 {
            jac[i][..4].copy_from_slice(&lq[i]);
        }
        for i in 0..3 {
            for j in 0..4 {
                jac[4 + i][j] = dwq[(i, j)];
            }
        }
        // dq/domega: d/domega_j of 0.5 (0, omega) * q = 0.5 (-qv_j, q_w e_j + e_j x qv)
        let p = &self.params;
        let rm = rotation_matrix(y);
        let jf = rm * p.inertia * rm.transpose();
        let jf_inv = rm * self.inertia_inv * rm.transpose();
        let omega = Vec3::new(y[4], y[5], y[6]);
        // d tau / d omega = -B - ([omega]x J_F - [J_F omega]x)
        let mut dtau = -Mat3::from_diagonal(&p.damping);
        if p.gyroscopic {
            dtau -= omega.cross_matrix() * jf - (jf * omega).cross_matrix();
        }
        if let Some(extra) = dtau_domega {
            dtau += extra;
        }
        let dw = jf_inv * dtau;
        for j in 0..3 {
            let mut ej = Vec3::zeros();
            ej[j] = 1.0;
            let v = ej * y[0] + ej.cross(&qv);
            jac[0][4 + j] = -0.5 * qv[j];
            jac[1][4 + j] = 0.5 * v.x;
            jac[2][4 + j] = 0.5 * v.y;
            jac[3][4 + j] = 0.5 * v.z;
            for i in 0..3 {
                jac[4 + i][4 + j] = dw[(i, j)];
            }
        }
        jac
    }

    /// The error-controlled RODAS4 loop (Hairer & Wanner II, section IV.7; the `rodas.f` method 1
    /// coefficients): 6 stages, order 4 with an embedded order-3 solution, L-stable and stiffly
    /// accurate, so the stiff tendon modes (|lambda| ~ 2000 1/s) are damped for any step instead of
    /// limiting it. One Jacobian per accepted step point (reused after a rejection there).
    #[allow(clippy::too_many_arguments)]
    fn integrate_rodas<E: Excite>(
        &self,
        mut y: Y,
        t0: f64,
        dt: f64,
        hint: f64,
        e: &E,
        drives: &mut Drives,
        tau: &mut Vec3,
    ) -> Result<(Y, f64, StepReport), StepError> {
        let tol = self.params.tolerance;
        let mut rep = StepReport::default();
        let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
        let mut t = 0.0;
        let mut proposal = h;
        let mut point: Option<([[f64; 7]; 7], Y, Y)> = None;
        let mut rejected_here = false;
        while t < dt {
            let remaining = dt - t;
            let last = h >= remaining * (1.0 - 1e-12);
            let hs = if last { remaining } else { h };
            let (jac, f0, ft) = match point {
                Some(p) => p,
                None => {
                    let tt = t0 + t;
                    if E::VARYING {
                        e.set(self, tt, drives, tau);
                    }
                    let f0 = self.rhs(&y, drives, tau);
                    let jac = self.jacobian(&y, &f0, drives, tau);
                    rep.evaluations += 4;
                    let f = |y: &Y, d: &Drives, tq: &Vec3| self.rhs(y, d, tq);
                    let ft = self.time_derivative(&f, e, tt, &y, &f0, drives, tau, &mut rep);
                    let p = (jac, f0, ft);
                    point = Some(p);
                    p
                }
            };
            let f = |y: &Y, d: &Drives, tq: &Vec3| self.rhs(y, d, tq);
            let step = self.rodas_step(
                &f,
                None,
                e,
                t0 + t,
                &y,
                &f0,
                &jac,
                &ft,
                hs,
                drives,
                tau,
                &tol,
            );
            rep.evaluations += 5;
            match step {
                Some((y_new, err)) if err <= 1.0 => {
                    let fac = (0.9 * err.max(1e-10).powf(-0.25)).clamp(0.2, 6.0);
                    let fac = if rejected_here { fac.min(1.0) } else { fac };
                    proposal = hs * fac;
                    t = if last { dt } else { t + hs };
                    y = y_new;
                    point = None;
                    rejected_here = false;
                    rep.accepted += 1;
                    if last && hs < h {
                        proposal = proposal.max(h);
                    }
                    h = proposal;
                }
                other => {
                    rep.rejected += 1;
                    rejected_here = true;
                    let fac = match other {
                        Some((_, err)) if err.is_finite() => {
                            (0.9 * err.powf(-0.25)).clamp(0.1, 0.5)
                        }
                        _ => 0.1,
                    };
                    h = hs * fac;
                }
            }
            if rep.accepted + rep.rejected > MAX_INTERNAL_STEPS
                || h < 1e-14 * (1.0 + (t0 + t).abs())
            {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: h,
                });
            }
        }
        Ok((y, proposal, rep))
    }

    /// `df/dt` at `y` and absolute time `tt` (with `f0 = f(y)` there), by a forward difference in
    /// time: the signal moves the drives. Zero for held inputs.
    #[allow(clippy::too_many_arguments)]
    fn time_derivative<E: Excite, F: Fn(&Y, &Drives, &Vec3) -> Y>(
        &self,
        rhs: &F,
        e: &E,
        tt: f64,
        y: &Y,
        f0: &Y,
        drives: &mut Drives,
        tau: &mut Vec3,
        rep: &mut StepReport,
    ) -> Y {
        let mut ft = [0.0; 7];
        if E::VARYING {
            let d = ((tt + 1e-6) - tt).max(f64::MIN_POSITIVE);
            e.set(self, tt + d, drives, tau);
            let fp = rhs(y, drives, tau);
            rep.evaluations += 1;
            for i in 0..7 {
                ft[i] = (fp[i] - f0[i]) / d;
            }
            e.set(self, tt, drives, tau);
        }
        ft
    }

    /// One RODAS4 step of size `h` from `y` at absolute time `t`: the new state and the scaled RMS
    /// norm of the embedded error; `None` when `I/(h gamma) - J` is singular.
    #[allow(clippy::too_many_arguments, clippy::excessive_precision)]
    fn rodas_step<E: Excite, F: Fn(&Y, &Drives, &Vec3) -> Y>(
        &self,
        rhs: &F,
        filter: Option<&Mat3>,
        e: &E,
        t: f64,
        y: &Y,
        f0: &Y,
        jac: &[[f64; 7]; 7],
        ft: &Y,
        h: f64,
        drives: &mut Drives,
        tau_ext: &mut Vec3,
        tol: &crate::Tolerance,
    ) -> Option<(Y, f64)> {
        const GAMMA: f64 = 0.25;
        const C: [f64; 3] = [0.386, 0.21, 0.63];
        const D: [f64; 4] = [0.25, -0.1043, 0.1035, -0.3620000000000023e-01];
        const A21: f64 = 1.544;
        const A31: f64 = 0.9466785280815826;
        const A32: f64 = 0.2557011698983284;
        const A41: f64 = 0.3314825187068521e+01;
        const A42: f64 = 0.2896124015972201e+01;
        const A43: f64 = 0.9986419139977817;
        const A51: f64 = 0.1221224509226641e+01;
        const A52: f64 = 0.6019134481288629e+01;
        const A53: f64 = 0.1253708332932087e+02;
        const A54: f64 = -0.6878860361058950;
        const C21: f64 = -0.5668800000000000e+01;
        const C31: f64 = -0.2430093356833875e+01;
        const C32: f64 = -0.2063599157091915;
        const C41: f64 = -0.1073529058151375;
        const C42: f64 = -0.9594562251023355e+01;
        const C43: f64 = -0.2047028614809616e+02;
        const C51: f64 = 0.7496443313967647e+01;
        const C52: f64 = -0.1024680431464352e+02;
        const C53: f64 = -0.3399990352819905e+02;
        const C54: f64 = 0.1170890893206160e+02;
        const C61: f64 = 0.8083246795921522e+01;
        const C62: f64 = -0.7981132988064893e+01;
        const C63: f64 = -0.3152159432874371e+02;
        const C64: f64 = 0.1631930543123136e+02;
        const C65: f64 = -0.6058818238834054e+01;
        let mut m = [[0.0; 7]; 7];
        let fac = 1.0 / (h * GAMMA);
        for i in 0..7 {
            for j in 0..7 {
                m[i][j] = -jac[i][j];
            }
            m[i][i] += fac;
        }
        let lu = Lu7::new(m)?;
        let at = |c: f64, drives: &mut Drives, tau: &mut Vec3| {
            if E::VARYING {
                e.set(self, t + c * h, drives, tau);
            }
        };
        let hi = 1.0 / h;
        let u1 = lu.solve(comb7(|i| f0[i] + h * D[0] * ft[i]));
        let y2 = comb7(|i| y[i] + A21 * u1[i]);
        at(C[0], drives, tau_ext);
        let f = rhs(&y2, drives, tau_ext);
        let u2 = lu.solve(comb7(|i| f[i] + hi * C21 * u1[i] + h * D[1] * ft[i]));
        let y3 = comb7(|i| y[i] + A31 * u1[i] + A32 * u2[i]);
        at(C[1], drives, tau_ext);
        let f = rhs(&y3, drives, tau_ext);
        let u3 = lu.solve(comb7(|i| {
            f[i] + hi * (C31 * u1[i] + C32 * u2[i]) + h * D[2] * ft[i]
        }));
        let y4 = comb7(|i| y[i] + A41 * u1[i] + A42 * u2[i] + A43 * u3[i]);
        at(C[2], drives, tau_ext);
        let f = rhs(&y4, drives, tau_ext);
        let u4 = lu.solve(comb7(|i| {
            f[i] + hi * (C41 * u1[i] + C42 * u2[i] + C43 * u3[i]) + h * D[3] * ft[i]
        }));
        let y5 = comb7(|i| y[i] + A51 * u1[i] + A52 * u2[i] + A53 * u3[i] + A54 * u4[i]);
        at(1.0, drives, tau_ext);
        let f = rhs(&y5, drives, tau_ext);
        let u5 = lu.solve(comb7(|i| {
            f[i] + hi * (C51 * u1[i] + C52 * u2[i] + C53 * u3[i] + C54 * u4[i])
        }));
        let y6 = comb7(|i| y5[i] + u5[i]);
        let f = rhs(&y6, drives, tau_ext);
        let u6 = lu.solve(comb7(|i| {
            f[i] + hi * (C61 * u1[i] + C62 * u2[i] + C63 * u3[i] + C64 * u4[i] + C65 * u5[i])
        }));
        let yn = comb7(|i| y6[i] + u6[i]);
        // with `filter = Some(S)`, S the stiff part of d(domega)/d(omega), the error estimate is
        // (I - h gamma S)^-1 u6 on omega (Hairer & Wanner II, section IV.8, eq. 8.20, used there
        // for RADAU5): a stiff, non-oscillating component's transient, which the method damps and
        // the embedded solution does not, is not counted as error
        let mut est = u6;
        if let Some(s) = filter {
            let m = Mat3::identity() - s * (h * GAMMA);
            if let Some(v) = m
                .try_inverse()
                .map(|mi| mi * Vec3::new(u6[4], u6[5], u6[6]))
            {
                est[4] = v.x;
                est[5] = v.y;
                est[6] = v.z;
            }
        }
        let mut acc = 0.0;
        for i in 0..7 {
            let sc = tol.atol + tol.rtol * y[i].abs().max(yn[i].abs());
            acc += (est[i] / sc) * (est[i] / sc);
        }
        let err = (acc / 7.0).sqrt();
        if yn.iter().all(|v| v.is_finite()) {
            Some((yn, if err.is_finite() { err } else { f64::INFINITY }))
        } else {
            Some((yn, f64::INFINITY))
        }
    }

    /// The tendon torque `A t` (N.m, F) and the net tendon force on the ball `sum_n t_n d_n` (N, F)
    /// at rotation matrix `rm`. `d_n` is the unit tangent at `O_n` of the great circle from
    /// `a = R I_n` through `O_n`, pointing away from a (the direction in which the tendon leaves the
    /// ball): with `w = a x O_n`, `d_n = (w x O_n) / (|w| r)`, so that `O_n x (t_n d_n) = r t_n u_n`
    /// (normalised eq. 3).
    #[inline(always)]
    fn tendon_torque_force(&self, rm: &Mat3, drives: &Drives) -> (Vec3, Vec3) {
        let layout = &self.params.layout;
        let r = layout.radius();
        let mut tau = Vec3::zeros();
        let mut force = Vec3::zeros();
        for ((o, i), d) in layout.origins().iter().zip(layout.insertions()).zip(drives) {
            let a = rm * i;
            let w = a.cross(o);
            let wn = w.norm();
            let l = r * wn.atan2(a.dot(o));
            let s = stretch(d.h, d.l0, l);
            if s > 0.0 && wn > 0.0 {
                let t = d.k * s;
                tau += w * (r * t / wn);
                force += w.cross(o) * (t / (wn * r));
            }
        }
        (tau, force)
    }

    /// The net force of each tendon on the ball, `F_n = t_n d_n` (N, in F), at orientation q and
    /// inputs (see [`Friction`](crate::model::Friction)): the tendons press the ball into its
    /// socket with `N = |sum_n F_n|`. A slack tendon (or one at a singularity) gives zero.
    pub fn tendon_forces(
        &self,
        q: &UnitQuaternion<f64>,
        inputs: &Inputs,
    ) -> Result<Vec<Vec3>, StepError> {
        let drives = self.drives(inputs)?;
        let rm = q.to_rotation_matrix().into_inner();
        let layout = &self.params.layout;
        let r = layout.radius();
        Ok(layout
            .origins()
            .iter()
            .zip(layout.insertions())
            .zip(&drives)
            .map(|((o, i), d)| {
                let a = rm * i;
                let w = a.cross(o);
                let wn = w.norm();
                let s = stretch(d.h, d.l0, r * wn.atan2(a.dot(o)));
                if s > 0.0 && wn > 0.0 {
                    w.cross(o) * (d.k * s / (wn * r))
                } else {
                    Vec3::zeros()
                }
            })
            .collect())
    }

    /// The Jacobian of [`Model::rhs_friction`] at a sliding state y (`k = f(y)`, `d0 =
    /// omega/|omega|`), and its stiff part `S = J_F^-1 d(tau_f)/d(omega)` (1/s), with
    /// `d(tau_f)/d(omega) = -(mu_k r N / |omega|) (I - d0 d0^T)`; the pose derivatives (N's among
    /// them) analytically ([`Model::friction_dphi`]), at the cost of about one evaluation.
    fn friction_jacobian(&self, y: &Y, k: &Y, d0: &Vec3, drives: &Drives) -> ([[f64; 7]; 7], Mat3) {
        let speed = Vec3::new(y[4], y[5], y[6]).norm();
        let (g, fk) = self.friction_dphi(y, k, drives, d0);
        let dtau = (Mat3::identity() - d0 * d0.transpose()) * (-fk / speed);
        let jac = self.jacobian_with(y, &g, Some(dtau));
        let rm = rotation_matrix(y);
        (jac, rm * self.inertia_inv * rm.transpose() * dtau)
    }

    /// `g = d(domega)/d(phi)` of [`Model::rhs_friction`] at a sliding state (`dir = d0 =
    /// omega/|omega|`), analytically, for a small rotation phi in F (`R -> (I + [phi]x) R`).
    /// Per taut tendon (`a = R i_n`, `w = a x o_n`, `c = a . o_n`, `t_n = k_n s_n`): `dw = (a o^T -
    /// c I) phi`, `d|w| = -c w^T phi / |w|`, `dl = -r w^T phi / |w|` (so `dt = k dl`), which give
    /// the derivatives of `tau_n = r t_n w / |w|` and of the pull `F_n = t_n (w x o) / (|w| r)`;
    /// gravity `d((R c) x W) = [W]x [R c]x phi`, the gyroscopic term through
    /// `d(J_F omega) = (-[J_F omega]x + J_F [omega]x) phi`, the friction `-mu_k r |F| d0` through
    /// `d|F| = F^T dF / |F|`, and `d(J_F^-1 x) = (-[J_F^-1 x]x + J_F^-1 [x]x) phi` with the total
    /// torque `x = J_F domega` from `k = f(y)`. Also returns
    /// `mu_k r |F|` (N.m).
    fn friction_dphi(&self, y: &Y, k: &Y, drives: &Drives, d0: &Vec3) -> (Mat3, f64) {
        let p = &self.params;
        let layout = &p.layout;
        let r = layout.radius();
        let rm = rotation_matrix(y);
        let omega = Vec3::new(y[4], y[5], y[6]);
        let (mut force, mut dtau, mut dforce) = (Vec3::zeros(), Mat3::zeros(), Mat3::zeros());
        for ((o, i), d) in layout.origins().iter().zip(layout.insertions()).zip(drives) {
            let a = rm * i;
            let w = a.cross(o);
            let wn = w.norm();
            let c = a.dot(o);
            let s = stretch(d.h, d.l0, r * wn.atan2(c));
            if !(s > 0.0 && wn > 0.0) {
                continue;
            }
            let t = d.k * s;
            let wh = w / wn;
            let dw = a * o.transpose() - Mat3::identity() * c;
            let dt = wh.transpose() * (-d.k * r); // 1x3
                                                  // d(tau_n) = (r/|w|) (w dt + t (dw - w^ d|w|)), d|w| = -c w^T / |w|
            dtau += (w * dt + (dw + wh * wh.transpose() * c) * t) * (r / wn);
            let v = w.cross(o);
            force += v * (t / (wn * r));
            // dv = -[o]x dw; d(F_n) = (v dt + t dv - t v d|w| / |w|) / (|w| r)
            let dv = -(o.cross_matrix() * dw);
            dforce += (v * dt + dv * t + v * wh.transpose() * (t * c / wn)) / (wn * r);
        }
        if p.link_mass != 0.0 {
            let rc = rm * p.com;
            dtau += self.weight.cross_matrix() * rc.cross_matrix();
        }
        let jf = rm * p.inertia * rm.transpose();
        if p.gyroscopic {
            let jw = jf * omega;
            dtau -= omega.cross_matrix() * (-jw.cross_matrix() + jf * omega.cross_matrix());
        }
        let fnorm = force.norm();
        let fk = p.friction.mu_kinetic * r * fnorm;
        if fnorm > 0.0 {
            dtau -= d0 * ((force / fnorm).transpose() * dforce) * (p.friction.mu_kinetic * r);
        }
        // the total torque from k = f(y): domega = J_F^-1 tau
        let domega = Vec3::new(k[4], k[5], k[6]);
        let tau = jf * domega;
        let jinv = rm * self.inertia_inv * rm.transpose();
        (
            -domega.cross_matrix() + jinv * tau.cross_matrix() + jinv * dtau,
            fk,
        )
    }

    /// The static friction bound `mu_s r N` (N.m) at orientation q and inputs (0 without friction).
    pub fn stiction_bound(
        &self,
        q: &UnitQuaternion<f64>,
        inputs: &Inputs,
    ) -> Result<f64, StepError> {
        let n: Vec3 = self.tendon_forces(q, inputs)?.iter().sum();
        Ok(self.params.friction.mu_static * self.params.layout.radius() * n.norm())
    }

    /// At rest (omega = 0): the breakaway direction (that of `tau_o` for an isotropic inertia,
    /// in general the direction d of `J_F^-1 (tau_o - mu_k r N d)`) when the torque of everything
    /// but friction, `tau_o = A t + tau_ext + tau_g` (damping and the gyroscopic term vanish at
    /// rest), exceeds the static bound `mu_s r N`; `None` while the joint sticks.
    fn breakaway(&self, y: &Y, drives: &Drives, tau_ext: &Vec3) -> Option<Vec3> {
        let p = &self.params;
        let rm = rotation_matrix(y);
        let (tt, force) = self.tendon_torque_force(&rm, drives);
        let mut tau = tt + tau_ext;
        if p.link_mass != 0.0 {
            tau += (rm * p.com).cross(&self.weight);
        }
        let tn = tau.norm();
        let n = force.norm();
        let bound = p.friction.mu_static * p.layout.radius() * n;
        if !(tn > bound && tn.is_finite()) {
            return None;
        }
        // the direction d in which omega grows: J_F^-1 (tau_o - mu_k r N d) = lambda d with
        // lambda > 0, i.e. d = (lambda J_F + f I)^-1 tau_o with |d| = 1, f = mu_k r N < |tau_o|;
        // |d(lambda)| falls monotonically from |tau_o|/f > 1, so bisect on lambda
        // (d = tau_o/|tau_o| for an isotropic J_F)
        let fk = p.friction.mu_kinetic * p.layout.radius() * n;
        let jf = rm * p.inertia * rm.transpose();
        let d_of = |lambda: f64| {
            (jf * lambda + Mat3::identity() * fk)
                .try_inverse()
                .map(|m| m * tau)
        };
        let mut hi = tn / jf.trace();
        let mut grow = 0;
        while d_of(hi).is_some_and(|d| d.norm() > 1.0) && grow < 200 {
            hi *= 2.0;
            grow += 1;
        }
        let mut lo = 0.0;
        for _ in 0..BREAKAWAY_ITERATIONS {
            let mid = 0.5 * (lo + hi);
            match d_of(mid) {
                Some(d) if d.norm() > 1.0 => lo = mid,
                _ => hi = mid,
            }
        }
        let d = match d_of(0.5 * (lo + hi)) {
            Some(d) if d.norm() > 0.0 && d.norm().is_finite() => d / d.norm(),
            _ => tau / tn,
        };
        Some(d)
    }

    /// The right-hand side of eq. 7 (generalised) while sliding, with the kinetic friction torque
    /// `tau_f = -mu_k r N dir` (contract section 3): `dir = omega / |omega|` while omega points
    /// along `d0` (the sliding direction at the start of the internal step), else `d0` itself, so
    /// that the deceleration continues smoothly past the stop, which the integrator then locates.
    #[inline(always)]
    fn rhs_friction(&self, y: &Y, drives: &Drives, tau_ext: &Vec3, d0: &Vec3) -> Y {
        self.rhs_friction_fk(y, drives, tau_ext, d0).0
    }

    /// [`Model::rhs_friction`] and the kinetic friction torque's magnitude `mu_k r N` (N.m).
    #[inline(always)]
    fn rhs_friction_fk(&self, y: &Y, drives: &Drives, tau_ext: &Vec3, d0: &Vec3) -> (Y, f64) {
        let p = &self.params;
        let rm = rotation_matrix(y);
        let omega = Vec3::new(y[4], y[5], y[6]);
        let (tt, force) = self.tendon_torque_force(&rm, drives);
        let mut tau =
            self.with_body_torques(tt + tau_ext - p.damping.component_mul(&omega), &rm, &omega);
        let on = omega.norm();
        let dir = if on > 0.0 && omega.dot(d0) > 0.0 {
            omega / on
        } else {
            *d0
        };
        let fk = p.friction.mu_kinetic * p.layout.radius() * force.norm();
        tau -= dir * fk;
        (self.derivative(y, &rm, &omega, tau), fk)
    }

    /// The integrator with ball-socket dry friction ([`Friction`](crate::model::Friction), contract
    /// section 3 `tau_f`; paper section III.A), whatever [`crate::Tolerance::method`] says, with
    /// event location, a documented choice: the stick/slip switches are events, and between them
    /// the sliding dynamics are smooth.
    ///
    /// The mode is read from the state: `omega == 0` exactly is stuck. While stuck, q and omega
    /// stay exactly as they are as long as `|tau_o| <= mu_s r N` (`tau_o = A t + tau_ext + tau_g`,
    /// the torque of everything but friction at rest); with held inputs that holds for the whole
    /// call, with a signal the condition is checked every [`STICK_SCAN`] and the breakaway time
    /// bisected. On breakaway the joint slides along the direction in which omega grows. While
    /// sliding, a step whose end velocity no longer points along the step's starting direction
    /// (`omega . d0 <= 0`) contains the stop: the step length where `omega . d0 = 0` is found by
    /// the Illinois method (re-taking the step from its start with the same method), the state
    /// there is taken with omega set to exactly 0 (which only removes kinetic energy), and the
    /// stick test decides what follows.
    ///
    /// Sliding makes the equations stiff: omega's components across its direction relax at about
    /// `lambda = mu_k r N / (J |omega|)` (the friction torque `-mu_k r N omega/|omega|` turns omega
    /// towards the driving torque), which grows without bound as the joint slows and would hold
    /// DOPRI5 to steps of about `3.3 / lambda`. Where `h lambda` exceeds [`FRICTION_STIFF`], the
    /// step is taken by RODAS4 with the friction's `d(tau_f)/d(omega) = -(mu_k r N / |omega|)
    /// (I - d d^T)` in its Jacobian (the pose derivatives, N's among them, analytic:
    /// [`Model::friction_dphi`]), and its error estimate filtered on omega by
    /// `(I - h gamma S)^-1` (S the friction's part of `d(domega)/d(omega)`); elsewhere by DOPRI5.
    #[allow(clippy::too_many_arguments)]
    fn integrate_friction<E: Excite>(
        &self,
        mut y: Y,
        t0: f64,
        dt: f64,
        hint: f64,
        e: &E,
        drives: &mut Drives,
        tau: &mut Vec3,
    ) -> Result<(Y, f64, StepReport), StepError> {
        let tol = self.params.tolerance;
        let mut rep = StepReport::default();
        let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
        let mut proposal = h;
        let mut t = 0.0;
        let mut err_prev: f64 = 1e-4;
        // the derivative at y, the sliding direction it was evaluated with, and whether the
        // step starts from rest
        let mut k1: Option<(Y, Vec3, bool)> = None;
        // the RODAS4 Jacobian and df/dt at the current point, while the friction is stiff there
        let mut point: Option<([[f64; 7]; 7], Y, Mat3)> = None;
        // mu_k r N at the call's first evaluation (N changes little within a call)
        let mut fk_call: Option<f64> = None;
        // the first accepted step, when the call's first attempt was rejected
        let mut first: Option<f64> = None;
        let mut attempts = 0u32;
        while t < dt {
            let (k, d0, from_rest) = match k1 {
                Some(k) => k,
                None => {
                    if E::VARYING {
                        e.set(self, t0 + t, drives, tau);
                    }
                    let omega = Vec3::new(y[4], y[5], y[6]);
                    let (d0, from_rest) = if omega != Vec3::zeros() {
                        (omega / omega.norm(), false)
                    } else {
                        rep.evaluations += 1;
                        match self.breakaway(&y, drives, tau) {
                            Some(d) => (d, true),
                            None if !E::VARYING => {
                                // stuck, and nothing changes while the inputs are held
                                break;
                            }
                            None => {
                                let tb = if dt - t <= STICK_SCAN {
                                    dt
                                } else {
                                    t + STICK_SCAN
                                };
                                e.set(self, t0 + tb, drives, tau);
                                rep.evaluations += 1;
                                if self.breakaway(&y, drives, tau).is_none() {
                                    t = tb;
                                    continue;
                                }
                                let (mut a, mut b) = (t, tb);
                                for _ in 0..64 {
                                    let m = 0.5 * (a + b);
                                    if !(m > a && m < b) {
                                        break;
                                    }
                                    e.set(self, t0 + m, drives, tau);
                                    rep.evaluations += 1;
                                    if self.breakaway(&y, drives, tau).is_some() {
                                        b = m;
                                    } else {
                                        a = m;
                                    }
                                }
                                t = b;
                                e.set(self, t0 + t, drives, tau);
                                rep.evaluations += 1;
                                match self.breakaway(&y, drives, tau) {
                                    Some(d) => (d, true),
                                    None => continue,
                                }
                            }
                        }
                    };
                    let (k, fk) = self.rhs_friction_fk(&y, drives, tau, &d0);
                    rep.evaluations += 1;
                    fk_call.get_or_insert(fk);
                    let k = (k, d0, from_rest);
                    k1 = Some(k);
                    k
                }
            };
            let remaining = dt - t;
            if remaining <= 1e-13 * (1.0 + (t0 + dt).abs()) {
                // an event landed within time round-off of the end
                break;
            }
            let last = h >= remaining * (1.0 - 1e-12);
            let hs = if last { remaining } else { h };
            let f = |y: &Y, d: &Drives, tq: &Vec3| self.rhs_friction(y, d, tq, &d0);
            // Sliding slowly, omega's components across d0 relax at a rate of about
            // lambda = mu_k r N / (J |omega|), which grows without bound as the joint slows and
            // would hold DOPRI5 to steps of about 3.3 / lambda: take a RODAS4 step with the
            // friction in its Jacobian where h lambda exceeds [`FRICTION_STIFF`].
            if point.is_none() && !from_rest {
                let speed = Vec3::new(y[4], y[5], y[6]).norm();
                // every call evaluates k before its first step
                let fk = fk_call.unwrap_or_default();
                if fk * self.inertia_inv.norm() * hs > FRICTION_STIFF * speed {
                    let (jac, stiff_part) = self.friction_jacobian(&y, &k, &d0, drives);
                    rep.evaluations += 1;
                    let ft = self.time_derivative(&f, e, t0 + t, &y, &k, drives, tau, &mut rep);
                    point = Some((jac, ft, stiff_part));
                }
            }
            // one attempt of length s from y by the method chosen: the end state, the FSAL
            // derivative (DOPRI5) and the error norm (infinite where RODAS4's matrix is singular)
            let attempt = |s: f64, drives: &mut Drives, tau: &mut Vec3| match &point {
                Some((jac, ft, stiff_part)) => {
                    let step = self.rodas_step(
                        &f,
                        Some(stiff_part),
                        e,
                        t0 + t,
                        &y,
                        &k,
                        jac,
                        ft,
                        s,
                        drives,
                        tau,
                        &tol,
                    );
                    (step.unwrap_or((y, f64::INFINITY)), None, 5)
                }
                None => {
                    let (yn, k7, err) =
                        self.dopri_step(&f, e, t0 + t, &y, &k, s, drives, tau, &tol);
                    ((yn, err), Some(k7), 6)
                }
            };
            let ((y_new, err), k7, n) = attempt(hs, drives, tau);
            rep.evaluations += n;
            if !err.is_finite() && point.is_none() {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: hs,
                });
            }
            let stiff = point.is_some();
            let g1 = d0.dot(&Vec3::new(y_new[4], y_new[5], y_new[6]));
            attempts += 1;
            if err <= 1.0 && attempts > 1 && first.is_none() {
                first = Some(hs);
            }
            if err <= 1.0 && g1 > 0.0 {
                let fac = if stiff {
                    (0.9 * err.max(1e-10).powf(-0.25)).clamp(0.2, 6.0)
                } else {
                    (0.9 * err.max(1e-10).powf(-0.7 / 5.0) * err_prev.powf(0.4 / 5.0))
                        .clamp(0.2, 5.0)
                };
                err_prev = err.max(1e-4);
                proposal = hs * fac;
                t = if last { dt } else { t + hs };
                y = y_new;
                point = None;
                let omega = Vec3::new(y[4], y[5], y[6]);
                // FSAL after DOPRI5: k7 used omega/|omega| (it points along d0), the next step's
                // direction
                k1 = k7.map(|k7| (k7, omega / omega.norm(), false));
                rep.accepted += 1;
                if last && hs < h {
                    proposal = proposal.max(h);
                }
                h = proposal;
            } else if err <= 1.0 && !from_rest {
                // the velocity reached zero within the step: locate the stop (Illinois on
                // g(s) = omega(s) . d0, g(0) = |omega_0| > 0 >= g(hs)), re-taking the step from y
                // with the same method
                let (mut a, mut ga) = (0.0, d0.dot(&Vec3::new(y[4], y[5], y[6])));
                let (mut b, mut gb, mut yb) = (hs, g1, y_new);
                let mut side = 0;
                for _ in 0..80 {
                    if b - a <= 1e-10 * hs || -gb <= 1e-13 * ga {
                        break;
                    }
                    let mut s = (a * gb - b * ga) / (gb - ga);
                    if !(s > a && s < b) {
                        s = 0.5 * (a + b);
                    }
                    let ((ys, err_s), _, n) = attempt(s, drives, tau);
                    rep.evaluations += n;
                    if point.is_some() && !err_s.is_finite() {
                        break;
                    }
                    let gs = d0.dot(&Vec3::new(ys[4], ys[5], ys[6]));
                    if gs > 0.0 {
                        a = s;
                        ga = gs;
                        if side == -1 {
                            gb *= 0.5;
                        }
                        side = -1;
                    } else {
                        b = s;
                        gb = gs;
                        yb = ys;
                        if side == 1 {
                            ga *= 0.5;
                        }
                        side = 1;
                    }
                }
                y = yb;
                y[4] = 0.0;
                y[5] = 0.0;
                y[6] = 0.0;
                t = if last && b == hs { dt } else { t + b };
                k1 = None;
                point = None;
                rep.accepted += 1;
            } else {
                // error too large, or a start from rest that turned back within the step
                rep.rejected += 1;
                if E::VARYING {
                    e.set(self, t0 + t, drives, tau);
                }
                let fac = if err <= 1.0 {
                    0.5
                } else if stiff {
                    if err.is_finite() {
                        (0.9 * err.powf(-0.25)).clamp(0.1, 0.5)
                    } else {
                        0.1
                    }
                } else {
                    (0.9 * err.powf(-0.2)).clamp(0.1, 1.0)
                };
                h = hs * fac;
            }
            if rep.accepted + rep.rejected > MAX_INTERNAL_STEPS
                || h < 1e-14 * (1.0 + (t0 + t).abs())
            {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: h,
                });
            }
        }
        // the next call starts where this one's first step was accepted: with held inputs it begins
        // with the same kind of jump
        let proposal = first.map_or(proposal, |f| proposal.min(2.0 * f));
        Ok((y, proposal, rep))
    }

    /// The error-controlled Dormand-Prince 5(4) loop ([`Method::Dopri5`]).
    #[allow(clippy::too_many_arguments)]
    fn integrate_dopri<E: Excite>(
        &self,
        mut y: Y,
        t0: f64,
        dt: f64,
        hint: f64,
        e: &E,
        drives: &mut Drives,
        tau: &mut Vec3,
    ) -> Result<(Y, f64, StepReport), StepError> {
        let tol = self.params.tolerance;
        let mut rep = StepReport::default();
        let mut h = if hint > 0.0 { hint } else { dt.min(1e-4) };
        let mut t = 0.0;
        if E::VARYING {
            e.set(self, t0, drives, tau);
        }
        let mut k1 = self.rhs(&y, drives, tau);
        rep.evaluations += 1;
        let mut err_prev: f64 = 1e-4;
        let mut proposal = h;
        while t < dt {
            let remaining = dt - t;
            let last = h >= remaining * (1.0 - 1e-12);
            let hs = if last { remaining } else { h };
            let f = |y: &Y, d: &Drives, tq: &Vec3| self.rhs(y, d, tq);
            let (y_new, k7, err) = self.dopri_step(&f, e, t0 + t, &y, &k1, hs, drives, tau, &tol);
            rep.evaluations += 6;
            if !err.is_finite() {
                return Err(StepError::StepTooSmall {
                    time: t0 + t,
                    step: hs,
                });
            }
            if err <= 1.0 {
                // PI controller (Hairer, Norsett & Wanner II.4), beta = 0.04
                let fac = (0.9 * err.max(1e-10).powf(-0.7 / 5.0) * err_prev.powf(0.4 / 5.0))
                    .clamp(0.2, 5.0);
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
                if E::VARYING {
                    // k1 stays valid, but the drives were moved to later stages: restore them
                    e.set(self, t0 + t, drives, tau);
                }
                let fac = (0.9 * err.powf(-0.2)).clamp(0.1, 1.0);
                h = hs * fac;
            }
            if rep.accepted + rep.rejected > MAX_INTERNAL_STEPS
                || h < 1e-14 * (1.0 + (t0 + t).abs())
            {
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
    #[allow(clippy::too_many_arguments)]
    fn dopri_step<E: Excite, F: Fn(&Y, &Drives, &Vec3) -> Y>(
        &self,
        rhs: &F,
        e: &E,
        t: f64,
        y: &Y,
        k1: &Y,
        h: f64,
        drives: &mut Drives,
        tau_ext: &mut Vec3,
        tol: &crate::Tolerance,
    ) -> (Y, Y, f64) {
        const C: [f64; 6] = [1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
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
        let at = |c: f64, drives: &mut Drives, tau: &mut Vec3| {
            if E::VARYING {
                e.set(self, t + c * h, drives, tau);
            }
        };
        let y2 = comb7(|i| y[i] + h * A21 * k1[i]);
        at(C[0], drives, tau_ext);
        let k2 = rhs(&y2, drives, tau_ext);
        let y3 = comb7(|i| y[i] + h * (A31 * k1[i] + A32 * k2[i]));
        at(C[1], drives, tau_ext);
        let k3 = rhs(&y3, drives, tau_ext);
        let y4 = comb7(|i| y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]));
        at(C[2], drives, tau_ext);
        let k4 = rhs(&y4, drives, tau_ext);
        let y5 = comb7(|i| y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]));
        at(C[3], drives, tau_ext);
        let k5 = rhs(&y5, drives, tau_ext);
        let y6 = comb7(|i| {
            y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
        });
        at(C[4], drives, tau_ext);
        let k6 = rhs(&y6, drives, tau_ext);
        let yn =
            comb7(|i| y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]));
        at(C[5], drives, tau_ext);
        let k7 = rhs(&yn, drives, tau_ext);
        let mut acc = 0.0;
        for i in 0..7 {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = tol.atol + tol.rtol * y[i].abs().max(yn[i].abs());
            acc += (e / sc) * (e / sc);
        }
        (yn, k7, (acc / 7.0).sqrt())
    }
}

/// sqrt of the machine epsilon: the relative increment of the finite differences.
const SQRT_EPS: f64 = 1.4901161193847656e-8;

/// The rotation matrix (M to F) of the quaternion `y[0..4]`, normalised on the fly
/// (`R = I + s (w [v]x + [v]x^2)`, `s = 2/|q|^2`: no square root).
#[inline(always)]
fn rotation_matrix(y: &Y) -> Mat3 {
    let (w, x, yy, z) = (y[0], y[1], y[2], y[3]);
    let s = 2.0 / (w * w + x * x + yy * yy + z * z);
    let (xx, ys, zz) = (s * x * x, s * yy * yy, s * z * z);
    let (xy, xz, yz) = (s * x * yy, s * x * z, s * yy * z);
    let (wx, wy, wz) = (s * w * x, s * w * yy, s * w * z);
    Mat3::new(
        1.0 - ys - zz,
        xy - wz,
        xz + wy,
        xy + wz,
        1.0 - xx - zz,
        yz - wx,
        xz - wy,
        yz + wx,
        1.0 - xx - ys,
    )
}

/// LU factors of a 7x7 matrix with partial pivoting (deterministic; no allocation).
struct Lu7 {
    lu: [[f64; 7]; 7],
    perm: [usize; 7],
}

#[allow(clippy::needless_range_loop)] // index loops read best for the elimination
impl Lu7 {
    /// Factors `m`; `None` if a pivot is zero or not finite (the caller shortens the step).
    fn new(mut m: [[f64; 7]; 7]) -> Option<Lu7> {
        let mut perm = [0, 1, 2, 3, 4, 5, 6];
        for k in 0..7 {
            let mut p = k;
            for i in k + 1..7 {
                if m[i][k].abs() > m[p][k].abs() {
                    p = i;
                }
            }
            let piv = m[p][k];
            if !(piv.is_finite() && piv != 0.0) {
                return None;
            }
            m.swap(k, p);
            perm.swap(k, p);
            let inv = 1.0 / piv;
            for i in k + 1..7 {
                let l = m[i][k] * inv;
                m[i][k] = l;
                if l != 0.0 {
                    for j in k + 1..7 {
                        m[i][j] -= l * m[k][j];
                    }
                }
            }
        }
        Some(Lu7 { lu: m, perm })
    }

    /// Solves `M x = b`.
    #[inline]
    fn solve(&self, b: Y) -> Y {
        let mut x: Y = std::array::from_fn(|i| b[self.perm[i]]);
        for i in 1..7 {
            let mut s = x[i];
            for j in 0..i {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..7).rev() {
            let mut s = x[i];
            for j in i + 1..7 {
                s -= self.lu[i][j] * x[j];
            }
            x[i] = s / self.lu[i][i];
        }
        x
    }
}

/// `[f(0), ..., f(6)]`.
#[inline(always)]
fn comb7(f: impl Fn(usize) -> f64) -> Y {
    std::array::from_fn(f)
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

/// Actuator positions and external torque as functions of absolute time (for [`Model::advance`]).
pub trait InputSignal {
    /// Writes `h_n(t)` (m) into `h` (length N).
    fn h(&self, t: f64, h: &mut [f64]);
    /// The external torque at t (N.m, F); zero unless overridden.
    fn tau_ext(&self, _t: f64) -> Vec3 {
        Vec3::zeros()
    }
}

/// A C1 command through samples `h(t0 + k dt)`: cubic Hermite pieces with central-difference slopes
/// (one-sided at the ends). Beyond the last sample it holds the last value.
#[derive(Debug, Clone, PartialEq)]
pub struct HermiteInput {
    t0: f64,
    dt: f64,
    values: Vec<Vec<f64>>,
    slopes: Vec<Vec<f64>>,
}

impl HermiteInput {
    /// Samples at `t0, t0 + dt, ...` (s); each sample has N actuator positions (m). Needs >= 2 samples.
    pub fn new(t0: f64, dt: f64, values: Vec<Vec<f64>>) -> HermiteInput {
        assert!(
            values.len() >= 2 && dt > 0.0,
            "HermiteInput needs >= 2 samples and dt > 0"
        );
        let m = values.len();
        let slopes = (0..m)
            .map(|k| {
                let (a, b, span) = if k == 0 {
                    (0, 1, dt)
                } else if k == m - 1 {
                    (m - 2, m - 1, dt)
                } else {
                    (k - 1, k + 1, 2.0 * dt)
                };
                values[a]
                    .iter()
                    .zip(&values[b])
                    .map(|(x, y)| (y - x) / span)
                    .collect()
            })
            .collect();
        HermiteInput {
            t0,
            dt,
            values,
            slopes,
        }
    }
}

impl InputSignal for HermiteInput {
    #[inline]
    fn h(&self, t: f64, h: &mut [f64]) {
        let x = ((t - self.t0) / self.dt).max(0.0);
        let k = (x.floor() as usize).min(self.values.len() - 2);
        let s = (x - k as f64).min(1.0);
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        let (v0, v1, m0, m1) = (
            &self.values[k],
            &self.values[k + 1],
            &self.slopes[k],
            &self.slopes[k + 1],
        );
        for n in 0..h.len() {
            h[n] = h00 * v0[n] + h10 * self.dt * m0[n] + h01 * v1[n] + h11 * self.dt * m1[n];
        }
    }
}

/// How the integrator sees the inputs: held (`VARYING = false`) or re-evaluated at each stage.
trait Excite {
    const VARYING: bool;
    fn set(&self, model: &Model, t: f64, drives: &mut Drives, tau: &mut Vec3);
}

struct Held;

impl Excite for Held {
    const VARYING: bool = false;
    #[inline(always)]
    fn set(&self, _: &Model, _: f64, _: &mut Drives, _: &mut Vec3) {}
}

struct Signal<'a, S: InputSignal>(&'a S);

impl<S: InputSignal> Excite for Signal<'_, S> {
    const VARYING: bool = true;
    #[inline(always)]
    fn set(&self, model: &Model, t: f64, drives: &mut Drives, tau: &mut Vec3) {
        let mut h: SmallVec<[f64; 8]> = SmallVec::from_elem(0.0, drives.len());
        self.0.h(t, &mut h);
        let p = &model.params;
        for (d, hn) in drives.iter_mut().zip(&h) {
            d.h = *hn;
            d.k = stiffness(p.ea, p.l_route, d.l0, *hn);
        }
        *tau = self.0.tau_ext(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::open_loop_command;
    use crate::{Params, Tolerance};

    fn model(method: Method, rtol: f64, atol: f64) -> Model {
        Model::new(Params {
            tolerance: Tolerance { rtol, atol, method },
            ..Params::prototype()
        })
        .unwrap()
    }

    /// Pretensioned at theta = (0.2, 0, 0) but commanded with tendon 1 let out by 1 mm: the ball
    /// swings and tendon 1 goes slack (then taut again as the motion rings down).
    fn slack_case(m: &Model) -> (State, Inputs) {
        let mut h = open_loop_command(m, [0.2, 0.0, 0.0], 5.0).unwrap();
        h[0] -= 1e-3;
        let state = m.initial_state([0.2, 0.0, 0.0], Vec3::new(0.5, -0.3, 0.2));
        (
            state,
            Inputs {
                h,
                tau_ext: Vec3::new(1e-4, 0.0, -2e-4),
            },
        )
    }

    fn run(m: &Model, mut s: State, inputs: &Inputs, dt: f64, n: usize) -> (State, usize) {
        let mut slack_changes = 0;
        let mut slack = m.stretches(&s.q, inputs)[0] <= 0.0;
        for _ in 0..n {
            m.step(&mut s, dt, inputs).unwrap();
            let now = m.stretches(&s.q, inputs)[0] <= 0.0;
            slack_changes += usize::from(now != slack);
            slack = now;
        }
        (s, slack_changes)
    }

    #[test]
    fn jacobian_matches_central_differences() {
        let m = model(Method::Rodas4, 1e-6, 1e-8);
        let (s, inputs) = slack_case(&m);
        let mut inputs = inputs;
        inputs.h[0] += 1e-3; // all taut
        let drives = m.drives(&inputs).unwrap();
        // a non-unit q: the Jacobian must also hold off the unit sphere
        let y: Y = std::array::from_fn(|i| pack(&s)[i] * if i < 4 { 1.3 } else { 1.0 });
        let f0 = m.rhs(&y, &drives, &inputs.tau_ext);
        let jac = m.jacobian(&y, &f0, &drives, &inputs.tau_ext);
        for j in 0..7 {
            let d = 1e-6;
            let (mut yp, mut ym) = (y, y);
            yp[j] += d;
            ym[j] -= d;
            let fp = m.rhs(&yp, &drives, &inputs.tau_ext);
            let fm = m.rhs(&ym, &drives, &inputs.tau_ext);
            for i in 0..7 {
                let fd = (fp[i] - fm[i]) / (2.0 * d);
                let scale = if i < 4 { 1.0 } else { 1e4 };
                assert!(
                    (jac[i][j] - fd).abs() <= 1e-5 * (fd.abs() + scale),
                    "J[{i}][{j}] = {} vs {fd}",
                    jac[i][j]
                );
            }
        }
    }

    #[test]
    fn friction_jacobian_matches_central_differences() {
        let m = Model::new(Params {
            friction: crate::Friction {
                mu_static: 0.6,
                mu_kinetic: 0.5,
            },
            ..Params::prototype()
        })
        .unwrap();
        let (s, inputs) = slack_case(&m);
        let mut inputs = inputs;
        inputs.h[0] += 1e-3;
        let drives = m.drives(&inputs).unwrap();
        let mut y = pack(&s);
        // sliding slowly, where the friction direction is stiffest
        y[4..].copy_from_slice(&[0.002, -0.01, 0.004]);
        let d0 = Vec3::new(y[4], y[5], y[6]).normalize();
        let f = |y: &Y| m.rhs_friction(y, &drives, &inputs.tau_ext, &d0);
        let (k, fk) = m.rhs_friction_fk(&y, &drives, &inputs.tau_ext, &d0);
        assert_eq!(k, f(&y));
        assert_eq!(fk, m.friction_dphi(&y, &k, &drives, &d0).1);
        let (jac, stiff) = m.friction_jacobian(&y, &k, &d0, &drives);
        assert!(
            stiff.norm() > 1e4,
            "the friction is stiff here: |S| = {}",
            stiff.norm()
        );
        for j in 0..7 {
            let d = if j < 4 { 1e-6 } else { 1e-7 };
            let (mut yp, mut ym) = (y, y);
            yp[j] += d;
            ym[j] -= d;
            let (fp, fm) = (f(&yp), f(&ym));
            for i in 0..7 {
                let fd = (fp[i] - fm[i]) / (2.0 * d);
                let scale = if i < 4 { 1.0 } else { 1e4 };
                assert!(
                    (jac[i][j] - fd).abs() <= 1e-4 * (fd.abs() + scale),
                    "J[{i}][{j}] = {} vs {fd}",
                    jac[i][j]
                );
            }
        }
    }

    #[test]
    fn rodas_matches_dopri_reference_through_slack_transitions() {
        let reference = model(Method::Dopri5, 1e-12, 1e-14);
        let (s0, inputs) = slack_case(&reference);
        let (r, changes) = run(&reference, s0, &inputs, 1e-3, 200);
        assert!(
            changes >= 2,
            "tendon 1 must go slack and taut again ({changes} changes)"
        );
        for (rtol, bound) in [(1e-6, 1e-5), (1e-9, 1e-8)] {
            let m = model(Method::Rodas4, rtol, rtol * 1e-2);
            let (s, _) = run(&m, s0, &inputs, 1e-3, 200);
            let err = s.q.angle_to(&r.q);
            assert!(err < bound, "rtol {rtol}: angle error {err:e}");
            assert!(
                (s.omega - r.omega).norm() < 1e3 * bound,
                "rtol {rtol}: omega {} vs {}",
                s.omega,
                r.omega
            );
        }
        // and DOPRI5 stays selectable and agrees
        let m = model(Method::Dopri5, 1e-9, 1e-11);
        let (s, _) = run(&m, s0, &inputs, 1e-3, 200);
        assert!(s.q.angle_to(&r.q) < 1e-8);
    }

    #[test]
    fn rodas_matches_a_fixed_step_rk4_reference() {
        // classical RK4 with 2 us steps on the same right-hand side (independent of both integrators)
        let m = model(Method::Rodas4, 1e-9, 1e-11);
        let (s0, inputs) = slack_case(&m);
        let drives = m.drives(&inputs).unwrap();
        let mut y = pack(&s0);
        let h = 2e-6;
        for _ in 0..25_000 {
            let f = |y: &Y| m.rhs(y, &drives, &inputs.tau_ext);
            let k1 = f(&y);
            let k2 = f(&comb7(|i| y[i] + 0.5 * h * k1[i]));
            let k3 = f(&comb7(|i| y[i] + 0.5 * h * k2[i]));
            let k4 = f(&comb7(|i| y[i] + h * k3[i]));
            y = comb7(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        let q_ref = UnitQuaternion::new_normalize(Quaternion::new(y[0], y[1], y[2], y[3]));
        let mut s = s0;
        m.step(&mut s, 0.05, &inputs).unwrap();
        let err = s.q.angle_to(&q_ref);
        assert!(err < 1e-7, "angle error {err:e}");
    }

    #[test]
    fn rodas_step_has_local_order_five() {
        // single steps of h, h/2, h/4 from a taut, moving state, against RK4 with h/2000 steps: the
        // local error of an order-4 method falls by 2^5 = 32 when h halves (|lambda| h <= 0.2 here,
        // nearly asymptotic: the measured ratios are 25 and 29)
        let m = model(Method::Rodas4, 1e-6, 1e-8);
        let (s0, mut inputs) = slack_case(&m);
        inputs.h[0] += 1e-3;
        let mut drives = m.drives(&inputs).unwrap();
        let mut tau = inputs.tau_ext;
        let y0 = pack(&s0);
        let f0 = m.rhs(&y0, &drives, &tau);
        let jac = m.jacobian(&y0, &f0, &drives, &tau);
        let tol = m.params.tolerance;
        let mut errs = Vec::new();
        for h in [1e-4, 5e-5, 2.5e-5] {
            let (y, _) = m
                .rodas_step(
                    &|y: &Y, d: &Drives, t: &Vec3| m.rhs(y, d, t),
                    None,
                    &Held,
                    0.0,
                    &y0,
                    &f0,
                    &jac,
                    &[0.0; 7],
                    h,
                    &mut drives,
                    &mut tau,
                    &tol,
                )
                .unwrap();
            let mut yr = y0;
            let hr = h / 2000.0;
            for _ in 0..2000 {
                let f = |y: &Y| m.rhs(y, &drives, &tau);
                let k1 = f(&yr);
                let k2 = f(&comb7(|i| yr[i] + 0.5 * hr * k1[i]));
                let k3 = f(&comb7(|i| yr[i] + 0.5 * hr * k2[i]));
                let k4 = f(&comb7(|i| yr[i] + hr * k3[i]));
                yr = comb7(|i| yr[i] + hr / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            }
            errs.push((0..7).map(|i| (y[i] - yr[i]).abs()).fold(0.0, f64::max));
        }
        let ratios: Vec<f64> = errs.windows(2).map(|w| w[0] / w[1]).collect();
        assert!(
            ratios.iter().all(|r| *r > 22.0 && *r < 45.0),
            "local errors {errs:?}, ratios {ratios:?}"
        );
    }

    #[test]
    fn one_long_step_equals_many_short_ones() {
        for method in [Method::Rodas4, Method::Dopri5] {
            let m = model(method, 1e-8, 1e-10);
            let (s0, inputs) = slack_case(&m);
            let (a, _) = run(&m, s0, &inputs, 0.1, 1);
            let (b, changes) = run(&m, s0, &inputs, 1e-5, 10_000);
            assert!(changes >= 2);
            let err = a.q.angle_to(&b.q);
            assert!(err < 1e-7, "{method:?}: {err:e}");
            assert!(
                (a.omega - b.omega).norm() < 1e-4,
                "{method:?}: {} vs {}",
                a.omega,
                b.omega
            );
            assert!((a.time - 0.1).abs() < 1e-15 && (b.time - 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn auto_picks_rodas_for_smooth_loose_runs_and_dopri_otherwise() {
        let (rtol, atol) = (1e-3, 1e-5);
        let auto = model(Method::Auto, rtol, atol);
        let (s0, inputs) = slack_case(&auto);
        let sig = crate::HermiteInput::new(0.0, 0.01, vec![inputs.h.clone(), inputs.h.clone()]);
        let go = |m: &Model, smooth: bool| {
            let mut s = s0;
            for _ in 0..5 {
                if smooth {
                    m.advance(&mut s, 0.01, &sig).unwrap();
                } else {
                    m.step(&mut s, 0.01, &inputs).unwrap();
                }
            }
            s
        };
        assert_eq!(
            go(&auto, true),
            go(&model(Method::Rodas4, rtol, atol), true)
        );
        assert_eq!(
            go(&auto, false),
            go(&model(Method::Dopri5, rtol, atol), false)
        );
        let tight = model(Method::Auto, 1e-6, 1e-8);
        assert_eq!(
            go(&tight, true),
            go(&model(Method::Dopri5, 1e-6, 1e-8), true)
        );
    }

    #[test]
    fn deterministic_given_state_and_inputs() {
        let m = model(Method::Rodas4, 1e-6, 1e-8);
        let (s0, inputs) = slack_case(&m);
        let (a, _) = run(&m, s0, &inputs, 1e-3, 50);
        let (b, _) = run(&m, s0, &inputs, 1e-3, 50);
        assert_eq!(a, b);
        // resuming from a snapshot (with its step hint) continues bit for bit
        let (mid, _) = run(&m, s0, &inputs, 1e-3, 25);
        let (c, _) = run(&m, mid, &inputs, 1e-3, 25);
        assert_eq!(a, c);
    }

    #[test]
    fn energy_is_conserved_without_damping() {
        let mut p = Params::prototype();
        p.damping = Vec3::zeros();
        p.gyroscopic = true;
        p.inertia[(0, 1)] = 2e-7;
        p.inertia[(1, 0)] = 2e-7;
        p.tolerance = Tolerance {
            rtol: 1e-10,
            atol: 1e-12,
            method: Method::Rodas4,
        };
        let m = Model::new(p).unwrap();
        let (s0, inputs) = slack_case(&m);
        let inputs = Inputs {
            tau_ext: Vec3::zeros(),
            ..inputs
        };
        let e0 = m.energy(&s0, &inputs).unwrap();
        let (s, changes) = run(&m, s0, &inputs, 1e-3, 300);
        assert!(changes >= 2);
        let e = m.energy(&s, &inputs).unwrap();
        assert!(((e - e0) / e0).abs() < 1e-6, "energy {e0} -> {e}");
    }

    #[test]
    fn advance_through_a_step_signal_matches_dopri() {
        struct Jump(Vec<f64>, Vec<f64>);
        impl InputSignal for Jump {
            fn h(&self, t: f64, h: &mut [f64]) {
                h.copy_from_slice(if t < 0.02 { &self.0 } else { &self.1 });
            }
        }
        let r = model(Method::Dopri5, 1e-12, 1e-14);
        let m = model(Method::Rodas4, 1e-8, 1e-10);
        let (s0, inputs) = slack_case(&m);
        let h0 = open_loop_command(&m, [0.2, 0.0, 0.0], 5.0).unwrap();
        let sig = Jump(h0, inputs.h.clone());
        let (mut a, mut b) = (s0, s0);
        for _ in 0..10 {
            r.advance(&mut a, 0.01, &sig).unwrap();
            m.advance(&mut b, 0.01, &sig).unwrap();
        }
        assert!(a.q.angle_to(&b.q) < 1e-6, "{:e}", a.q.angle_to(&b.q));
    }

    #[test]
    fn bad_states_are_errors_not_nan() {
        let m = model(Method::Rodas4, 1e-6, 1e-8);
        let (mut s, inputs) = slack_case(&m);
        s.omega.x = f64::NAN;
        let before = s;
        assert!(matches!(
            m.step(&mut s, 1e-3, &inputs),
            Err(StepError::NotFinite { .. })
        ));
        assert!(s.omega.x.is_nan() && s.q == before.q);
        // a violent spin: either an accurate step or an error, never NaN
        let (mut s, inputs) = slack_case(&m);
        s.omega = Vec3::new(1e6, -1e6, 1e6);
        match m.step(&mut s, 0.1, &inputs) {
            Ok(_) => assert!(
                s.omega.iter().all(|v| v.is_finite()) && s.q.coords.iter().all(|v| v.is_finite())
            ),
            Err(e) => assert!(matches!(e, StepError::StepTooSmall { .. })),
        }
    }
}
