//! What the one-step methods integrate: a right-hand side `dy/dt = f(y)` whose inputs can be moved
//! to any time within a step ([`System`]). [`Eq7`] is the joint's equations of motion with the
//! inputs of one call; [`Sliding`] the same while the ball slides in its socket.

use super::report::StepReport;
use crate::dynamics::equations::{rotation_matrix, MaskBuilder, TautMask};
use crate::dynamics::inputs::{Drives, Excite};
use crate::dynamics::jacobian::Jacobian;
use crate::dynamics::state::{orientation_bits, CallEnd, StateVector};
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
    /// [`System::f`] at `y`, keeping the tendons' levers there in `end` for the next call's
    /// first evaluation ([`CallEnd`]; for held inputs and at most `LEVERS` tendons, and
    /// [`CallEnd::NONE`] otherwise).
    #[inline(always)]
    pub fn f_keeping(&self, y: &StateVector, end: &mut CallEnd) -> StateVector {
        if !E::VARYING && self.model.levers_into(&rotation_matrix(y), &mut end.levers) {
            (end.model, end.q) = (self.model.id, orientation_bits(y));
            return self
                .model
                .rhs_at(y, &end.levers, &self.drives, &self.tau, |_| {});
        }
        (end.model, end.q) = (CallEnd::NONE.model, CallEnd::NONE.q);
        self.f(y)
    }

    /// A call's first evaluation, with inputs held: `f(y)` and whether every tendon is taut
    /// there, from the levers the last call kept (`end`) when they are this model's at `y`'s
    /// orientation (the same bits as from scratch).
    #[inline(always)]
    pub fn start(&self, y: &StateVector, end: Option<&CallEnd>) -> (StateVector, bool) {
        let Some(lv) = end.and_then(|e| e.levers_at(self.model, y)) else {
            return self.model.rhs_taut(y, &self.drives, &self.tau);
        };
        let mut taut = true;
        let f = self
            .model
            .rhs_at(y, lv, &self.drives, &self.tau, |s| taut &= s > 0.0);
        (f, taut)
    }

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
    /// The friction torque follows omega's direction (false: it stays along `d0`, for a step
    /// from rest).
    pub follow: bool,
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
            .rhs_friction_each(
                y,
                &self.eq.drives,
                &self.eq.tau,
                &self.d0,
                self.follow,
                |_| {},
            )
            .0
    }
    #[inline(always)]
    fn f_mask(&self, y: &StateVector) -> (StateVector, TautMask) {
        let eq = &self.eq;
        let mut m = MaskBuilder::default();
        let (f, _) =
            eq.model
                .rhs_friction_each(y, &eq.drives, &eq.tau, &self.d0, self.follow, |s| m.push(s));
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
