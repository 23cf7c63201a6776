//! The exponential integrator ([`Method::Exponential`](crate::Method)): Krogstad's fourth-order
//! exponential Runge-Kutta method (2005, "Generalized integrating factor methods for stiff PDEs",
//! J. Comput. Phys. 203, ETDRK4-B) on `dy/dt = L y + N(y, t)`, with `L` a Jacobian of eq. 7 that
//! is kept from step to step and call to call ([`Linearisation`]), and the error estimate of the
//! exponential Rosenbrock pair exprb43 (Hochbruck, Ostermann & Schweitzer 2009, "Exponential
//! Rosenbrock-type methods", SIAM J. Numer. Anal. 47, section 5.2) on its stages.
//!
//! Why: the stiff part of eq. 7 is the tendon modes (a few hundred hertz), nearly linear over a
//! millisecond. A method exact for the linear part follows them over a whole 1 ms held step
//! (the FMU's case), where DOPRI5 needs several steps and RODAS4 damps them instead. ETDRK4-B is
//! exact for linear problems and of classical order 4 for any `L` (its order conditions do not
//! assume that `L` is the Jacobian): a stale `L` only moves work to the explicitly treated `N`.
//! So the Jacobian is formed only when a step is refused with a stale `L`, and its matrix
//! functions ([`super::phi`], about six steps' worth of work) once for each step size it takes:
//! a [`Linearisation`] keeps them for the last four.
//!
//! In terms of `D(Y, c) = f(Y, t + c h) - f(y, t) - L (Y - y)` (the change of `N`; `f` moves the
//! inputs to the stage's time), one step from `y` at `t` is
//!
//! ```text
//! Y2 = y + (h/2) phi_1(hL/2) f(y)                         D2 = D(Y2, 1/2)
//! Y3 = Y2 + h phi_2(hL/2) D2                              D3 = D(Y3, 1/2)
//! Y4 = y + h phi_1(hL) f(y) + 2h phi_2(hL) D3             D4 = D(Y4, 1)
//! y1 = y + h phi_1(hL) f(y) + h (2 phi_2 - 4 phi_3)(hL) (D2 + D3) + h (4 phi_3 - phi_2)(hL) D4
//! est = 12 h phi_4(hL) (D5 - 4 D3 - (J - L) w + h df/dt),    w = y1 - y - 4 (Y3 - y),
//!                                                              D5 = D(y1, 1)
//! ```
//!
//! `f(y1)` starts the next step (first same as last). The estimate is exprb43's, the difference
//! between its orders 4 and 3, which compares `N` at the nodes 1/2 and 1 and so sees the
//! nonlinearity over the step. Its last terms are the parts of `D5 - 4 D3` that a stale `L` adds
//! (zero when `L` is the Jacobian at `y`) and that inputs varying in time add, first-order terms
//! (left in, they would make the controller shorten steps that need no shortening):
//!
//! * held inputs: the method does not suffer from the stale part (it is exact for any `L` and of
//!   order 4), so it is taken out whenever `L` is stale, by one directional difference of `f`. A
//!   step still refused is tried again with `L` formed where it starts when that part was the
//!   larger (or the step failed outright), and shortened otherwise.
//! * inputs that vary: only `h df/dt` is taken out (a difference of `f` in time). The stale part
//!   is error the method makes there: taken out as well, the paper's sine as a smooth command
//!   ended 1.7e-5 rad from the reference at rtol 1e-3, where RODAS4 and DOPRI5 were within 4.5e-7
//!   (`cargo run --release --example integrator_study`). A step refused with a stale `L` is tried
//!   again with `L` formed where it starts.
//!
//! The steps of a call lie on a grid of whole fractions of it ([`Grid`]): the step sizes a held
//! input takes (a third of the call after a jump, then the rest) are then the same numbers from
//! call to call, and their matrix functions are formed once per `L`, where sizes cut from what is
//! left of each call (`dt - dt/3`, `2 dt/3`) differ in their last bits and were formed afresh
//! nearly every call (measured on the README's held benchmark at rtol 1e-4: forming them took 46 %
//! of the instructions, and on the grid the run takes half as many; docs/integrator-study.md).
//! A step grows within a call only when the controller allows twice the current one.
//!
//! With held inputs, a call's last step forms `f(y1)` (for `D5`) at `y1` as the call leaves it
//! in the state (its quaternion normalised) and keeps the tendons' levers there
//! ([`CallEnd`](crate::dynamics::state::CallEnd)): the next call's first evaluation, at the same
//! orientation with new inputs, takes its tendon torque from them.

