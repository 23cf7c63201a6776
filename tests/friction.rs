//! Ball-socket dry friction with stiction (`tau_f` of contract section 3; paper sections II.C and
//! III.A, the plateau at each reversal in Fig. 4).

use nalgebra::UnitQuaternion;
use tendon_joint::geometry::kinematics::moment_arms;
use tendon_joint::model::Friction;
use tendon_joint::scenario::{
    commands, open_loop_command, replay, replay_smooth, run, smooth_command, HardCase, Scenario,
};
use tendon_joint::Method;
use tendon_joint::{Inputs, Model, Params, State, Tolerance, Vec3};

fn fmodel(mu_s: f64, mu_k: f64, rtol: f64) -> Model {
    with_friction(
        Params::prototype(),
        mu_s,
        mu_k,
        Tolerance {
            rtol,
            atol: rtol * 1e-2,
            method: Method::Auto,
            ..Default::default()
        },
    )
}

/// `base` with friction `mu_s / mu_k` and `tolerance`.
fn with_friction(base: Params, mu_s: f64, mu_k: f64, tolerance: Tolerance) -> Model {
    Model::new(Params {
        friction: Friction {
            mu_static: mu_s,
            mu_kinetic: mu_k,
        },
        tolerance,
        ..base
    })
    .unwrap()
}

fn pretensioned(m: &Model, theta: [f64; 3]) -> Inputs {
    Inputs {
        h: open_loop_command(m, theta, 5.0).unwrap(),
        tau_ext: Vec3::zeros(),
    }
}

#[test]
fn net_tendon_force_gives_the_tendon_torque() {
    let m = Model::prototype();
    let theta = [0.3, -0.2, 0.1];
    let inputs = pretensioned(&m, theta);
    let s = m.initial_state(theta, Vec3::zeros());
    let forces = m.tendon_forces(&s.q, &inputs).unwrap();
    let t = m.outputs(&s, &inputs).tensions;
    let a = moment_arms(m.layout(), &s.q.to_rotation_matrix());
    for (n, f) in forces.iter().enumerate() {
        assert!(t[n] > 1.0, "tendon {n} taut");
        assert!((f.norm() - t[n]).abs() < 1e-9 * t[n], "|F_n| = t_n");
        let torque = m.layout().origins()[n].cross(f);
        let expect = a.column(n) * t[n];
        assert!(
            (torque - expect).norm() < 1e-9 * expect.norm(),
            "{torque} vs {expect}"
        );
        // tangent to the ball at O_n
        assert!(f.dot(&m.layout().origins()[n]).abs() < 1e-9 * t[n] * m.layout().radius());
    }
    // pretension raises the normal force
    let loose = Inputs {
        h: open_loop_command(&m, theta, 1.0).unwrap(),
        tau_ext: Vec3::zeros(),
    };
    let fm = fmodel(0.3, 0.2, 1e-4);
    assert!(
        fm.stiction_bound(&s.q, &inputs).unwrap() > 2.0 * fm.stiction_bound(&s.q, &loose).unwrap()
    );
}

#[test]
fn friction_parameters_are_validated_and_off_by_default() {
    assert_eq!(Params::prototype().friction, Friction::OFF);
    assert!(!Params::prototype().friction.is_on());
    for (ms, mk, name) in [
        (0.2, 0.3, "mu_s"),
        (f64::NAN, 0.1, "mu_s"),
        (f64::INFINITY, 0.1, "mu_s"),
        (0.2, -0.1, "mu_k"),
        (0.2, f64::NAN, "mu_k"),
    ] {
        let e = Model::new(Params {
            friction: Friction {
                mu_static: ms,
                mu_kinetic: mk,
            },
            ..Params::prototype()
        })
        .unwrap_err();
        assert_eq!(e.parameter(), name, "{ms} {mk}: {e}");
    }
    // absent in serialised parameters = off
    let mut v = serde_json::to_value(Params::prototype()).unwrap();
    v.as_object_mut().unwrap().remove("friction");
    let p: Params = serde_json::from_value(v).unwrap();
    assert_eq!(p, Params::prototype());
}

