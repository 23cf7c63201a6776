//! The Rosenbrock method RODAS4 ([`RODAS4`]): one step, and the method as the adaptive loop runs
//! it (one Jacobian per step point, reused after a rejection there). L-stable and stiffly accurate,
//! so the stiff tendon modes (|lambda| ~ 2000 1/s) are damped for any step instead of limiting it.

use super::adaptive::OneStep;
use super::controller::{error_norm, StepController, RODAS4_CONTROL};
use super::lu::Lu7;
use super::report::StepReport;
use super::system::{time_derivative, Eq7, System};
use super::tableau::RODAS4;
use crate::dynamics::inputs::Excite;
use crate::dynamics::jacobian::Jacobian;
use crate::dynamics::state::{comb7, StateVector};
use crate::model::Tolerance;
use crate::{Mat3, Vec3};

/// One RODAS4 step of size `h` from `y` at absolute time `t` (`f0 = f(y)`, `jac = df/dy`, `ft =
/// df/dt` there): the new state and the scaled RMS norm of the embedded error; `None` when
/// `I/(h gamma) - J` is singular.
///
/// With `filter = Some(S)`, S the stiff part of `d(domega)/d(omega)`, the error estimate is
/// `(I - h gamma S)^-1 u6` on omega (Hairer & Wanner II, section IV.8, eq. 8.20, used there for
/// RADAU5): a stiff, non-oscillating component's transient, which the method damps and the
/// embedded solution does not, is not counted as error.
#[allow(clippy::too_many_arguments)]
pub(crate) fn rodas_step<S: System>(
    sys: &mut S,
    filter: Option<&Mat3>,
    t: f64,
    y: &StateVector,
    f0: &StateVector,
    jac: &Jacobian,
    ft: &StateVector,
    h: f64,
    tol: &Tolerance,
) -> Option<(StateVector, f64)> {
    let c = &RODAS4;
    let mut m = [[0.0; 7]; 7];
    let fac = 1.0 / (h * c.gamma);
    for i in 0..7 {
        for j in 0..7 {
            m[i][j] = -jac[i][j];
        }
        m[i][i] += fac;
    }
    let lu = Lu7::new(m)?;
    let at = |sys: &mut S, alpha: f64| {
        if S::VARYING {
            sys.at(t + alpha * h);
        }
    };
    let hi = 1.0 / h;
    let u1 = lu.solve(comb7(|i| f0[i] + h * c.d1 * ft[i]));
    let y2 = comb7(|i| y[i] + c.a21 * u1[i]);
    at(sys, c.alpha2);
    let f = sys.f(&y2);
    let u2 = lu.solve(comb7(|i| f[i] + hi * c.c21 * u1[i] + h * c.d2 * ft[i]));
    let y3 = comb7(|i| y[i] + c.a31 * u1[i] + c.a32 * u2[i]);
    at(sys, c.alpha3);
    let f = sys.f(&y3);
    let u3 = lu.solve(comb7(|i| {
        f[i] + hi * (c.c31 * u1[i] + c.c32 * u2[i]) + h * c.d3 * ft[i]
    }));
    let y4 = comb7(|i| y[i] + c.a41 * u1[i] + c.a42 * u2[i] + c.a43 * u3[i]);
    at(sys, c.alpha4);
    let f = sys.f(&y4);
    let u4 = lu.solve(comb7(|i| {
        f[i] + hi * (c.c41 * u1[i] + c.c42 * u2[i] + c.c43 * u3[i]) + h * c.d4 * ft[i]
    }));
    let y5 = comb7(|i| y[i] + c.a51 * u1[i] + c.a52 * u2[i] + c.a53 * u3[i] + c.a54 * u4[i]);
    at(sys, 1.0);
    let f = sys.f(&y5);
    let u5 = lu.solve(comb7(|i| {
        f[i] + hi * (c.c51 * u1[i] + c.c52 * u2[i] + c.c53 * u3[i] + c.c54 * u4[i])
    }));
    // stiffly accurate: the last two stages are at t + h and add their increments to y5
    let y6 = comb7(|i| y5[i] + u5[i]);
    let f = sys.f(&y6);
    let u6 = lu.solve(comb7(|i| {
        f[i] + hi * (c.c61 * u1[i] + c.c62 * u2[i] + c.c63 * u3[i] + c.c64 * u4[i] + c.c65 * u5[i])
    }));
    let yn = comb7(|i| y6[i] + u6[i]);
    let mut est = u6;
    if let Some(s) = filter {
        let m = Mat3::identity() - s * (h * c.gamma);
        if let Some(v) = m
            .try_inverse()
            .map(|mi| mi * Vec3::new(u6[4], u6[5], u6[6]))
        {
            est[4] = v.x;
            est[5] = v.y;
            est[6] = v.z;
        }
    }
    let err = error_norm(&est, y, &yn, tol);
    if yn.iter().all(|v| v.is_finite()) {
        Some((yn, if err.is_finite() { err } else { f64::INFINITY }))
    } else {
        Some((yn, f64::INFINITY))
    }
}

/// RODAS4 in the adaptive loop: the Jacobian, `f` and `df/dt` at the current step point, kept
/// until a step from it is accepted.
#[derive(Default)]
pub(crate) struct Rodas4 {
    point: Option<(Jacobian, StateVector, StateVector)>,
}

impl OneStep for Rodas4 {
    const CONTROL: StepController = RODAS4_CONTROL;

    #[inline(always)]
    fn prepare<E: Excite>(
        &mut self,
        sys: &mut Eq7<'_, E>,
        t: f64,
        y: &StateVector,
        rep: &mut StepReport,
    ) {
        if self.point.is_none() {
            sys.at(t);
            let f0 = sys.f(y);
            let jac = sys.jacobian(y, &f0);
            rep.evaluations += 4;
            let ft = time_derivative(sys, t, y, &f0, rep);
            self.point = Some((jac, f0, ft));
        }
    }

    #[inline(always)]
    fn attempt<E: Excite>(
        &mut self,
        sys: &mut Eq7<'_, E>,
        t: f64,
        y: &StateVector,
        h: f64,
        tol: &Tolerance,
        rep: &mut StepReport,
    ) -> Option<(StateVector, f64)> {
        let (jac, f0, ft) = self.point.as_ref().expect("prepared");
        let step = rodas_step(sys, None, t, y, f0, jac, ft, h, tol);
        rep.evaluations += 5;
        step
    }

    #[inline(always)]
    fn accepted(&mut self) {
        self.point = None;
    }

    #[inline(always)]
    fn rejected<E: Excite>(&mut self, _: &mut Eq7<'_, E>, _: f64) {}
}
