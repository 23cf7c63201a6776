//! The explicit Dormand-Prince 5(4) pair ([`DOPRI5`]): one step, and the method as the adaptive
//! loop runs it (FSAL: the derivative at the end of an accepted step starts the next). Cheap
//! steps, but stability-limited on the stiff tendon modes to about 1 ms on the prototype.

use super::adaptive::OneStep;
use super::controller::{error_norm, StepController, DOPRI5_CONTROL};
use super::report::StepReport;
use super::system::{Eq7, System};
use super::tableau::DOPRI5;
use crate::dynamics::equations::TautMask;
use crate::dynamics::inputs::Excite;
use crate::dynamics::state::{comb7, StateVector};
use crate::model::Tolerance;

/// One Dormand-Prince 5(4) step of size `h` from `y` at absolute time `t`, `k1 = f(y)`: the
/// 5th-order solution, the derivative there (FSAL), the scaled RMS error norm, and which tendons
/// are taut there ([`System::f_mask`]).
#[inline(always)]
pub(crate) fn dopri_step<S: System>(
    sys: &mut S,
    t: f64,
    y: &StateVector,
    k1: &StateVector,
    h: f64,
    tol: &Tolerance,
) -> (StateVector, StateVector, f64, TautMask) {
    let c = &DOPRI5;
    let at = |sys: &mut S, ci: f64| {
        if S::VARYING {
            sys.at(t + ci * h);
        }
    };
    let y2 = comb7(|i| y[i] + h * c.a21 * k1[i]);
    at(sys, c.c2);
    let k2 = sys.f(&y2);
    let y3 = comb7(|i| y[i] + h * (c.a31 * k1[i] + c.a32 * k2[i]));
    at(sys, c.c3);
    let k3 = sys.f(&y3);
    let y4 = comb7(|i| y[i] + h * (c.a41 * k1[i] + c.a42 * k2[i] + c.a43 * k3[i]));
    at(sys, c.c4);
    let k4 = sys.f(&y4);
    let y5 = comb7(|i| y[i] + h * (c.a51 * k1[i] + c.a52 * k2[i] + c.a53 * k3[i] + c.a54 * k4[i]));
    at(sys, c.c5);
    let k5 = sys.f(&y5);
    let y6 = comb7(|i| {
        y[i] + h * (c.a61 * k1[i] + c.a62 * k2[i] + c.a63 * k3[i] + c.a64 * k4[i] + c.a65 * k5[i])
    });
    at(sys, c.c6);
    let k6 = sys.f(&y6);
    let yn = comb7(|i| {
        y[i] + h * (c.b1 * k1[i] + c.b3 * k3[i] + c.b4 * k4[i] + c.b5 * k5[i] + c.b6 * k6[i])
    });
    at(sys, c.c7);
    let (k7, end) = sys.f_mask(&yn);
    let est = comb7(|i| {
        h * (c.e1 * k1[i]
            + c.e3 * k3[i]
            + c.e4 * k4[i]
            + c.e5 * k5[i]
            + c.e6 * k6[i]
            + c.e7 * k7[i])
    });
    (yn, k7, error_norm(&est, y, &yn, tol), end)
}

/// DOPRI5 in the adaptive loop: `k1` is the derivative at the current point (FSAL), `k7` that at
/// the end of the last attempt.
#[derive(Default)]
pub(crate) struct Dopri5 {
    k1: Option<StateVector>,
    k7: StateVector,
    /// The taut tendons of `k1` (the call's first) or of the last attempt's `k7`, until taken.
    mask: Option<TautMask>,
}

impl OneStep for Dopri5 {
    const CONTROL: StepController = DOPRI5_CONTROL;

    #[inline(always)]
    fn prepare<E: Excite>(
        &mut self,
        sys: &mut Eq7<'_, E>,
        t: f64,
        y: &StateVector,
        rep: &mut StepReport,
    ) {
        if self.k1.is_none() {
            sys.at(t);
            let (k1, mask) = sys.f_mask(y);
            self.k1 = Some(k1);
            self.mask = Some(mask);
            rep.evaluations += 1;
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
        let k1 = self.k1.as_ref().expect("prepared");
        let (yn, k7, err, end) = dopri_step(sys, t, y, k1, h, tol);
        rep.evaluations += 6;
        self.k7 = k7;
        self.mask = Some(end);
        Some((yn, err))
    }

    #[inline(always)]
    fn take_mask(&mut self) -> Option<TautMask> {
        self.mask.take()
    }

    #[inline(always)]
    fn accepted(&mut self) {
        self.k1 = Some(self.k7);
    }

    #[inline(always)]
    fn rejected<E: Excite>(&mut self, sys: &mut Eq7<'_, E>, t: f64) {
        // k1 stays valid, but the inputs were moved to later stages: bring them back
        sys.at(t);
    }
}
