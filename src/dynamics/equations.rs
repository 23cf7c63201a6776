//! The equations of motion (paper eq. 7, generalised as in contract section 3):
//!
//! ```text
//! J_F domega/dt = A t - B omega + tau_ext + tau_g + tau_f - gamma omega x (J_F omega),   J_F = R J_M R^T
//! dq/dt = 0.5 (0, omega) * q
//! ```
//!
//! on the state vector `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]` (q M to F, omega in
//! rad/s in F; the simulation never integrates Euler angles), and the quantities observed at a
//! state: outputs, stretches, energy. `Model::rhs` is the frictionless right-hand side every
//! integrator evaluates; the friction torque `tau_f` is [`super::friction`].

use crate::equilibrium::potential;
use crate::geometry::kinematics::{arc_angle, tendon_geometry};
use crate::geometry::rotation::{angles_from_quaternion, quaternion_wxyz};
use crate::mechanics::{stiffness, stretch, tension};
use crate::model::Model;
use crate::{Mat3, Vec3};
use nalgebra::UnitQuaternion;

use super::inputs::{Drive, Drives, Inputs};
use super::state::{Lever, Levers, Outputs, State, StateVector, StepError, LEVERS};

/// Per-tendon stretches (m), as [`Model::stretches_at`] forms them.
pub(crate) type Stretches = smallvec::SmallVec<[f64; 8]>;

/// Which tendons are taut (`s_n > 0`): bit n for tendon n, tendons from 63 on sharing bit 63.
/// Two states with the same mask have no tendon below 63 that changed between slack and taut.
pub(crate) type TautMask = u64;

/// A [`TautMask`] built from the stretches of tendons 1, 2, ... told in order.
#[derive(Default)]
pub(crate) struct MaskBuilder {
    pub(crate) mask: TautMask,
    n: usize,
}

impl MaskBuilder {
    /// The next tendon's stretch `s` (m): its bit is set when `s > 0`.
    #[inline(always)]
    pub(crate) fn push(&mut self, s: f64) {
        self.mask |= u64::from(s > 0.0) << self.n.min(63);
        self.n += 1;
    }
}

impl Model {
    /// Tendon n's lever at rotation matrix `rm` (M to F), from its origin `o` and insertion `i`.
    #[inline(always)]
    pub(crate) fn lever(&self, rm: &Mat3, o: &Vec3, i: &Vec3) -> Lever {
        let a = rm * i;
        let w = a.cross(o);
        let wn = w.norm();
        let l = self.params.layout.radius() * arc_angle(wn, a.dot(o));
        Lever { w, wn, l }
    }

    /// Every tendon's lever at rotation matrix `rm`, written to `out`; false (and `out` left as it
    /// was) for a model of more than [`LEVERS`] tendons.
    #[inline(always)]
    pub(crate) fn levers_into(&self, rm: &Mat3, out: &mut Levers) -> bool {
        let layout = &self.params.layout;
        let n = layout.origins().len();
        if n > LEVERS {
            return false;
        }
        for ((lv, o), i) in out
            .at
            .iter_mut()
            .zip(layout.origins())
            .zip(layout.insertions())
        {
            *lv = self.lever(rm, o, i);
        }
        out.n = n;
        true
    }

    /// Adds tendon n's torque `r t_n u_n` (N.m, F; normalised eq. 3) at lever `lv` to `tau`, `r`
    /// the ball's radius; `each` is told its stretch `s_n` (m).
    #[inline(always)]
    fn pull(r: f64, lv: &Lever, d: &Drive, tau: &mut Vec3, each: &mut impl FnMut(f64)) {
        let s = stretch(d.h, d.l0, lv.l);
        each(s);
        if s > 0.0 && lv.wn > 0.0 {
            *tau += lv.w * (r * d.k * s / lv.wn);
        }
    }

    /// The tendon torque `A t` (N.m, F) at rotation matrix `rm` (M to F): normalised eq. 3 summed
    /// (eq. 6). `each` is told every tendon's stretch `s_n` (m), in order.
    #[inline(always)]
    pub(crate) fn tendon_torque(
        &self,
        rm: &Mat3,
        drives: &Drives,
        mut each: impl FnMut(f64),
    ) -> Vec3 {
        let layout = &self.params.layout;
        let r = layout.radius();
        let mut tau = Vec3::zeros();
        for ((o, i), d) in layout.origins().iter().zip(layout.insertions()).zip(drives) {
            Self::pull(r, &self.lever(rm, o, i), d, &mut tau, &mut each);
        }
        tau
    }

    /// [`Self::tendon_torque`] from the levers of its rotation: the same arithmetic, so the same
    /// bits.
    #[inline(always)]
    pub(crate) fn tendon_torque_at(
        &self,
        levers: &Levers,
        drives: &Drives,
        mut each: impl FnMut(f64),
    ) -> Vec3 {
        let r = self.params.layout.radius();
        let mut tau = Vec3::zeros();
        for (lv, d) in levers.each().iter().zip(drives) {
            Self::pull(r, lv, d, &mut tau, &mut each);
        }
        tau
    }

