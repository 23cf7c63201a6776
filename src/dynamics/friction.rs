//! Ball-socket dry friction (the `tau_f` of contract section 3; the paper's sections II.C and
//! III.A, which name it as the cause of the plateau at each reversal in Fig. 4 and found it too
//! expensive to simulate): Coulomb friction with stiction, `|tau_f| <= mu r N` with N the magnitude
//! of the net tendon force on the ball (`mu_s` stuck, `mu_k` sliding, isotropic in 3-D). The
//! right-hand side while sliding, its analytic Jacobian, and the breakaway test at rest; the
//! stick-slip integration that uses them is `crate::integrate`'s.

use crate::geometry::kinematics::arc_angle;
use crate::mechanics::stretch;
use crate::model::Model;
use crate::{Mat3, Vec3};
use nalgebra::UnitQuaternion;

use super::equations::rotation_matrix;
use super::inputs::{Drives, Inputs};
use super::jacobian::Jacobian;
use super::state::{Lever, StateVector, StepError};

/// Bisection steps for the breakaway direction with an anisotropic inertia.
const BREAKAWAY_ITERATIONS: usize = 60;

impl Model {
    /// The tendon torque `A t` (N.m, F) and the net tendon force on the ball `sum_n t_n d_n` (N, F)
    /// at rotation matrix `rm`. `d_n` is the unit tangent at `O_n` of the great circle from
    /// `a = R I_n` through `O_n`, pointing away from a (the direction in which the tendon leaves the
    /// ball): with `w = a x O_n`, `d_n = (w x O_n) / (|w| r)`, so that `O_n x (t_n d_n) = r t_n u_n`
    /// (normalised eq. 3).
    #[inline(always)]
    pub(crate) fn tendon_torque_force(
        &self,
        rm: &Mat3,
        drives: &Drives,
        mut each: impl FnMut(f64),
    ) -> (Vec3, Vec3) {
        let layout = &self.params.layout;
        let r = layout.radius();
        let mut tau = Vec3::zeros();
        let mut force = Vec3::zeros();
        for ((o, i), d) in layout.origins().iter().zip(layout.insertions()).zip(drives) {
            let Lever { w, wn, l } = self.lever(rm, o, i);
            let s = stretch(d.h, d.l0, l);
            each(s);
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
                let s = stretch(d.h, d.l0, r * arc_angle(wn, a.dot(o)));
                if s > 0.0 && wn > 0.0 {
                    w.cross(o) * (d.k * s / (wn * r))
                } else {
                    Vec3::zeros()
                }
            })
            .collect())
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
    pub(crate) fn breakaway(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
    ) -> Option<Vec3> {
        let p = &self.params;
        let rm = rotation_matrix(y);
        let (tt, force) = self.tendon_torque_force(&rm, drives, |_| {});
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
    pub(crate) fn rhs_friction(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
        d0: &Vec3,
    ) -> StateVector {
        self.rhs_friction_fk(y, drives, tau_ext, d0).0
    }

    /// [`Model::rhs_friction`] and the kinetic friction torque's magnitude `mu_k r N` (N.m).
    #[inline(always)]
    pub(crate) fn rhs_friction_fk(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
        d0: &Vec3,
    ) -> (StateVector, f64) {
        self.rhs_friction_each(y, drives, tau_ext, d0, true, |_| {})
    }

    /// [`Model::rhs_friction_fk`], each tendon's stretch told to `each`; with `follow` false the
    /// friction torque stays along `d0` whatever omega does (a step from rest, see
    /// [`crate::integrate`]'s stick-slip integrator).
    #[inline(always)]
    pub(crate) fn rhs_friction_each(
        &self,
        y: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
        d0: &Vec3,
        follow: bool,
        each: impl FnMut(f64),
    ) -> (StateVector, f64) {
        let p = &self.params;
        let rm = rotation_matrix(y);
        let omega = Vec3::new(y[4], y[5], y[6]);
        let (tt, force) = self.tendon_torque_force(&rm, drives, each);
        let mut tau =
            self.with_body_torques(tt + tau_ext - p.damping.component_mul(&omega), &rm, &omega);
        let on = omega.norm();
        let dir = if follow && on > 0.0 && omega.dot(d0) > 0.0 {
            omega / on
        } else {
            *d0
        };
        let fk = p.friction.mu_kinetic * p.layout.radius() * force.norm();
        tau -= dir * fk;
        (self.derivative(y, &rm, &omega, tau), fk)
    }

    /// The Jacobian of [`Model::rhs_friction`] at a sliding state y (`k = f(y)`, `d0 =
    /// omega/|omega|`), and its stiff part `S = J_F^-1 d(tau_f)/d(omega)` (1/s), with
    /// `d(tau_f)/d(omega) = -(mu_k r N / |omega|) (I - d0 d0^T)`; the pose derivatives (N's among
    /// them) analytically ([`Model::friction_dphi`]), at the cost of about one evaluation.
    pub(crate) fn friction_jacobian(
        &self,
        y: &StateVector,
        k: &StateVector,
        d0: &Vec3,
        drives: &Drives,
    ) -> (Jacobian, Mat3) {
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
    pub(crate) fn friction_dphi(
        &self,
        y: &StateVector,
        k: &StateVector,
        drives: &Drives,
        d0: &Vec3,
    ) -> (Mat3, f64) {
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
            let s = stretch(d.h, d.l0, r * arc_angle(wn, c));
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
}