use super::adaptive::keep_going;
use super::controller::{error_norm, EXPONENTIAL_CONTROL};
use super::phi::{apply_columns as apply, phi};
use super::report::StepReport;
use super::system::{time_derivative, Eq7, System};
use crate::dynamics::equations::TautMask;
use crate::dynamics::inputs::Excite;
use crate::dynamics::state::{as_left, check_state, comb7, Linearisation, StateVector, PHI_SETS};
use crate::dynamics::StepError;
use crate::model::Tolerance;

impl Linearisation {
    /// The matrix functions of the current step (those of `h L`, after [`Self::prepare`]).
    #[inline(always)]
    fn matrices(&self) -> &[[[f64; 7]; 7]; 7] {
        &self.sets[self.current.unwrap_or(0)].m
    }

    /// Whether the matrix functions of the current step are those of step `h` (the current set's
    /// step is the linearisation's `h`: [`Self::prepare`] sets both).
    #[inline(always)]
    fn is_ready(&self, h: f64) -> bool {
        self.current.is_some_and(|c| self.sets[c].h == h)
    }

    /// Makes `h` the current step: its matrix functions as kept, or formed (in the slot formed
    /// longest ago); false when they are not finite.
    // index loops read best for the matrix algebra (as in `phi`)
    #[allow(clippy::needless_range_loop)]
    fn prepare(&mut self, h: f64) -> bool {
        if self.is_ready(h) {
            return true;
        }
        if let Some(c) = self.sets.iter().position(|s| s.h == h) {
            self.current = Some(c);
            self.h = h;
            return true;
        }
        let mut a = self.jac;
        for v in a.iter_mut().flatten() {
            *v *= h;
        }
        let Some(p) = phi(&a) else {
            return false;
        };
        let slot = self.next;
        let m = &mut self.sets[slot].m;
        // stored by columns, for `apply`
        for i in 0..7 {
            for j in 0..7 {
                let (p2, p3) = (p.k[2][i][j], p.k[3][i][j]);
                m[0][j][i] = 0.5 * h * p.half[1][i][j];
                m[1][j][i] = h * p.half[2][i][j];
                m[2][j][i] = h * p.k[1][i][j];
                m[3][j][i] = 2.0 * h * p2;
                m[4][j][i] = h * (2.0 * p2 - 4.0 * p3);
                m[5][j][i] = h * (4.0 * p3 - p2);
                m[6][j][i] = 12.0 * h * p.k[4][i][j];
            }
        }
        self.sets[slot].h = h;
        self.next = (slot + 1) % PHI_SETS;
        self.current = Some(slot);
        self.h = h;
        true
    }
}

/// The stages of one step of size `lin.h` from `y` at absolute time `t` (`f0 = f(y)` there):
/// the new state `y1`, `Y3` and `D3` (what the estimate needs of them).
#[inline(always)]
fn exp_stages<S: System>(
    sys: &mut S,
    t: f64,
    y: &StateVector,
    f0: &StateVector,
    lin: &Linearisation,
) -> (StateVector, StateVector, StateVector) {
    let h = lin.h;
    let [a1, a2, b1, b2, c23, e4, _] = lin.matrices();
    let l = &lin.jac_columns;
    let change = |fy: &StateVector, yy: &StateVector| change(l, y, f0, fy, yy);
    let k = apply(a1, f0);
    let y2 = comb7(|i| y[i] + k[i]);
    if S::VARYING {
        sys.at(t + 0.5 * h);
    }
    let d2 = change(&sys.f(&y2), &y2);
    let w = apply(a2, &d2);
    let y3 = comb7(|i| y2[i] + w[i]);
    let d3 = change(&sys.f(&y3), &y3);
    let v = apply(b1, f0);
    let w = apply(b2, &d3);
    let y4 = comb7(|i| y[i] + v[i] + w[i]);
    if S::VARYING {
        sys.at(t + h);
    }
    let d4 = change(&sys.f(&y4), &y4);
    let w = apply(c23, &comb7(|i| d2[i] + d3[i]));
    let z = apply(e4, &d4);
    (comb7(|i| y[i] + v[i] + w[i] + z[i]), y3, d3)
}