#[test]
fn sticks_exactly_below_the_threshold_and_breaks_away_above() {
    let m = fmodel(0.3, 0.25, 1e-6);
    let inputs = pretensioned(&m, [0.0; 3]);
    let s0 = m.initial_state([0.0; 3], Vec3::zeros());
    let bound = m.stiction_bound(&s0.q, &inputs).unwrap();
    let n: Vec3 = m.tendon_forces(&s0.q, &inputs).unwrap().iter().sum();
    assert!((bound - 0.3 * m.layout().radius() * n.norm()).abs() < 1e-15);
    assert!(bound > 1e-3, "pretension presses the ball: bound {bound}");
    // the tendons balance at the commanded pose (eq. 9), so tau_o = tau_ext
    let dir = Vec3::new(0.3, 0.8, -0.5).normalize();
    let below = Inputs {
        tau_ext: dir * (0.98 * bound),
        ..inputs.clone()
    };
    let mut s = s0;
    for dt in [1e-5, 1e-3, 0.1, 0.05] {
        m.step(&mut s, dt, &below).unwrap();
        assert_eq!(s.q, s0.q, "stuck: q unchanged bit for bit");
        assert_eq!(s.omega, Vec3::zeros());
    }
    let above = Inputs {
        tau_ext: dir * (1.02 * bound),
        ..inputs
    };
    let mut s = s0;
    m.step(&mut s, 1e-3, &above).unwrap();
    assert!(s.omega.norm() > 0.0 && s.q.angle_to(&s0.q) > 0.0);
    assert!(
        s.omega.normalize().dot(&dir) > 0.5,
        "breaks away along the torque: {}",
        s.omega
    );
    // and without friction the sub-threshold torque moves it
    let f = Model::prototype();
    let mut s = s0;
    f.step(&mut s, 1e-3, &below).unwrap();
    assert!(s.q.angle_to(&s0.q) > 0.0);
}

fn swinging(m: &Model) -> (State, Inputs) {
    let s = m.initial_state([0.2, 0.0, 0.0], Vec3::new(0.5, -0.3, 0.2));
    (s, pretensioned(m, [0.2, 0.0, 0.0]))
}

#[test]
fn friction_dissipates_energy_without_damping() {
    for (ms, mk) in [(0.3, 0.25), (0.6, 0.5)] {
        let m = Model::new(Params {
            damping: Vec3::zeros(),
            friction: Friction {
                mu_static: ms,
                mu_kinetic: mk,
            },
            tolerance: Tolerance {
                rtol: 1e-9,
                atol: 1e-11,
                method: Method::Auto,
                ..Default::default()
            },
            ..Params::prototype()
        })
        .unwrap();
        let (mut s, inputs) = swinging(&m);
        let e0 = m.energy(&s, &inputs).unwrap();
        let ke0 = e0
            - m.energy(
                &State {
                    omega: Vec3::zeros(),
                    ..s
                },
                &inputs,
            )
            .unwrap();
        let mut e_prev = e0;
        for _ in 0..300 {
            m.step(&mut s, 1e-3, &inputs).unwrap();
            let e = m.energy(&s, &inputs).unwrap();
            assert!(e <= e_prev + 1e-9 * ke0, "energy gained: {e_prev} -> {e}");
            e_prev = e;
        }
        assert!(
            e_prev < e0 - 0.5 * ke0,
            "mu {ms}: {e0} -> {e_prev} (KE0 {ke0})"
        );
        assert_eq!(s.omega, Vec3::zeros(), "comes to rest and sticks");
    }
}

/// Runs of exactly zero omega (stuck) in samples, as (start time, duration) longer than 4 ms.
fn plateaus(model: &Model, sc: &Scenario) -> Vec<(f64, f64)> {
    let out = run(model, sc, |_| {}).unwrap();
    let mut runs = Vec::new();
    let mut start = None;
    for s in &out {
        match (s.omega == [0.0; 3], start) {
            (true, None) => start = Some(s.t),
            (false, Some(t0)) => {
                if s.t - t0 > 4e-3 {
                    runs.push((t0, s.t - t0));
                }
                start = None;
            }
            _ => {}
        }
    }
    runs
}

