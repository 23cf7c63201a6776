//! The integrators against references (a tight DOPRI5 run, fixed-step RK4), their order, their
//! determinism and energy balance, and the Jacobians against central differences.

use super::rodas4::rodas_step;
use super::system::Eq7;
use super::*;
use crate::dynamics::inputs::Held;
use crate::dynamics::state::pack;
use crate::dynamics::state::{comb7, StateVector};
use crate::model::{Friction, Tolerance};
use crate::scenario::open_loop_command;
use nalgebra::{Quaternion, UnitQuaternion};

fn model(method: Method, rtol: f64, atol: f64) -> Model {
    Model::new(Params::prototype().with_tolerance(method, rtol, atol)).unwrap()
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

/// `n` classical RK4 steps of `h` from `y` on eq. 7 with held `inputs` (independent of every
/// integrator under test): the references of the tests below.
fn rk4(m: &Model, inputs: &Inputs, mut y: StateVector, h: f64, n: usize) -> StateVector {
    let drives = m.drives(inputs).unwrap();
    let f = |y: &StateVector| m.rhs(y, &drives, &inputs.tau_ext);
    for _ in 0..n {
        let k1 = f(&y);
        let k2 = f(&comb7(|i| y[i] + 0.5 * h * k1[i]));
        let k3 = f(&comb7(|i| y[i] + 0.5 * h * k2[i]));
        let k4 = f(&comb7(|i| y[i] + h * k3[i]));
        y = comb7(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    y
}

#[test]
fn jacobian_matches_central_differences() {
    let m = model(Method::Rodas4, 1e-6, 1e-8);
    let (s, inputs) = slack_case(&m);
    let mut inputs = inputs;
    inputs.h[0] += 1e-3; // all taut
    let drives = m.drives(&inputs).unwrap();
    // a non-unit q: the Jacobian must also hold off the unit sphere
    let y: StateVector = std::array::from_fn(|i| pack(&s)[i] * if i < 4 { 1.3 } else { 1.0 });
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
        friction: Friction {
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
    let f = |y: &StateVector| m.rhs_friction(y, &drives, &inputs.tau_ext, &d0);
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
fn rodas_and_exponential_match_dopri_reference_through_slack_transitions() {
    // the exponential method's linearisation is formed with tendon 1 taut or slack and goes
    // stale at every transition: the error control must see that and form it again
    let reference = model(Method::Dopri5, 1e-12, 1e-14);
    let (s0, inputs) = slack_case(&reference);
    let (r, changes) = run(&reference, s0, &inputs, 1e-3, 200);
    assert!(
        changes >= 2,
        "tendon 1 must go slack and taut again ({changes} changes)"
    );
    let cases = [
        (Method::Rodas4, 1e-6, 1e-5),
        (Method::Rodas4, 1e-9, 1e-8),
        (Method::Exponential, 1e-3, 1e-4),
        (Method::Exponential, 1e-4, 1e-5),
        (Method::Exponential, 1e-6, 1e-7),
        (Method::Exponential, 1e-9, 1e-9),
    ];
    for (method, rtol, bound) in cases {
        let m = model(method, rtol, rtol * 1e-2);
        let (s, _) = run(&m, s0, &inputs, 1e-3, 200);
        let err = s.q.angle_to(&r.q);
        assert!(err < bound, "{method:?}, rtol {rtol}: angle error {err:e}");
        assert!(
            (s.omega - r.omega).norm() < 1e3 * bound,
            "{method:?}, rtol {rtol}: omega {} vs {}",
            s.omega,
            r.omega
        );
        assert_eq!(s.linearisation.is_some(), method == Method::Exponential);
    }
    // and DOPRI5 stays selectable and agrees
    let m = model(Method::Dopri5, 1e-9, 1e-11);
    let (s, _) = run(&m, s0, &inputs, 1e-3, 200);
    assert!(s.q.angle_to(&r.q) < 1e-8);
}

#[test]
fn exponential_step_has_local_order_five() {
    // single steps of h, h/2, h/4 from a taut, moving state with a fresh linearisation, against
    // RK4 with h/2000 steps: ETDRK4 is of classical order 4, so its local error falls by 2^5 =
    // 32 when h halves; its linear part is exact, so already at |lambda| h ~ 1 (a loose
    // tolerance, so that each step is taken whole)
    let m = model(Method::Exponential, 1e-2, 1e-4);
    let (s0, mut inputs) = slack_case(&m);
    inputs.h[0] += 1e-3;
    let y0 = pack(&s0);
    let mut errs = Vec::new();
    for h in [4e-4, 2e-4, 1e-4] {
        let mut s = s0;
        s.linearisation = None;
        // one call of one step: a hint of h and a call of h
        s.step_hint = h;
        let rep = m.step(&mut s, h, &inputs).unwrap();
        assert_eq!((rep.accepted, rep.rejected), (1, 0), "h = {h}");
        let y = pack(&s);
        let yr = rk4(&m, &inputs, y0, h / 2000.0, 2000);
        // the call normalises q: compare the rotation, and omega
        let qr = UnitQuaternion::new_normalize(Quaternion::new(yr[0], yr[1], yr[2], yr[3]));
        let err = s.q.angle_to(&qr) + (4..7).map(|i| (y[i] - yr[i]).abs() * h).sum::<f64>();
        errs.push(err);
    }
    let ratios: Vec<f64> = errs.windows(2).map(|w| w[0] / w[1]).collect();
    assert!(
        ratios.iter().all(|r| *r > 20.0 && *r < 50.0),
        "local errors {errs:?}, ratios {ratios:?}"
    );
}

#[test]
fn exponential_is_exact_for_the_linear_part() {
    // a tiny amplitude around equilibrium makes eq. 7 linear to round-off: one 5 ms step, over
    // about ten periods of the fastest tendon mode, lands on RK4's 1 us steps
    let m = model(Method::Exponential, 1e-2, 1e-6);
    let mut inputs = Inputs::zeros(4);
    inputs.h = open_loop_command(&m, [0.0; 3], 5.0).unwrap();
    let s0 = m.initial_state([1e-7, -2e-7, 1e-7], Vec3::new(1e-4, 0.0, -1e-4));
    let mut s = s0;
    s.step_hint = 5e-3;
    let rep = m.step(&mut s, 5e-3, &inputs).unwrap();
    assert_eq!(rep.accepted, 1, "{rep:?}");
    let y = rk4(&m, &inputs, pack(&s0), 1e-6, 5000);
    let q_ref = UnitQuaternion::new_normalize(Quaternion::new(y[0], y[1], y[2], y[3]));
    let err = s.q.angle_to(&q_ref);
    assert!(err < 1e-12, "angle error {err:e} (amplitude 2e-7 rad)");
    let werr = (s.omega - Vec3::new(y[4], y[5], y[6])).norm();
    assert!(werr < 1e-9, "omega error {werr:e}");
}

#[test]
fn rodas_matches_a_fixed_step_rk4_reference() {
    // classical RK4 with 2 us steps on the same right-hand side (independent of both integrators)
    let m = model(Method::Rodas4, 1e-9, 1e-11);
    let (s0, inputs) = slack_case(&m);
    let y = rk4(&m, &inputs, pack(&s0), 2e-6, 25_000);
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
    let drives = m.drives(&inputs).unwrap();
    let tau = inputs.tau_ext;
    let mut eq = Eq7 {
        model: &m,
        excite: &Held,
        drives: drives.clone(),
        tau,
    };
    let y0 = pack(&s0);
    let f0 = m.rhs(&y0, &drives, &tau);
    let jac = m.jacobian(&y0, &f0, &drives, &tau);
    let tol = m.params.tolerance;
    let mut errs = Vec::new();
    for h in [1e-4, 5e-5, 2.5e-5] {
        let (y, _) = rodas_step(&mut eq, None, 0.0, &y0, &f0, &jac, &[0.0; 7], h, &tol).unwrap();
        let yr = rk4(&m, &inputs, y0, h / 2000.0, 2000);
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
    for method in [Method::Rodas4, Method::Dopri5, Method::Exponential] {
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
fn auto_picks_rodas_for_smooth_loose_runs_dopri_for_tight_ones_and_exponential_for_held_taut_ones()
{
    let (rtol, atol) = (1e-3, 1e-5);
    let auto = model(Method::Auto, rtol, atol);
    let (s0, inputs) = slack_case(&auto);
    let sig =
        crate::dynamics::HermiteInput::new(0.0, 0.01, vec![inputs.h.clone(), inputs.h.clone()]);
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
    let tight = model(Method::Auto, 1e-6, 1e-8);
    assert_eq!(
        go(&tight, true),
        go(&model(Method::Dopri5, 1e-6, 1e-8), true)
    );
    // held: the exponential method for a call that starts with every tendon taut, DOPRI5 for
    // one that starts with a tendon slack (tendon 1 here)
    let taut = Inputs {
        h: open_loop_command(&auto, [0.2, 0.0, 0.0], 5.0).unwrap(),
        tau_ext: Vec3::zeros(),
    };
    let s_taut = auto.initial_state([0.2, 0.0, 0.0], Vec3::new(0.1, 0.0, 0.0));
    assert!(auto.stretches(&s_taut.q, &taut).iter().all(|s| *s > 0.0));
    assert!(auto.stretches(&s0.q, &inputs)[0] <= 0.0);
    let one = |m: &Model, s: &State, inputs: &Inputs| {
        let mut s = *s;
        m.step(&mut s, 0.01, inputs).unwrap();
        s
    };
    for (rtol, atol) in [(1e-5, 1e-6), (1e-4, 1e-6), (1e-3, 1e-5), (1e-2, 1e-4)] {
        let auto = model(Method::Auto, rtol, atol);
        let held = one(&model(Method::Exponential, rtol, atol), &s_taut, &taut);
        assert_eq!(one(&auto, &s_taut, &taut), held);
        assert!(held.linearisation.is_some());
        let held = one(&model(Method::Dopri5, rtol, atol), &s0, &inputs);
        assert_eq!(one(&auto, &s0, &inputs), held);
        assert!(held.linearisation.is_none());
    }
    for (rtol, atol) in [(9e-6, 1e-7), (1e-6, 1e-8)] {
        let held = go(&model(Method::Dopri5, rtol, atol), false);
        assert_eq!(go(&model(Method::Auto, rtol, atol), false), held);
        assert!(held.linearisation.is_none());
    }
}

#[test]
fn deterministic_given_state_and_inputs() {
    for method in [Method::Rodas4, Method::Dopri5, Method::Exponential] {
        let m = model(method, 1e-6, 1e-8);
        let (s0, inputs) = slack_case(&m);
        let (a, _) = run(&m, s0, &inputs, 1e-3, 50);
        let (b, _) = run(&m, s0, &inputs, 1e-3, 50);
        assert_eq!(a, b);
        // resuming from a snapshot (with its step hint) continues bit for bit
        let (mid, _) = run(&m, s0, &inputs, 1e-3, 25);
        let (c, _) = run(&m, mid, &inputs, 1e-3, 25);
        assert_eq!(a, c);
        // and so does a snapshot that kept only the linearisation's Jacobian and step (what an
        // FMU state saves): the matrix functions are formed again from them, to the same bits
        let mut saved = mid;
        saved.linearisation = mid
            .linearisation
            .map(|l| crate::Linearisation::from_jacobian(*l.jacobian(), l.step()));
        let (d, _) = run(&m, saved, &inputs, 1e-3, 25);
        assert_eq!(pack(&a).map(f64::to_bits), pack(&d).map(f64::to_bits));
        assert_eq!(a.linearisation, d.linearisation);
        assert_eq!(
            method == Method::Exponential,
            a.linearisation.is_some(),
            "{method:?}"
        );
    }
}

#[test]
fn energy_is_conserved_without_damping() {
    for method in [Method::Rodas4, Method::Exponential] {
        let mut p = Params::prototype();
        p.damping = Vec3::zeros();
        p.gyroscopic = true;
        p.inertia[(0, 1)] = 2e-7;
        p.inertia[(1, 0)] = 2e-7;
        p.tolerance = Tolerance {
            rtol: 1e-10,
            atol: 1e-12,
            method,
            ..Default::default()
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
        assert!(
            ((e - e0) / e0).abs() < 1e-6,
            "{method:?}: energy {e0} -> {e}"
        );
    }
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
    for method in [Method::Rodas4, Method::Exponential] {
        let m = model(method, 1e-8, 1e-10);
        let (s0, inputs) = slack_case(&m);
        let h0 = open_loop_command(&m, [0.2, 0.0, 0.0], 5.0).unwrap();
        let sig = Jump(h0, inputs.h.clone());
        let (mut a, mut b) = (s0, s0);
        for _ in 0..10 {
            r.advance(&mut a, 0.01, &sig).unwrap();
            m.advance(&mut b, 0.01, &sig).unwrap();
        }
        assert!(
            a.q.angle_to(&b.q) < 1e-6,
            "{method:?}: {:e}",
            a.q.angle_to(&b.q)
        );
    }
}

#[test]
fn under_a_smooth_command_every_method_is_as_accurate_as_its_tolerance() {
    // the paper's sine as a C1 command in 10 ms calls, 2 s, at rtol 1e-3: the exponential
    // method's linearisation goes stale along the trajectory, which costs accuracy under inputs
    // that vary; its estimate once took that part out and the run ended 1.7e-5 rad from the
    // reference over 10 s where RODAS4 and DOPRI5 were within 4.5e-7
    use crate::scenario::{replay_smooth, smooth_command, Scenario};
    let sc = Scenario {
        duration: 2.0,
        ..Scenario::paper_sine()
    };
    let r = model(Method::Dopri5, 1e-12, 1e-14);
    let cmd = smooth_command(&r, &sc).unwrap();
    let reference = replay_smooth(&r, &sc, &cmd, 0.01).unwrap();
    for method in [Method::Exponential, Method::Rodas4, Method::Dopri5] {
        let m = model(method, 1e-3, 1e-5);
        let run = replay_smooth(&m, &sc, &cmd, 0.01).unwrap();
        let err = run
            .iter()
            .zip(&reference)
            .map(|(a, b)| a.angle_to(b))
            .fold(0.0, f64::max);
        assert!(err < 1e-6, "{method:?}: {err:e} rad");
    }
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

#[test]
fn a_call_beyond_its_work_budget_is_refused_and_the_state_kept() {
    for method in [Method::Dopri5, Method::Rodas4, Method::Exponential] {
        let free = model(method, 1e-6, 1e-8);
        let (s0, inputs) = slack_case(&free);
        let mut s = s0;
        let used = free.step(&mut s, 0.05, &inputs).unwrap();
        let steps = used.accepted + used.rejected;
        assert!(steps > 10, "{method:?}: {steps}");
        // the same call with one step less than it needs
        let mut p = free.params().clone();
        p.tolerance.max_steps = steps - 1;
        let tight = Model::new(p).unwrap();
        let mut s = s0;
        match tight.step(&mut s, 0.05, &inputs) {
            Err(StepError::TooManySteps {
                max_steps, left, ..
            }) => {
                assert_eq!(max_steps, steps - 1);
                assert!(left > 0.0 && left < 0.05, "{left}");
            }
            other => panic!("{method:?}: {other:?}"),
        }
        assert_eq!(s, s0, "{method:?}: the state must stay as it was");
        // exactly the steps it needs: the same result as without a budget
        let mut p = free.params().clone();
        p.tolerance.max_steps = steps;
        let mut a = s0;
        Model::new(p).unwrap().step(&mut a, 0.05, &inputs).unwrap();
        let mut b = s0;
        free.step(&mut b, 0.05, &inputs).unwrap();
        assert_eq!(a, b);
    }
    let mut p = Params::prototype();
    p.tolerance.max_steps = 0;
    let e = Model::new(p).unwrap_err().to_string();
    assert!(e.contains("max_steps"), "{e}");
}

#[test]
fn a_fixed_step_forms_its_linearisation_as_planned_and_a_failed_one_changes_nothing() {
    let m = model(Method::Auto, 1e-5, 1e-6);
    let (mut s, mut inputs) = slack_case(&m);
    // taut to start with: tendon 1 taken up again
    inputs.h[0] += 1e-3;
    let mut plan = FixedPlan::new(3, 1e-3);
    let evals = |m: &Model, s: &mut State, inputs: &Inputs, plan: &mut FixedPlan| {
        m.step_fixed(s, 1e-3, inputs, plan).unwrap().evaluations
    };
    // formed at the first call (4 evaluations of the step, 3 of the Jacobian), then every third
    let got: Vec<u32> = (0..5)
        .map(|_| evals(&m, &mut s, &inputs, &mut plan))
        .collect();
    assert_eq!(got, [7, 4, 4, 7, 4]);
    // tendon 1 let out by 3 mm: the call that starts with it slack forms the linearisation
    // again, one call early, and the next keeps it
    let mut slack = inputs.clone();
    slack.h[0] -= 3e-3;
    assert!(m.stretches(&s.q, &slack)[0] < 0.0);
    assert_eq!(evals(&m, &mut s, &slack, &mut plan), 7);
    assert!(m.stretches(&s.q, &slack)[0] < 0.0);
    assert_eq!(evals(&m, &mut s, &slack, &mut plan), 4);
    // a failed call leaves the state and the plan as they were
    let (before, plan_before) = (s, plan);
    let mut bad = slack.clone();
    bad.h[2] = f64::NAN;
    assert!(m.step_fixed(&mut s, 1e-3, &bad, &mut plan).is_err());
    assert_eq!(
        (s.q, s.omega, s.time, plan),
        (before.q, before.omega, before.time, plan_before)
    );
    assert_eq!(s.linearisation, before.linearisation);
    // a call longer than the work budget allows (a gap of 1e5 s between a recording's commands,
    // 1e8 steps of 1 ms) is refused at once, naming the budget, where it ran for minutes
    let e = m
        .step_fixed(&mut s, 1e5, &slack, &mut plan)
        .unwrap_err()
        .to_string();
    assert!(e.contains("max_steps"), "{e}");
    assert_eq!((s.q, s.time, plan), (before.q, before.time, plan_before));
}

#[test]
fn with_friction_a_fixed_step_is_the_models_own() {
    let mut p = Params::prototype();
    p.friction = Friction {
        mu_static: 0.3,
        mu_kinetic: 0.25,
    };
    let m = Model::new(p).unwrap();
    let (s0, inputs) = slack_case(&m);
    let (mut a, mut b) = (s0, s0);
    let mut plan = FixedPlan::new(20, 1e-3);
    for _ in 0..20 {
        m.step(&mut a, 1e-3, &inputs).unwrap();
        m.step_fixed(&mut b, 1e-3, &inputs, &mut plan).unwrap();
    }
    assert_eq!((a.q, a.omega, a.time), (b.q, b.omega, b.time));
}

/// States around the slack case's (a non-unit q among them) with tendon 1 slack, and drives.
fn lever_cases(m: &Model) -> (Vec<StateVector>, crate::dynamics::inputs::Drives, Vec3) {
    let (s, inputs) = slack_case(m);
    let y0 = pack(&s);
    let ys = (0..20)
        .map(|k| {
            let k = f64::from(k);
            comb7(|i| {
                let wobble = (1.7 * k + 0.9 * i as f64).sin();
                if i < 4 {
                    (y0[i] + 0.01 * wobble) * (1.0 + 0.01 * k)
                } else {
                    y0[i] + wobble
                }
            })
        })
        .collect();
    (ys, m.drives(&inputs).unwrap(), inputs.tau_ext)
}

#[test]
fn eq7_from_the_levers_gives_the_bits_of_one_pass() {
    let m = model(Method::Auto, 1e-5, 1e-6);
    let (ys, slack_drives, tau) = lever_cases(&m);
    let (_, mut inputs) = slack_case(&m);
    inputs.h[0] += 1e-3; // all taut
    let taut_drives = m.drives(&inputs).unwrap();
    let mut slack = 0;
    for (k, y) in ys.iter().enumerate() {
        let drives = if k % 2 == 0 {
            &slack_drives
        } else {
            &taut_drives
        };
        let mut lv = crate::dynamics::state::Levers::NONE;
        assert!(m.levers_into(&crate::dynamics::equations::rotation_matrix(y), &mut lv));
        let mut taut = Vec::new();
        let f = m.rhs_at(y, &lv, drives, &tau, |s| taut.push(s > 0.0));
        assert_eq!(
            f.map(f64::to_bits),
            m.rhs(y, drives, &tau).map(f64::to_bits)
        );
        let (_, all) = m.rhs_taut(y, drives, &tau);
        assert_eq!(all, taut.iter().all(|t| *t));
        slack += usize::from(!all);
    }
    // both kinds of state were seen
    assert!(slack > 0 && slack < ys.len(), "{slack} of {}", ys.len());
}

#[test]
fn the_levers_a_call_keeps_serve_only_their_model_and_orientation() {
    let a = model(Method::Exponential, 1e-3, 1e-5);
    let sc = crate::scenario::Scenario::paper_sine();
    let cmds = crate::scenario::commands(&a, &sc).unwrap();
    let mut s = a.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(a.n_tendons());
    let forget = |s: &State| {
        let mut s = *s;
        s.linearisation = s.linearisation.map(|mut l| {
            l.end = crate::dynamics::state::CallEnd::NONE;
            l
        });
        s
    };
    // another layout (its levers differ), and the same model's clone
    let mut p = a.params().clone();
    let l = &p.layout;
    let mut origins = l.origins().to_vec();
    origins[0] = nalgebra::Rotation3::new(Vec3::new(0.0, 0.0, 0.02)) * origins[0];
    p.layout = crate::Layout::new(l.radius(), origins, l.insertions().to_vec()).unwrap();
    let b = Model::new(p).unwrap();
    for (k, h) in cmds.iter().take(300).enumerate() {
        inputs.h.copy_from_slice(h);
        let kept = s
            .linearisation
            .is_some_and(|l| l.end.levers_at(&a, &pack(&s)).is_some());
        assert_eq!(kept, k > 0, "call {k}");
        // a step from `x` as it is and with its kept levers forgotten give the same bits
        let same = |m: &Model, x: State| {
            let (mut x, mut y) = (x, forget(&x));
            m.step(&mut x, sc.dt, &inputs).unwrap();
            m.step(&mut y, sc.dt, &inputs).unwrap();
            assert_eq!(
                pack(&x).map(f64::to_bits),
                pack(&y).map(f64::to_bits),
                "call {k}"
            );
        };
        for m in [&a, &a.clone(), &b] {
            same(m, s);
        }
        // an orientation set by hand
        let mut x = s;
        x.q = UnitQuaternion::from_euler_angles(0.1, 0.0, 0.0) * s.q;
        same(&a, x);
        a.step(&mut s, sc.dt, &inputs).unwrap();
    }
}

/// The 60 s soak's restarted twin (2026-12-24): the virtual rig had restarted at rest, every
/// tendon on its kink (h = +/-1.5e-13 m), and its stretches were round-off (+/-2e-16 m) whose
/// signs changed from evaluation to evaluation. Each change cut the step again from the same point,
/// down to 6e-15 s, where DOPRI5 and RODAS4 gave up ("could not meet its tolerance"). Every
/// method now steps it, with and without friction, and the joint stays at rest.
#[test]
fn a_joint_at_rest_on_its_kinks_steps_on() {
    let q = [
        1.0,
        -5.197053743078181e-15,
        -6.564626189071785e-13,
        -7.0778122609914615e-12,
    ];
    let omega = Vec3::new(
        3.046016783506665e-12,
        1.02912836285294e-11,
        1.0496576580650118e-11,
    );
    let h = 1.5437986265203424e-13;
    let inputs = Inputs {
        h: vec![-h, 0.0, h, -0.0],
        tau_ext: Vec3::zeros(),
    };
    let friction = Params {
        friction: Friction {
            mu_static: 0.3,
            mu_kinetic: 0.25,
        },
        ..Params::prototype()
    };
    for (params, method) in [
        (Params::prototype(), Method::Auto),
        (Params::prototype(), Method::Dopri5),
        (Params::prototype(), Method::Rodas4),
        (Params::prototype(), Method::Exponential),
        (friction, Method::Auto),
    ] {
        let m = Model::new(params.with_tolerance(
            method,
            crate::model::DEFAULT_RTOL,
            crate::model::DEFAULT_ATOL,
        ))
        .unwrap();
        let mut s = State {
            q: UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])),
            omega,
            time: 6.03400000000035,
            step_hint: 0.005,
            linearisation: None,
        };
        for k in 0..20 {
            let r = m.step(&mut s, 1e-3, &inputs);
            let r = r.unwrap_or_else(|e| {
                panic!(
                    "{method:?}, friction {}, step {k}: {e}",
                    m.params().friction.is_on()
                )
            });
            assert!(r.accepted + r.rejected < 50, "{method:?} step {k}: {r:?}");
        }
        let theta = m.outputs(&s, &inputs).theta;
        assert!(
            theta.iter().all(|t| t.abs() < 1e-9),
            "{method:?}: {theta:?}"
        );
    }
}