/// `D(Y) = f(Y) - f0 - L (Y - y)`, the change of `N` at `Y` (`fy = f(Y)`), with `l` the columns
/// of `L`.
#[inline(always)]
fn change(
    l: &[[f64; 7]; 7],
    y: &StateVector,
    f0: &StateVector,
    fy: &StateVector,
    yy: &StateVector,
) -> StateVector {
    let ly = apply(l, &comb7(|i| yy[i] - y[i]));
    comb7(|i| fy[i] - f0[i] - ly[i])
}

/// One step of size `lin.h` from `y` at absolute time `t` (`f0 = f(y)` there): the new state,
/// `f` there (inputs at `t + h`), `D5 - 4 D3` (the estimate before its matrix weight) and the
/// direction `y1 - y - 4 (Y3 - y)` along which a stale `L` changes it. A step that `ends` a call
/// with held inputs forms `f` at the new state as the call will leave it ([`as_left`]), where the
/// next call starts, and keeps the levers there in `lin` ([`Eq7::f_keeping`]).
#[inline(always)]
fn exp_step<E: Excite>(
    sys: &mut Eq7<'_, E>,
    t: f64,
    y: &StateVector,
    f0: &StateVector,
    lin: &mut Linearisation,
    ends: bool,
) -> [StateVector; 4] {
    let (yn, y3, d3) = exp_stages(sys, t, y, f0, lin);
    let (at, fn_) = if ends && !E::VARYING {
        let at = as_left(&yn);
        (at, sys.f_keeping(&at, &mut lin.end))
    } else {
        (yn, sys.f(&yn))
    };
    let d5 = change(&lin.jac_columns, y, f0, &fn_, &at);
    let v = comb7(|i| d5[i] - 4.0 * d3[i]);
    let w = comb7(|i| (yn[i] - y[i]) - 4.0 * (y3[i] - y[i]));
    [yn, fn_, v, w]
}

/// How [`Model::step_fixed`](crate::Model::step_fixed) steps: equal steps of at most `max_step`
/// over each call, and the linearisation formed again every `every` steps and whenever a step
/// starts with another set of taut tendons than the step that formed it (the Jacobian of a
/// tendon's `k_n max(0, s_n)` changes at its kink).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedPlan {
    /// Form the linearisation at least every this many steps (>= 1).
    pub every: u32,
    /// The longest step (s).
    pub max_step: f64,
    /// Steps since it was formed, and the taut tendons where it was.
    formed: Option<(u32, TautMask)>,
}

impl FixedPlan {
    /// A plan of steps of at most `max_step` (s) that forms the linearisation at the first step
    /// and then at least every `every` steps (0 is taken as 1).
    pub const fn new(every: u32, max_step: f64) -> FixedPlan {
        FixedPlan {
            every: if every == 0 { 1 } else { every },
            max_step,
            formed: None,
        }
    }
}