#[test]
fn plateau_at_each_reversal_of_the_open_loop_sine() {
    // Fig. 4: theta1 = 20 deg sin(2 pi 0.5 t), open loop, no pretension
    let sc = Scenario::paper_fig4();
    assert!(plateaus(&Model::prototype(), &sc).is_empty());
    let runs = plateaus(&fmodel(0.6, 0.3, 1e-4), &sc);
    // reversals of the reference at t = 0.5, 1.5, 2.5 s: one plateau right after each
    assert_eq!(runs.len(), 3, "{runs:?}");
    for ((t0, d), rev) in runs.iter().zip([0.5, 1.5, 2.5]) {
        assert!(*t0 >= rev - 0.02 && *t0 < rev + 0.05, "{runs:?}");
        assert!(*d >= 0.008, "{runs:?}");
    }
}

#[test]
fn one_long_step_equals_many_short_ones_with_friction() {
    let m = fmodel(0.6, 0.5, 1e-8);
    let (s0, inputs) = swinging(&m);
    let go = |dt: f64, n: usize| {
        let mut s = s0;
        let mut stops = 0;
        for _ in 0..n {
            let moving = s.omega != Vec3::zeros();
            m.step(&mut s, dt, &inputs).unwrap();
            stops += usize::from(moving && s.omega == Vec3::zeros());
        }
        (s, stops)
    };
    let (a, _) = go(0.1, 1);
    let (b, stops) = go(1e-5, 10_000);
    let (c, _) = go(1e-3, 100);
    assert!(stops >= 1, "the run must include a stop");
    for x in [&b, &c] {
        let err = a.q.angle_to(&x.q);
        assert!(err < 1e-6, "{err:e}");
        assert!(
            (a.omega - x.omega).norm() < 1e-4,
            "{} vs {}",
            a.omega,
            x.omega
        );
    }
}

/// `q` bits after 0.5 s of the paper's sine (5 N pretension, 1 ms held steps, and under the smooth
/// command with 10 ms calls), recorded with the frictionless code, held and smooth. Recorded
/// again when the arc angles moved to [`tendon_joint::geometry::kinematics::arc_angle`] (its
/// own rounding, within 4 ulp of atan2's), with the exponential method added, when its steps
/// moved to a grid (below), and when its estimate under inputs that vary kept the part a stale
/// linearisation adds (the exponential smooth run moved by 4.2e-10 rad, and is now 1.0e-10 rad
/// from DOPRI5 at rtol 1e-12 where it was 3.5e-10), and when a held call's last step formed its
/// estimate's `f` at the state as the call leaves it (`BEFORE_CALL_END`).
const BASELINE: [(Method, [u64; 4], [u64; 4]); 4] = [
    (
        Method::Auto,
        [
            4607045503268681104,
            13748127269387562584,
            4595426077590176565,
            4531681863884208286,
        ],
        [
            4607045502328688940,
            13748189073408765321,
            4595426098907774533,
            4531723234651059480,
        ],
    ),
    (
        Method::Dopri5,
        [
            4607045503268627686,
            13748127487070971010,
            4595426077591388125,
            4531681807190963614,
        ],
        [
            4607045502328688940,
            13748189073408765321,
            4595426098907774533,
            4531723234651059480,
        ],
    ),
    (
        Method::Rodas4,
        [
            4607045503268301802,
            13748127229732690247,
            4595426077598778968,
            4531681768355986149,
        ],
        [
            4607045502329534740,
            13748189171021680883,
            4595426098888592773,
            4531723286523062378,
        ],
    ),
    (
        Method::Exponential,
        [
            4607045503268681104,
            13748127269387562584,
            4595426077590176565,
            4531681863884208286,
        ],
        [
            4607045502329194137,
            13748189154040802541,
            4595426098896317218,
            4531723269734651768,
        ],
    ),
];