    /// The stretches `s_n` (m) at the state vector `y` with `drives`, by the arithmetic of
    /// [`Self::rhs`] (so that their signs are the tendons it takes as taut).
    pub(crate) fn stretches_at(&self, y: &StateVector, drives: &Drives) -> Stretches {
        let rm = rotation_matrix(y);
        let layout = &self.params.layout;
        (layout.origins().iter().zip(layout.insertions()).zip(drives))
            .map(|((o, i), d)| stretch(d.h, d.l0, self.lever(&rm, o, i).l))
            .collect()
    }

    /// The right-hand side of eq. 7 (generalised) on `y = [q_w, q_x, q_y, q_z, omega_x, omega_y, omega_z]`.
    #[inline(always)]
    pub(crate) fn rhs(&self, y: &StateVector, drives: &Drives, tau_ext: &Vec3) -> StateVector {
        self.rhs_each(y, drives, tau_ext, |_| {})
    }

    /// [`Self::rhs`], and whether every tendon is taut (`s_n > 0`) at `y`: what
    /// [`crate::integrate::choose`] asks at a call's start, from the call's first evaluation.
    #[inline(always)]
    pub(crate) fn rhs_taut(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
    ) -> (StateVector, bool) {
        let mut taut = true;
        let f = self.rhs_each(y, drives, tau_ext, |s| taut &= s > 0.0);
        (f, taut)
    }

    /// [`Self::rhs`], and which tendons are taut at `y`.
    #[inline(always)]
    pub(crate) fn rhs_mask(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
    ) -> (StateVector, TautMask) {
        let mut m = MaskBuilder::default();
        let f = self.rhs_each(y, drives, tau_ext, |s| m.push(s));
        (f, m.mask)
    }

    /// Which tendons are taut at `y` (the mask [`Self::rhs_mask`] gives).
    pub(crate) fn taut_mask(&self, y: &StateVector, drives: &Drives) -> TautMask {
        let mut m = MaskBuilder::default();
        self.stretches_at(y, drives)
            .into_iter()
            .for_each(|s| m.push(s));
        m.mask
    }

    /// [`Self::rhs`], each tendon's stretch told to `each`.
    #[inline(always)]
    fn rhs_each(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
        each: impl FnMut(f64),
    ) -> StateVector {
        let rm = rotation_matrix(y);
        let tendons = self.tendon_torque(&rm, drives, each);
        self.rhs_from(y, &rm, tendons, tau_ext)
    }

    /// [`Self::rhs`] at `y`, from the levers of its rotation ([`Self::levers_into`] of
    /// `rotation_matrix(y)`): the same bits. `each` is told every tendon's stretch.
    #[inline(always)]
    pub(crate) fn rhs_at(
        &self,
        y: &StateVector,
        levers: &Levers,
        drives: &Drives,
        tau_ext: &Vec3,
        each: impl FnMut(f64),
    ) -> StateVector {
        let rm = rotation_matrix(y);
        let tendons = self.tendon_torque_at(levers, drives, each);
        self.rhs_from(y, &rm, tendons, tau_ext)
    }

    /// Eq. 7 at `y` (rotation matrix `rm`) from the tendon torque `tendons` (N.m, F): damping,
    /// the external and body torques, and `dy/dt`.
    #[inline(always)]
    fn rhs_from(&self, y: &StateVector, rm: &Mat3, tendons: Vec3, tau_ext: &Vec3) -> StateVector {
        let omega = Vec3::new(y[4], y[5], y[6]);
        let tau = tendons + tau_ext - self.params.damping.component_mul(&omega);
        self.derivative(y, rm, &omega, self.with_body_torques(tau, rm, &omega))
    }

    /// `tau` plus the link's weight `(R c) x W` and minus the gyroscopic torque
    /// `omega x (J_F omega)` (N.m, F).
    #[inline(always)]
    pub(crate) fn with_body_torques(&self, mut tau: Vec3, rm: &Mat3, omega: &Vec3) -> Vec3 {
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
    pub(crate) fn derivative(
        &self,
        y: &StateVector,
        rm: &Mat3,
        omega: &Vec3,
        tau: Vec3,
    ) -> StateVector {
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
        self.check_inputs(inputs)?;
        let rot = state.q.to_rotation_matrix();
        let rm = rot.matrix();
        let jf_w = rm * (self.params.inertia * (rm.transpose() * state.omega));
        Ok(0.5 * state.omega.dot(&jf_w) + potential(self, &rot, &inputs.h))
    }
}

/// The rotation matrix (M to F) of the quaternion `y[0..4]`, normalised on the fly
/// (`R = I + s (w [v]x + [v]x^2)`, `s = 2/|q|^2`: no square root).
#[inline(always)]
pub(crate) fn rotation_matrix(y: &StateVector) -> Mat3 {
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