/// ETDRK4-B over the call `dt` from `t0` in equal steps of at most `plan.max_step`, without an
/// error estimate, with the linearisation `lin` formed where a step starts when `plan` says so
/// (or when there is none) and kept otherwise. Nothing is chosen by an error estimate, so over a
/// run the result is a smooth function of the model's parameters, except where a tendon goes
/// slack or taut. Returns the state and the counts; on error `lin` and `plan` are as they were.
pub(crate) fn fixed<E: Excite>(
    sys: &mut Eq7<'_, E>,
    mut y: StateVector,
    t0: f64,
    dt: f64,
    lin: &mut Option<Linearisation>,
    plan: &mut FixedPlan,
) -> Result<(StateVector, StepReport), StepError> {
    if plan.max_step.is_nan() || plan.max_step <= 0.0 {
        return Err(StepError::BadStep(plan.max_step));
    }
    // a call of max_step that its times' round-off made longer (by 1e-12 relative, at t = 50 s
    // on a 1 ms grid) is one step, not two
    let n = (dt / plan.max_step * (1.0 - 1e-9)).ceil().max(1.0);
    // the model's work budget, as the error-controlled integrators keep it: a call so long
    // against max_step (a gap of 1e5 s in a recording's commands) is refused, not run for hours
    let budget = sys.model.params.tolerance.max_steps;
    if n > f64::from(budget) {
        return Err(StepError::TooManySteps {
            max_steps: budget,
            time: t0,
            left: dt,
            step: dt / n,
        });
    }
    let (n, h) = (n as u32, dt / n);
    // a linearisation formed in the call replaces `lin` only when the call succeeds
    let mut formed: Option<Linearisation> = None;
    let mut counts = plan.formed;
    let mut evaluations = 0;
    for k in 0..n {
        let t = t0 + f64::from(k) * h;
        sys.at(t);
        let (fy, mask) = sys.f_mask(&y);
        evaluations += 4;
        let have = formed.is_some() || lin.is_some();
        match counts.as_mut() {
            Some((steps, was)) if have && *steps < plan.every && *was == mask => *steps += 1,
            _ => {
                evaluations += 3;
                formed = Some(Linearisation::from_jacobian(sys.jacobian(&y, &fy), 0.0));
                counts = Some((1, mask));
            }
        }
        let m = match formed.as_mut() {
            Some(f) => f,
            None => lin.as_mut().expect("kept only when there is one"),
        };
        if !m.prepare(h) {
            // the matrix functions of h L are not finite
            return Err(StepError::StepTooSmall { time: t, step: h });
        }
        y = exp_stages(sys, t, &y, &fy, m).0;
        check_state(&y)?;
    }
    if formed.is_some() {
        *lin = formed;
    }
    plan.formed = counts;
    Ok((
        y,
        StepReport {
            accepted: n,
            rejected: 0,
            evaluations,
        },
    ))
}

/// A call's steps on a grid: the part of the call from `base` (s from its start) to its end cut
/// into `n` equal cells, `k` of them done, each step `m` cells. A step is the fraction `m/n` of
/// that length in lowest terms, so that the same step reached by different routes (`dt - dt/3`
/// and `2 dt/3`) is the same number. The grid changes by whole factors where it can: a rejected
/// step refines it; a step allowed to grow takes a whole multiple of itself where the steps done
/// and to do allow, and cuts the rest into equal steps where they do not and it may grow
/// fourfold. So the few step sizes a held input takes recur from call to call, and their matrix
/// functions are formed once per linearisation.
struct Grid {
    dt: f64,
    base: f64,
    n: u64,
    k: u64,
    m: u64,
}