/// The Auto and exponential held runs before a held call's last exponential step formed `f`
/// for its estimate at the new state as the call leaves it (its orientation normalised), whose
/// levers the next call's first evaluation reuses: the estimate moved by round-off, and the runs
/// by 1.9e-12 rad (held, as recorded: the smooth runs are unchanged).
const BEFORE_CALL_END: [(Method, [u64; 4]); 2] = [
    (
        Method::Auto,
        [
            4607045503268681425,
            13748127269144772586,
            4595426077590169271,
            4531681863349791446,
        ],
    ),
    (
        Method::Exponential,
        [
            4607045503268681425,
            13748127269144772586,
            4595426077590169271,
            4531681863349791446,
        ],
    ),
];

/// The Auto and exponential runs before the exponential method's steps moved to a grid of
/// whole fractions of each call (and Auto to it for held inputs at rtol >= 1e-5, from DOPRI5):
/// held, smooth.
const BEFORE_GRID: [(Method, [u64; 4], [u64; 4]); 2] = [
    (
        Method::Auto,
        [
            4607045503268627686,
            13748127487070971010,
            4595426077591388125,
            4531681807190963614,
        ],
        [
            4607045502328688940,
            13748189073408765321,
            4595426098907774533,
            4531723234651059480,
        ],
    ),
    (
        Method::Exponential,
        [
            4607045503268653663,
            13748127399922828078,
            4595426077590798877,
            4531681846261068224,
        ],
        [
            4607045502300643096,
            13748182789451105376,
            4595426099543824373,
            4531721044628250465,
        ],
    ),
];

/// The same runs recorded before friction was added, with glibc's atan2 for the arc angles
/// (Auto then took DOPRI5 for held inputs): held, smooth.
const BEFORE_ARC_ANGLE: [(Method, [u64; 4], [u64; 4]); 2] = [
    (
        Method::Dopri5,
        [
            4607045503268627686,
            13748127487071330209,
            4595426077591388127,
            4531681807191056026,
        ],
        [
            4607045502328688941,
            13748189073409143239,
            4595426098907774508,
            4531723234651181716,
        ],
    ),
    (
        Method::Rodas4,
        [
            4607045503268301793,
            13748127229733390343,
            4595426077598779163,
            4531681768352139375,
        ],
        [
            4607045502329534434,
            13748189170958862486,
            4595426098888599742,
            4531723286505741896,
        ],
    ),
];

fn bits(q: &UnitQuaternion<f64>) -> [u64; 4] {
    [q.w.to_bits(), q.i.to_bits(), q.j.to_bits(), q.k.to_bits()]
}

fn from_bits(b: [u64; 4]) -> UnitQuaternion<f64> {
    let [w, x, y, z] = b.map(f64::from_bits);
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(w, x, y, z))
}

#[test]
fn frictionless_default_is_bit_identical_to_before() {
    let sc = Scenario {
        duration: 0.5,
        ..Scenario::paper_sine()
    };
    let run = |method| {
        let m = Model::new(Params {
            tolerance: Tolerance {
                rtol: 1e-4,
                atol: 1e-4 * 1e-2, // as recorded
                method,
                ..Default::default()
            },
            ..Params::prototype()
        })
        .unwrap();
        let a = replay(&m, &sc, &commands(&m, &sc).unwrap()).unwrap();
        let b = replay_smooth(&m, &sc, &smooth_command(&m, &sc).unwrap(), 0.01).unwrap();
        (*a.last().unwrap(), *b.last().unwrap())
    };
    for (method, held, smooth) in BASELINE {
        let (a, b) = run(method);
        assert_eq!(bits(&a), held, "{method:?} held");
        assert_eq!(bits(&b), smooth, "{method:?} smooth");
    }
    for (method, held) in BEFORE_CALL_END {
        let moved = run(method).0.angle_to(&from_bits(held));
        assert!(moved < 1e-10, "{method:?}: {moved:e} rad");
    }
    // the step grid moved these by less than the tolerance (measured: 2.7e-10 rad held, Auto
    // and exponential; 3.8e-8 rad smooth, exponential; the smooth Auto run, DOPRI5, is unchanged)
    for (method, held, smooth) in BEFORE_GRID {
        let (a, b) = run(method);
        for (q, before) in [(a, held), (b, smooth)] {
            let moved = q.angle_to(&from_bits(before));
            assert!(moved < 1e-7, "{method:?}: {moved:e} rad");
        }
    }
    // the arc-angle polynomial moved these runs by round-off only (measured: 5e-16 to 4e-13 rad)
    for (method, held, smooth) in BEFORE_ARC_ANGLE {
        let (a, b) = run(method);
        for (q, before) in [(a, held), (b, smooth)] {
            let moved = q.angle_to(&from_bits(before));
            assert!(moved < 1e-12, "{method:?}: {moved:e} rad");
        }
    }
}

