//! The Jacobian `df/dy` of the equations of motion (`Model::rhs`), for the Rosenbrock
//! integrator: the orientation columns by finite differences (they carry the tendon stiffness,
//! whose derivative jumps where a tendon goes slack or taut), everything else analytically.

use crate::model::Model;
use crate::{Mat3, Vec3};

use super::equations::rotation_matrix;
use super::inputs::Drives;
use super::state::StateVector;

/// `df/dy` of the state vector's right-hand side, row i = component i of f.
pub(crate) type Jacobian = [[f64; 7]; 7];

/// sqrt of the machine epsilon: the relative increment of the finite differences.
const SQRT_EPS: f64 = 1.4901161193847656e-8;

impl Model {
    /// The Jacobian `df/dy` of [`Model::rhs`] at `y` (with `f0 = f(y)`). `d(domega)/dq` by forward
    /// differences along the three rotations `q -> q + (delta/2) (0, e_j) * q` (3 evaluations; they
    /// carry the tendon stiffness, whose derivative jumps where a tendon goes slack), mapped to q by
    /// `dphi = 2 vec(dq * conj(q)) / |q|^2` (the rotation ignores |q|); everything else analytically
    /// (dq/dq = 0.5 L(omega), dq/domega, damping and the gyroscopic term).
    pub(crate) fn jacobian(
        &self,
        y: &StateVector,
        f0: &StateVector,
        drives: &Drives,
        tau_ext: &Vec3,
    ) -> Jacobian {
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
    pub(crate) fn jacobian_with(
        &self,
        y: &StateVector,
        g: &Mat3,
        dtau_domega: Option<Mat3>,
    ) -> Jacobian {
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
}