fn gcd(mut a: u64, mut b: u64) -> u64 {
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The most cells a grid holds; a finer one starts again where the steps have come to.
const MAX_GRID: u64 = 1 << 40;

impl Grid {
    /// The grid of `dt` from `base` in steps of at most `want` (s), or of `cached` (the step
    /// whose matrix functions are formed) when it divides the rest and is within a factor of two
    /// below `want`. `None` when the steps would be more than [`MAX_GRID`].
    fn new(dt: f64, base: f64, want: f64, cached: f64) -> Option<Grid> {
        let len = dt - base;
        let mut n = (len / want * (1.0 - 1e-12)).ceil().max(1.0);
        if cached > 0.0 && cached <= want * (1.0 + 1e-12) && cached >= 0.5 * want {
            let j = (len / cached).round();
            if j >= 1.0 && (j * cached - len).abs() <= 1e-12 * len {
                n = j;
            }
        }
        (n <= MAX_GRID as f64).then_some(Grid {
            dt,
            base,
            n: n as u64,
            k: 0,
            m: 1,
        })
    }

    fn len(&self) -> f64 {
        self.dt - self.base
    }

    /// The step (s): `m/n` of the grid's length, the fraction in lowest terms.
    fn h(&self) -> f64 {
        let g = gcd(self.m, self.n);
        (self.m / g) as f64 * self.len() / (self.n / g) as f64
    }

    /// The time done (s from the call's start); exactly `dt` at the end.
    fn t(&self) -> f64 {
        if self.done() {
            self.dt
        } else {
            self.base + self.k as f64 * self.len() / self.n as f64
        }
    }

    fn done(&self) -> bool {
        self.k >= self.n
    }

    /// Whether the current step ends the call.
    fn last(&self) -> bool {
        self.k + self.m >= self.n
    }

    /// The step done (the steps always fit the rest a whole number of times).
    fn advance(&mut self) {
        self.k += self.m;
    }

    /// Each cell cut into `j`, in lowest terms; false when that would be more than
    /// [`MAX_GRID`] cells.
    fn split(&mut self, j: u64, m: u64) -> bool {
        let (Some(n), Some(k)) = (self.n.checked_mul(j), self.k.checked_mul(j)) else {
            return false;
        };
        let g = gcd(gcd(n, k), m);
        if n / g > MAX_GRID {
            return false;
        }
        (self.n, self.k, self.m) = (n / g, k / g, m / g);
        true
    }

    /// Steps of at most `want` (s), a whole fraction of the current one; false when the grid
    /// cannot hold them (the caller starts a new one).
    fn refine(&mut self, want: f64) -> bool {
        let j = (self.h() / want * (1.0 - 1e-12)).ceil().max(1.0);
        if j > MAX_GRID as f64 {
            return false;
        }
        let j = j as u64;
        if self.m % j == 0 {
            self.m /= j;
            return true;
        }
        self.split(j, self.m)
    }

    /// Longer steps, of at most `want` (s): a whole multiple of the step where the steps done and
    /// to do are whole multiples of it, or else, when `want` is at least four steps, the rest cut
    /// into equal steps.
    fn coarsen(&mut self, want: f64) {
        let cells = self.n - self.k;
        let most = (want / self.h() * (1.0 + 1e-12)).floor() as u64;
        if let Some(d) = (2..=most.min(cells / self.m))
            .rev()
            .find(|d| self.k % (d * self.m) == 0 && cells % (d * self.m) == 0)
        {
            self.m *= d;
            return;
        }
        if most < 4 {
            return;
        }
        let rest = cells as f64 * self.len() / self.n as f64;
        let steps = (rest / want * (1.0 - 1e-12)).ceil().max(1.0) as u64;
        if steps * self.m >= cells {
            return;
        }
        if cells % steps == 0 {
            self.m = cells / steps;
        } else {
            // a grid too fine for it keeps the steps it has
            self.split(steps, cells);
        }
    }
}

/// Integrates `y` from absolute time `t0` over `dt`, starting with the step size `hint` (0: none)
/// and the linearisation `lin` (updated on success). `first`: `f(y)` at `t0` when the caller has
/// it (counted here as an evaluation). Returns the state, the step size proposed for the next
/// call, and the counts. For held inputs, the levers where the call ends are kept in `lin` for
/// the next call's first evaluation ([`CallEnd`](crate::dynamics::state::CallEnd)): a pure
/// function of the model and the orientation, used only where both match, so that those of a
/// refused last step do no harm.
#[allow(clippy::too_many_arguments)]
pub(crate) fn integrate<E: Excite>(
    sys: &mut Eq7<'_, E>,
    y: StateVector,
    first: Option<StateVector>,
    t0: f64,
    dt: f64,
    hint: f64,
    tol: &Tolerance,
    lin: &mut Option<Linearisation>,
) -> Result<(StateVector, f64, StepReport), StepError> {
    // the linearisation is changed in place (it is 2.7 KB, and most calls leave it as it is),
    // and put back as it was if the call fails
    let mut before: Option<Option<Linearisation>> = None;
    let result = integrate_with(sys, y, first, t0, dt, hint, tol, lin, &mut before);
    if result.is_err() {
        if let Some(b) = before {
            *lin = b;
        }
    }
    result
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn integrate_with<E: Excite>(
    sys: &mut Eq7<'_, E>,
    mut y: StateVector,
    first: Option<StateVector>,
    t0: f64,
    dt: f64,
    hint: f64,
    tol: &Tolerance,
    memory: &mut Option<Linearisation>,
    before: &mut Option<Option<Linearisation>>,
) -> Result<(StateVector, f64, StepReport), StepError> {
    let control = EXPONENTIAL_CONTROL;
    let mut rep = StepReport::default();
    let want = if hint > 0.0 { hint } else { dt.min(1e-4) };
    let Some(mut grid) = Grid::new(dt, 0.0, want, memory.as_ref().map_or(0.0, |m| m.h)) else {
        return Err(StepError::StepTooSmall {
            time: t0,
            step: dt / MAX_GRID as f64,
        });
    };
    let mut h = grid.h();
    let mut t = 0.0;
    let mut proposal = h;
    // the linearisation was formed at the current point
    let mut fresh = false;
    let mut f0 = first;
    rep.evaluations += u32::from(first.is_some());
    while !grid.done() {
        sys.at(t0 + t);
        let fy = *f0.get_or_insert_with(|| {
            rep.evaluations += 1;
            sys.f(&y)
        });
        if memory.as_ref().is_none_or(|m| !m.is_ready(h)) {
            before.get_or_insert(*memory);
        }
        let m = match memory.as_mut() {
            Some(m) => m,
            None => {
                rep.evaluations += 3;
                fresh = true;
                memory.insert(Linearisation::from_jacobian(sys.jacobian(&y, &fy), 0.0))
            }
        };
        // the error norm of the step, and that of the part a stale L added to the raw estimate
        let (y_new, f_new, err, stale) = if m.prepare(h) {
            let [yn, fnew, v, w] = exp_step(sys, t0 + t, &y, &fy, m, grid.last());
            rep.evaluations += 4;
            let mut err = error_norm(&apply(&m.matrices()[6], &v), &y, &yn, tol);
            let mut stale = 0.0;
            if E::VARYING && err.is_finite() {
                // inputs that vary add -h df/dt to D_5 - 4 D_3 (its nodes' times: h - 4 h/2), a
                // first-order term the method does not suffer from: take it out. What a stale L
                // adds is kept (error the method makes here, the module documentation), so a
                // step refused with a stale L forms it again
                let ft = time_derivative(sys, t0 + t, &y, &fy, &mut rep);
                let e = &m.matrices()[6];
                err = error_norm(&apply(e, &comb7(|i| v[i] + h * ft[i])), &y, &yn, tol);
                stale = if fresh { 0.0 } else { f64::INFINITY };
            } else if !fresh && err.is_finite() {
                // a stale L adds (J - L)(delta_5 - 4 delta_3) to D_5 - 4 D_3, a term the method
                // itself does not suffer from on held inputs (it is exact for any L); take it
                // out with one directional difference of f along w, and judge the step by the
                // rest
                let wn = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                let yn_norm = y.iter().map(|x| x * x).sum::<f64>().sqrt();
                if wn > 0.0 {
                    let eps = 1.4901161193847656e-8 * (1.0 + yn_norm) / wn;
                    let fw = sys.f(&comb7(|i| y[i] - eps * w[i]));
                    rep.evaluations += 1;
                    let lw = apply(&m.jac_columns, &w);
                    let jw = comb7(|i| -(fw[i] - fy[i]) / eps - lw[i]);
                    stale = error_norm(&apply(&m.matrices()[6], &jw), &y, &yn, tol);
                    err = error_norm(
                        &apply(&m.matrices()[6], &comb7(|i| v[i] - jw[i])),
                        &y,
                        &yn,
                        tol,
                    );
                }
            }
            let ok = yn.iter().all(|v| v.is_finite()) && err.is_finite();
            (yn, fnew, if ok { err } else { f64::INFINITY }, stale)
        } else {
            (y, fy, f64::INFINITY, 0.0)
        };
        if err <= 1.0 {
            grid.advance();
            t = grid.t();
            y = y_new;
            // f at the new point, with the inputs at its time (first same as last)
            f0 = Some(f_new);
            fresh = false;
            rep.accepted += 1;
            proposal = h * control.grow(err, 0.0);
            if !grid.done() && proposal >= 2.0 * h {
                grid.coarsen(proposal);
                h = grid.h();
            }
        } else {
            rep.rejected += 1;
            if !fresh && (stale > err || !err.is_finite()) {
                // L is further from the Jacobian here than the step is from being accepted:
                // form it here and try the same step again
                before.get_or_insert(*memory);
                *memory = None;
            } else {
                let fac = control.reject_factor(err).unwrap_or(0.1);
                if !grid.refine(h * fac) {
                    // finer than the grid holds: a new grid over the rest
                    grid = Grid::new(dt, t, h * fac, 0.0).ok_or(StepError::StepTooSmall {
                        time: t0 + t,
                        step: h * fac,
                    })?;
                }
                h = grid.h();
            }
        }
        keep_going(&rep, tol, t0, t, dt, h)?;
    }
    Ok((y, proposal, rep))
}