#[test]
fn fig4_with_friction_converges_to_a_tight_reference() {
    // equal accuracy at the default tolerance: the frictionless run is within 3e-7 rad of its
    // rtol = 1e-9 reference on this case (measured, `cargo bench --bench friction`), and the runs
    // with friction must be as close; mu 0.6/0.5 slides slowly for long stretches, where the
    // friction is stiffest (a rule that stopped the joint when the steps got short once stopped
    // the rtol 1e-9 run at 0.14 rad/s and put the two 7e-3 rad apart)
    let sc = Scenario::paper_fig4();
    for (mu_s, mu_k) in [(0.3, 0.25), (0.6, 0.5)] {
        let reference = run(&fmodel(mu_s, mu_k, 1e-9), &sc, |_| {}).unwrap();
        let out = run(&fmodel(mu_s, mu_k, 1e-4), &sc, |_| {}).unwrap();
        let err = out
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a.theta[0] - b.theta[0]).abs())
            .fold(0.0, f64::max);
        assert!(
            err < 1e-6,
            "mu {mu_s}/{mu_k}: max |theta1 - reference| = {err:e} rad"
        );
    }
}

/// A ramp of external torque along `dir` reaching `bound` at `t_break`, tendons held.
struct Ramp {
    h: Vec<f64>,
    dir: Vec3,
    bound: f64,
    t_break: f64,
}

impl tendon_joint::InputSignal for Ramp {
    fn h(&self, _t: f64, h: &mut [f64]) {
        h.copy_from_slice(&self.h);
    }
    fn tau_ext(&self, t: f64) -> Vec3 {
        self.dir * (self.bound * t / self.t_break)
    }
}

#[test]
fn advance_sticks_until_the_ramp_reaches_the_threshold() {
    let m = fmodel(0.3, 0.25, 1e-6);
    let inputs = pretensioned(&m, [0.0; 3]);
    let s0 = m.initial_state([0.0; 3], Vec3::zeros());
    let sig = Ramp {
        h: inputs.h.clone(),
        dir: Vec3::new(0.0, 0.6, 0.8),
        bound: m.stiction_bound(&s0.q, &inputs).unwrap(),
        t_break: 0.0523,
    };
    let mut s = s0;
    for _ in 0..5 {
        m.advance(&mut s, 0.01, &sig).unwrap();
        assert_eq!((s.q, s.omega), (s0.q, Vec3::zeros()), "stuck at {}", s.time);
    }
    m.advance(&mut s, 0.002, &sig).unwrap(); // to 0.052
    assert_eq!(s.q, s0.q);
    m.advance(&mut s, 0.002, &sig).unwrap(); // to 0.054
    assert!(s.omega.norm() > 0.0 && s.omega.normalize().dot(&sig.dir) > 0.5);
}

