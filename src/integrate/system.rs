//! What the one-step methods integrate: a right-hand side `dy/dt = f(y)` whose inputs can be moved
//! to any time within a step ([`System`]). [`Eq7`] is the joint's equations of motion with the
//! inputs of one call; [`Sliding`] the same while the ball slides in its socket.

use super::report::StepReport;
use crate::dynamics::equations::{MaskBuilder, TautMask};
use crate::dynamics::inputs::{Drives, Excite};
use crate::dynamics::jacobian::Jacobian;
use crate::dynamics::state::StateVector;
use crate::model::Model;
use crate::Vec3;

/// An ODE right-hand side as the one-step methods see it.
pub(crate) trait System {
    /// The inputs vary within a step, so they are moved to every stage's time.
    const VARYING: bool;
    /// Moves the inputs to absolute time `t` (nothing for held inputs).
    fn at(&mut self, t: f64);
    /// `dy/dt` at `y`, with the inputs where [`System::at`] put them.
    fn f(&self, y: &StateVector) -> StateVector;
    /// [`System::f`], and which tendons are taut at `y` (for the kink check of `adaptive`).
    fn f_mask(&self, y: &StateVector) -> (StateVector, TautMask);
}

/// Eq. 7 (generalised, frictionless) with the inputs of one call: held, or a signal.
pub(crate) struct Eq7<'a, E: Excite> {
    pub model: &'a Model,
    pub excite: &'a E,
    /// The per-tendon inputs where [`System::at`] last put them.
    pub drives: Drives,
    /// The external torque there (N.m, F).
    pub tau: Vec3,
}

impl<E: Excite> System for Eq7<'_, E> {
    const VARYING: bool = E::VARYING;
    #[inline(always)]
    fn at(&mut self, t: f64) {
        if E::VARYING {
            self.excite
                .set(self.model, t, &mut self.drives, &mut self.tau);
        }
    }
    #[inline(always)]
    fn f(&self, y: &StateVector) -> StateVector {
        self.model.rhs(y, &self.drives, &self.tau)
    }
    #[inline(always)]
    fn f_mask(&self, y: &StateVector) -> (StateVector, TautMask) {
        self.model.rhs_mask(y, &self.drives, &self.tau)
    }
}

impl<E: Excite> Eq7<'_, E> {
    /// The Jacobian `df/dy` at `y` (`f0 = f(y)`).
    #[inline(always)]
    pub fn jacobian(&self, y: &StateVector, f0: &StateVector) -> Jacobian {
        self.model.jacobian(y, f0, &self.drives, &self.tau)
    }
}

/// Eq. 7 with the kinetic friction torque along the sliding direction `d0` of the step's start
/// ([`Model::rhs_friction`]).
pub(crate) struct Sliding<'e, 'a, E: Excite> {
    pub eq: &'e mut Eq7<'a, E>,
    pub d0: Vec3,
}

impl<E: Excite> System for Sliding<'_, '_, E> {
    const VARYING: bool = E::VARYING;
    #[inline(always)]
    fn at(&mut self, t: f64) {
        self.eq.at(t);
    }
    #[inline(always)]
    fn f(&self, y: &StateVector) -> StateVector {
        self.eq
            .model
            .rhs_friction(y, &self.eq.drives, &self.eq.tau, &self.d0)
    }
    #[inline(always)]
    fn f_mask(&self, y: &StateVector) -> (StateVector, TautMask) {
        let eq = &self.eq;
        let mut m = MaskBuilder::default();
        let (f, _) = eq
            .model
            .rhs_friction_each(y, &eq.drives, &eq.tau, &self.d0, |s| m.push(s));
        (f, m.mask)
    }
}

/// `df/dt` at `y` and absolute time `tt` (with `f0 = f(y)` there), by a forward difference in
/// time: the signal moves the inputs. Zero for held inputs. Leaves the inputs at `tt`.
pub(crate) fn time_derivative<S: System>(
    sys: &mut S,
    tt: f64,
    y: &StateVector,
    f0: &StateVector,
    rep: &mut StepReport,
) -> StateVector {
    let mut ft = [0.0; 7];
    if S::VARYING {
        let d = ((tt + 1e-6) - tt).max(f64::MIN_POSITIVE);
        sys.at(tt + d);
        let fp = sys.f(y);
        rep.evaluations += 1;
        for i in 0..7 {
            ft[i] = (fp[i] - f0[i]) / d;
        }
        sys.at(tt);
    }
    ft
}