/// Plain Coulomb friction, `mu_s = mu_k` (which the FMU's `mu_k <= mu_s` allows), and nearly
/// equal coefficients, at the FMU's default tolerance, under a slow tilt held over 1 ms calls:
/// at breakaway the torque beyond the static bound is one call's increment of the ramp, a tiny
/// fraction of `mu_k r N`. A step from rest that let the friction follow omega amplified the
/// round-off across the breakaway direction (its components there relax at `mu_k r N / (J
/// |omega|)`, without bound at rest), every step from rest turned back, and the call failed
/// with the step size at 1e-14 s (or, at 0.3 / 0.299, used up its ten million steps). Each run
/// must break away, and agree with a run at rtol 1e-10.
#[test]
fn equal_coefficients_break_away_and_slide_at_the_default_tolerance() {
    for (mu_s, mu_k) in [(0.3, 0.3), (0.6, 0.6), (0.3, 0.2999)] {
        let run = |tolerance: Tolerance| {
            let m = with_friction(Params::prototype(), mu_s, mu_k, tolerance);
            let mut s = m.initial_state([0.0; 3], Vec3::zeros());
            let mut path = Vec::new();
            for k in 1..=600 {
                let t = k as f64 * 1e-3;
                let inputs = pretensioned(&m, [0.6 * t, 0.2 * t, 0.0]);
                m.step(&mut s, 1e-3, &inputs).unwrap_or_else(|e| {
                    panic!("mu {mu_s} / {mu_k}, rtol {}: call {k}: {e}", tolerance.rtol)
                });
                path.push(s.q);
            }
            path
        };
        let loose = run(Tolerance::default());
        let tight = run(Tolerance {
            rtol: 1e-10,
            atol: 1e-12,
            ..Default::default()
        });
        let moved = loose.last().unwrap().angle();
        assert!(moved > 0.1, "mu {mu_s} / {mu_k}: broke away ({moved} rad)");
        let err = loose
            .iter()
            .zip(&tight)
            .map(|(a, b)| a.angle_to(b))
            .fold(0.0, f64::max);
        println!("mu {mu_s} / {mu_k}: moved {moved:.3} rad, {err:.2e} rad from rtol 1e-10");
        assert!(
            err < 1e-5,
            "mu {mu_s} / {mu_k}: {err:.2e} rad from rtol 1e-10"
        );
    }
    // The call of the default `excite` at 0.554 s (its first breakaway) with mu 0.3 / 0.3, from
    // rest at home: it failed at the default tolerance, 8 us into the call.
    let m = with_friction(Params::prototype(), 0.3, 0.3, Tolerance::default());
    let mut s = m.initial_state([0.0; 3], Vec3::zeros());
    let inputs = Inputs {
        h: vec![
            0.00043027811184494073,
            0.0011588618024028744,
            0.0011321280640132119,
            0.0004104771885714807,
        ],
        tau_ext: Vec3::zeros(),
    };
    let report = m.step(&mut s, 1e-3, &inputs).unwrap();
    assert!(s.omega.norm() > 0.0, "broke away");
    assert!(report.accepted < 100, "{report:?}");
}

/// Friction coefficients a user may well enter, on the integrators' hard case (slack tendons,
/// gravity, a full inertia) and on Fig. 4 without pretension, held over 1 ms at the default
/// tolerance: every call must end within 200,000 internal steps. Before the step from rest was
/// mended, the hard case at 0.3 / 0.3 spent 5.1 million steps (135 s of wall) in its sixth call,
/// and the default `excite` at 0.05 / 0.05 4.2 million in one call.
#[test]
fn plausible_coefficients_step_through_the_hard_case_and_fig4() {
    let pairs = [
        (0.3, 0.3),
        (0.05, 0.05),
        (2.0, 2.0),
        (0.3, 0.0),
        (0.6, 0.1),
        (1.0, 0.9),
        (0.3, 0.25),
    ];
    let tolerance = Tolerance {
        max_steps: 200_000,
        ..Default::default()
    };
    for (mu_s, mu_k) in pairs {
        for case in ["hard", "fig4"] {
            let base = if case == "hard" {
                HardCase::params()
            } else {
                Params::prototype()
            };
            let m = with_friction(base, mu_s, mu_k, tolerance);
            let (cmds, theta0) = if case == "hard" {
                (HardCase::commands(&m, 2.0).unwrap(), HardCase::theta(0.0))
            } else {
                let sc = Scenario::paper_fig4();
                (commands(&m, &sc).unwrap(), sc.reference.theta(0.0))
            };
            let mut s = m.initial_state(theta0, Vec3::zeros());
            let mut inputs = Inputs::zeros(m.n_tendons());
            for (k, h) in cmds.iter().enumerate() {
                inputs.h.copy_from_slice(h);
                m.step(&mut s, 1e-3, &inputs)
                    .unwrap_or_else(|e| panic!("{case}, mu {mu_s} / {mu_k}: call {k}: {e}"));
            }
        }
    }
}
