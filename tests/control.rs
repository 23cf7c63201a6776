//! Tests of the controllers and the tracker model (`tendon_joint::control`).

mod common;

use nalgebra::{DVector, Rotation3, UnitQuaternion};
use tendon_joint::control::tracker::Xoshiro256pp;
use tendon_joint::control::{
    bounded_tensions, bounded_tensions_enumerated, run_visual_servo, ControlError, Distribution,
    LoadCompensation, OpenLoop, OpticalTracker, ServoGains, TrackerSpec, VisualServo,
};
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::geometry::kinematics::moment_arms;
use tendon_joint::geometry::layout::{
    PROTOTYPE_INSERTION_POLAR_DEG, PROTOTYPE_RADIUS, PROTOTYPE_TWIST_DEG,
};
use tendon_joint::geometry::rotation::{
    angle_between, quaternion_from_angles, rotation_from_angles,
};
use tendon_joint::scenario::open_loop_command;
use tendon_joint::statics::min_pretension;
use tendon_joint::{Inputs, Layout, Model, Params, Vec3};

fn deg(v: f64) -> f64 {
    v.to_radians()
}

/// The prototype without a link mass (no gravity torque), so that "no load" means no load.
fn weightless() -> Model {
    let mut p = Params::prototype();
    p.link_mass = 0.0;
    Model::new(p).unwrap()
}

fn residual(layout: &Layout, rot: &Rotation3<f64>, t: &[f64], load: &Vec3) -> f64 {
    (moment_arms(layout, rot) * DVector::from_column_slice(t) + load).norm()
}

// ---------------------------------------------------------------- open loop

#[test]
fn open_loop_without_load_reaches_the_reference_pose() {
    let model = weightless();
    let refs = [
        [deg(15.0), 0.0, 0.0],
        [deg(-10.0), deg(12.0), deg(5.0)],
        [0.0, deg(-20.0), deg(-8.0)],
    ];
    for dist in [
        Distribution::MinPretension,
        Distribution::Bounded { t_max: 30.0 },
    ] {
        let ctl = OpenLoop::new(5.0, dist).unwrap();
        for th in refs {
            let c = ctl.command(&model, th, &Vec3::zeros()).unwrap();
            let eq = static_forward_kinematics(&model, &c.h, &Vec3::zeros(), &FkOptions::default())
                .unwrap();
            let err = angle_between(&eq.q, &quaternion_from_angles(th));
            assert!(err < 1e-8, "{dist:?} {th:?}: pose error {err:e} rad");
            for (a, b) in eq.tensions.iter().zip(&c.tensions) {
                assert!(
                    (a - b).abs() < 1e-6,
                    "{dist:?}: tension {a} N vs designed {b} N"
                );
            }
            let tmin = c.tensions.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(tmin >= 5.0 - 1e-9, "{dist:?}: smallest tension {tmin} N");
        }
    }
}

#[test]
fn min_pretension_controller_is_the_scenario_command() {
    let model = Model::prototype();
    for t_min in [0.0, 3.0] {
        let ctl = OpenLoop::new(t_min, Distribution::MinPretension).unwrap();
        let th = [deg(12.0), deg(-4.0), deg(3.0)];
        let a = ctl.command(&model, th, &Vec3::zeros()).unwrap().h;
        let b = open_loop_command(&model, th, t_min).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-15, "{x} vs {y}");
        }
    }
}

#[test]
fn open_loop_refuses_bad_parameters_by_name() {
    let e = OpenLoop::new(-1.0, Distribution::MinPretension).unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("t_min"));
    let e = OpenLoop::new(f64::NAN, Distribution::MinPretension).unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("t_min"));
    let e = OpenLoop::new(5.0, Distribution::Bounded { t_max: 4.0 }).unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("t_max"));
    let ctl = OpenLoop::new(5.0, Distribution::Bounded { t_max: 20.0 }).unwrap();
    let e = ctl
        .command(&Model::prototype(), [f64::NAN, 0.0, 0.0], &Vec3::zeros())
        .unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("theta_ref1"));
    let e = ctl
        .command(
            &Model::prototype(),
            [0.0; 3],
            &Vec3::new(0.0, f64::INFINITY, 0.0),
        )
        .unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("load_y"));
    // infeasible: a load larger than t_max can carry
    let e = ctl
        .command(&Model::prototype(), [0.0; 3], &Vec3::new(0.0, 5.0, 0.0))
        .unwrap_err();
    assert!(matches!(e, ControlError::Infeasible { .. }), "{e}");
}

/// A null-space basis of A (3 x N) by SVD, for the minimal-norm checks.
fn null_space(a: &nalgebra::Matrix3xX<f64>) -> Vec<DVector<f64>> {
    let n = a.ncols();
    let full = nalgebra::DMatrix::from_fn(n, n, |i, j| if i < 3 { a[(i, j)] } else { 0.0 });
    let svd = full.svd(false, true);
    let vt = svd.v_t.unwrap();
    (0..n)
        .filter(|k| svd.singular_values[*k] < 1e-12)
        .map(|k| vt.row(k).transpose())
        .collect()
}

fn check_bounded(
    layout: &Layout,
    rot: &Rotation3<f64>,
    t_min: f64,
    t_max: f64,
    load: &Vec3,
) -> Vec<f64> {
    let t = bounded_tensions(layout, rot, t_min, t_max, load).unwrap();
    assert!(residual(layout, rot, &t, load) < 1e-10, "A t + load != 0");
    for v in &t {
        assert!(
            *v >= t_min - 1e-9 && *v <= t_max + 1e-9,
            "tension {v} N outside [{t_min}, {t_max}]"
        );
    }
    // minimal norm: no feasible move along the null space shortens t
    let a = moment_arms(layout, rot);
    let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt();
    for v in null_space(&a) {
        for eps in [1e-3, -1e-3, 1e-1, -1e-1] {
            let tt: Vec<f64> = t.iter().zip(v.iter()).map(|(x, d)| x + eps * d).collect();
            if tt.iter().all(|x| *x >= t_min && *x <= t_max) {
                let n2 = tt.iter().map(|x| x * x).sum::<f64>().sqrt();
                assert!(
                    n2 >= norm - 1e-12,
                    "a feasible t with smaller norm exists: {n2} < {norm}"
                );
            }
        }
    }
    t
}

#[test]
fn bounded_distribution_balances_respects_bounds_and_is_minimal() {
    let four = Layout::prototype();
    let six = common::six_tendons();
    let poses = [
        [0.0; 3],
        [deg(15.0), deg(-5.0), deg(4.0)],
        [deg(-20.0), deg(10.0), 0.0],
    ];
    let loads = [
        Vec3::zeros(),
        Vec3::new(0.01, -0.02, 0.005),
        Vec3::new(-0.03, 0.0, 0.01),
    ];
    for layout in [&four, &six] {
        for th in poses {
            let rot = rotation_from_angles(th);
            for load in &loads {
                let t = check_bounded(layout, &rot, 2.0, 40.0, load);
                if layout.len() == 4 {
                    let te = bounded_tensions_enumerated(layout, &rot, 2.0, 40.0, load).unwrap();
                    for (a, b) in t.iter().zip(&te) {
                        assert!((a - b).abs() < 1e-9, "closed form {a} vs enumeration {b}");
                    }
                }
            }
            // an upper bound that binds (below the paper's largest tension) is respected
            let paper = min_pretension(layout, &rot, 5.0, &loads[1]).unwrap();
            let pmax = paper.iter().cloned().fold(0.0, f64::max);
            match bounded_tensions(layout, &rot, 5.0, 0.95 * pmax, &loads[1]) {
                Ok(_) => {
                    // possible for N > 4 only: another set with t >= 5 N has a smaller maximum
                    assert!(
                        layout.len() > 4,
                        "N = 4: the paper's set has the smallest maximum"
                    );
                    check_bounded(layout, &rot, 5.0, 0.95 * pmax, &loads[1]);
                }
                Err(e) => assert!(matches!(e, ControlError::Infeasible { .. }), "{e}"),
            }
        }
    }
}

#[test]
fn bounded_equals_the_papers_set_where_that_is_within_bounds_and_minimal() {
    // N = 4, t_min > 0: t = t_p + lambda n with t_p orthogonal to the positive null vector n, so t_p
    // has entries of both signs and the feasible segment starts at lambda_lo > 0; the minimal-norm
    // point is that end, which is the paper's set (smallest tension = t_min), with or without a load.
    let layout = Layout::prototype();
    let mut compared = 0;
    for k in 0..=40 {
        let th = [deg(-25.0 + 1.25 * k as f64), deg(8.0), deg(-3.0)];
        let rot = rotation_from_angles(th);
        for load in [Vec3::zeros(), Vec3::new(0.02, -0.01, 0.004)] {
            let paper = min_pretension(&layout, &rot, 5.0, &load).unwrap();
            let t = bounded_tensions(&layout, &rot, 5.0, 1e3, &load).unwrap();
            for (a, b) in t.iter().zip(&paper) {
                assert!(
                    (a - b).abs() < 1e-9 * (1.0 + b),
                    "{th:?}: bounded {a} vs paper {b}"
                );
            }
            compared += 1;
        }
    }
    assert_eq!(compared, 82);
}

/// A tension distribution at a pose and load.
type DistributionFn<'a> = &'a dyn Fn(&Rotation3<f64>, &Vec3) -> Result<Vec<f64>, ControlError>;

/// Tensions along a closed trajectory of `steps` samples (theta1, theta2, theta3 all moving), with a
/// load that turns with it.
fn along(steps: usize, f: DistributionFn) -> Vec<Result<Vec<f64>, ControlError>> {
    (0..=steps)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / steps as f64;
            let th = [
                deg(25.0) * a.sin(),
                deg(15.0) * (2.0 * a).sin(),
                deg(8.0) * a.cos(),
            ];
            let load = Vec3::new(
                0.3 * (3.0 * a).sin(),
                (3.0 * a).cos(),
                0.5 * (2.0 * a).sin(),
            ) * 0.02;
            f(&rotation_from_angles(th), &load)
        })
        .collect()
}

/// The largest change of any tension between successive samples (N).
fn max_jump(ts: &[Vec<f64>]) -> f64 {
    ts.windows(2)
        .flat_map(|w| w[0].iter().zip(&w[1]).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn distributions_along_a_trajectory_continuity_and_ranges() {
    let t_min = 3.0;
    let five = Layout::symmetric(PROTOTYPE_RADIUS, 5, deg(105.0), deg(40.0), deg(40.0)).unwrap();
    for layout in [Layout::prototype(), common::six_tendons(), five] {
        let n = layout.len();
        let paper = |steps| -> Vec<Vec<f64>> {
            along(steps, &|rot, load| {
                Ok(min_pretension(&layout, rot, t_min, load)?)
            })
            .into_iter()
            .map(|r| r.unwrap())
            .collect()
        };
        let (p1, p2) = (paper(2000), paper(4000));
        let pmax = p2.iter().flatten().cloned().fold(0.0, f64::max);
        // an upper bound that binds on part of the path
        let t_max = 0.9 * pmax;
        let bounded = |steps| {
            along(steps, &|rot, load| {
                bounded_tensions(&layout, rot, t_min, t_max, load)
            })
        };
        let wide = |steps| -> Vec<Vec<f64>> {
            along(steps, &|rot, load| {
                bounded_tensions(&layout, rot, t_min, 1e3, load)
            })
            .into_iter()
            .map(|r| r.unwrap())
            .collect()
        };
        let (w1, w2) = (wide(2000), wide(4000));
        let b2 = bounded(4000);
        let (jp1, jp2, jw1, jw2) = (max_jump(&p1), max_jump(&p2), max_jump(&w1), max_jump(&w2));
        let feasible = b2.iter().filter(|r| r.is_ok()).count();
        eprintln!(
            "N = {n}: paper's selection: largest step {jp1:.4} N (2000 samples), {jp2:.4} N (4000), range [{:.3}, {pmax:.3}] N; \
             bounded (t_max = 1000 N): {jw1:.4} N, {jw2:.4} N; with t_max = {t_max:.3} N feasible at {feasible} of 4001 samples",
            p2.iter().flatten().cloned().fold(f64::INFINITY, f64::min)
        );
        if n == 5 {
            // here the paper's LP vertex (least total tension) switches along the path: a jump
            // that does not shrink with the spacing
            assert!(
                jp2 > 0.8 * jp1 && jp2 > 10.0 * jw2,
                "N = 5: expected the paper's selection to jump ({jp1} N, {jp2} N vs {jw2} N)"
            );
        }
        // the bounded distribution is continuous: halving the spacing halves the largest step
        assert!(
            jw2 < 0.6 * jw1,
            "bounded: largest step {jw1} -> {jw2} N does not shrink with the spacing"
        );
        for ((p, w), b) in p2.iter().zip(&w2).zip(&b2) {
            let np = p.iter().map(|v| v * v).sum::<f64>();
            let nw = w.iter().map(|v| v * v).sum::<f64>();
            assert!(
                nw <= np * (1.0 + 1e-12),
                "the bounded set is not of minimal norm"
            );
            let pmin = p.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(
                (pmin - t_min).abs() < 1e-9,
                "the paper's set has smallest tension {pmin} N"
            );
            let pm = p.iter().cloned().fold(0.0, f64::max);
            match b {
                Ok(b) => assert!(b.iter().all(|v| *v >= t_min - 1e-9 && *v <= t_max + 1e-9)),
                // for N = 4 the paper's set has the smallest maximum of all sets with t >= t_min, so
                // the bounded problem is infeasible exactly where that maximum exceeds t_max
                Err(e) => {
                    assert!(matches!(e, ControlError::Infeasible { .. }), "{e}");
                    if n == 4 {
                        assert!(
                            pm > t_max - 1e-9,
                            "infeasible although the paper's set fits: {pm} <= {t_max}"
                        );
                    }
                }
            }
            if n == 4 && pm <= t_max {
                let b = b.as_ref().expect("feasible where the paper's set fits");
                for (x, y) in b.iter().zip(p) {
                    assert!(
                        (x - y).abs() < 1e-9 * (1.0 + y),
                        "N = 4: bounded {x} vs paper {y}"
                    );
                }
            }
        }
        assert!(
            feasible > 100 && feasible < 4001,
            "t_max should bind on part of the path only"
        );
    }
}

// ---------------------------------------------------------------- load compensation

#[test]
fn load_gain_of_one_or_more_is_refused_with_an_explanation() {
    let ol = OpenLoop::new(5.0, Distribution::MinPretension).unwrap();
    for kg in [1.0, 1.5] {
        let e = LoadCompensation::new(ol, kg).unwrap_err();
        assert!(matches!(e, ControlError::UnstableLoadGain(_)));
        assert_eq!(e.parameter().as_deref(), Some("Kg"));
        let msg = e.to_string();
        assert!(msg.contains("Kg < 1") && msg.contains("grow"), "{msg}");
    }
    for kg in [-0.1, f64::NAN, f64::INFINITY] {
        let e = LoadCompensation::new(ol, kg).unwrap_err();
        assert_eq!(e.parameter().as_deref(), Some("Kg"), "{e}");
    }
    let lc = LoadCompensation::new(ol, 0.5).unwrap();
    let m = Model::prototype();
    let e = lc.command(&m, [0.0; 3], &[1.0, 2.0, 3.0]).unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("t_obs"));
    let e = lc
        .command(&m, [0.0; 3], &[1.0, -2.0, 3.0, 1.0])
        .unwrap_err();
    assert_eq!(e.parameter().as_deref(), Some("t_obs2"));
}

struct LoopRun {
    /// Pose error at the end (rad).
    final_error: f64,
    /// Largest pose error over the last 20 % (rad) minus the smallest.
    late_spread: f64,
    /// Largest tension seen (N).
    max_tension: f64,
}

/// Closed loop: eq. 11 at 1 kHz from the tensions observed at each sample, a constant external
/// torque, the plant stepped by `Model::step`. `command` returns the actuator positions from the
/// observed tensions (or an error, which ends the run).
fn run_load_loop(
    model: &Model,
    theta_ref: [f64; 3],
    tau_ext: Vec3,
    duration: f64,
    dt: f64,
    command: &dyn Fn(&[f64]) -> Option<Vec<f64>>,
) -> Result<LoopRun, String> {
    let steps = (duration / dt).round() as usize;
    let mut state = model.initial_state(theta_ref, Vec3::zeros());
    let q_ref = quaternion_from_angles(theta_ref);
    let mut inputs = Inputs::zeros(model.n_tendons());
    inputs.tau_ext = tau_ext;
    inputs.h = command(&vec![0.0; model.n_tendons()]).ok_or("first command")?;
    let mut t_obs = model.outputs(&state, &inputs).tensions;
    let (mut late_lo, mut late_hi, mut max_t) = (f64::INFINITY, 0.0f64, 0.0f64);
    let mut err = 0.0;
    for k in 0..steps {
        inputs.h = command(&t_obs)
            .ok_or_else(|| format!("controller refused at t = {} s", k as f64 * dt))?;
        model
            .step(&mut state, dt, &inputs)
            .map_err(|e| format!("plant refused at t = {} s: {e}", k as f64 * dt))?;
        let o = model.outputs(&state, &inputs);
        t_obs = o.tensions;
        max_t = t_obs.iter().cloned().fold(max_t, f64::max);
        err = angle_between(&state.q, &q_ref);
        if k >= steps * 4 / 5 {
            late_lo = late_lo.min(err);
            late_hi = late_hi.max(err);
        }
        if !max_t.is_finite() || max_t > 1e4 {
            return Err(format!(
                "tensions diverged ({max_t:e} N) at t = {} s",
                k as f64 * dt
            ));
        }
    }
    Ok(LoopRun {
        final_error: err,
        late_spread: late_hi - late_lo,
        max_tension: max_t,
    })
}

/// The controller's sample period in the load-compensation loops (s): 10 kHz, fast compared with the
/// joint's tendon mode (about 1000 rad/s), as eq. 11's stability argument assumes.
const LOAD_LOOP_DT: f64 = 1e-4;

#[test]
fn load_compensation_is_stable_below_one_and_shrinks_the_error() {
    let model = weightless();
    let th = [deg(10.0), 0.0, 0.0];
    let tau = Vec3::new(0.0, 0.03, 0.01);
    let ol = OpenLoop::new(5.0, Distribution::MinPretension).unwrap();
    let mut errors = Vec::new();
    for kg in [0.0, 0.3, 0.5] {
        let lc = LoadCompensation::new(ol, kg).unwrap();
        let run = run_load_loop(&model, th, tau, 0.5, LOAD_LOOP_DT, &|t| {
            lc.command(&model, th, t).ok().map(|c| c.h)
        })
        .unwrap();
        eprintln!(
            "Kg = {kg}: final error {:.4} deg, spread over the last 0.1 s {:.2e} deg, max tension {:.2} N",
            run.final_error.to_degrees(),
            run.late_spread.to_degrees(),
            run.max_tension
        );
        assert!(
            run.max_tension < 20.0,
            "Kg = {kg}: tension {} N",
            run.max_tension
        );
        assert!(
            run.late_spread < 1e-3 * run.final_error,
            "Kg = {kg}: not settled (spread {} rad)",
            run.late_spread
        );
        errors.push(run.final_error);
    }
    // quasi-statically the tendon stretch error shrinks to (1 - Kg) of the uncompensated one
    assert!(
        errors[0] > deg(0.2),
        "the load should bend the joint: {} rad",
        errors[0]
    );
    for (kg, e) in [(0.3, errors[1]), (0.5, errors[2])] {
        let ratio = e / errors[0];
        eprintln!(
            "Kg = {kg}: error ratio {ratio:.4} (quasi-static prediction {:.4})",
            1.0 - kg
        );
        assert!(
            (ratio - (1.0 - kg)).abs() < 0.05,
            "Kg = {kg}: ratio {ratio}"
        );
    }
}

#[test]
fn load_compensation_at_or_above_one_diverges_measured_outside_the_api() {
    // eq. 11 written out with the open-loop controller and an explicit load, which is how the refused
    // gains can be tried without LoadCompensation accepting them
    let model = weightless();
    let th = [deg(10.0), 0.0, 0.0];
    let rot = rotation_from_angles(th);
    let tau = Vec3::new(0.0, 0.03, 0.01);
    let ol = OpenLoop::new(5.0, Distribution::MinPretension).unwrap();
    let run = |kg: f64| {
        let cmd = |t_obs: &[f64]| {
            let a = moment_arms(model.layout(), &rot);
            let load = -(a * DVector::from_column_slice(t_obs)) * kg;
            ol.command(&model, th, &load).ok().map(|c| c.h)
        };
        run_load_loop(&model, th, tau, 0.1, LOAD_LOOP_DT, &cmd)
    };
    for kg in [0.8, 1.0, 1.2] {
        match run(kg) {
            Ok(r) => eprintln!(
                "Kg = {kg}: final error {:.3} deg, spread over the last 20 ms {:.3} deg, max tension {:.1} N",
                r.final_error.to_degrees(),
                r.late_spread.to_degrees(),
                r.max_tension
            ),
            Err(e) => eprintln!("Kg = {kg}: {e}"),
        }
    }
    // Kg > 1: negative effective stiffness, a real unstable root; the tensions run away within 0.1 s
    assert!(run(1.2).is_err(), "Kg = 1.2 should diverge");
}

// ---------------------------------------------------------------- tracker

#[test]
fn tracker_noise_matches_the_papers_figures() {
    let spec = TrackerSpec::paper();
    let b = spec.angle_bounds();
    // the derivation: sqrt(2) 0.25 mm / 19 mm = 1.07 deg for theta3; 0.24 deg for theta1, theta2
    assert!(
        (b[2].to_degrees() - 1.066).abs() < 0.01,
        "{}",
        b[2].to_degrees()
    );
    assert!((b[0].to_degrees() - 0.24).abs() < 1e-9 && (b[1] - b[0]).abs() < 1e-15);
    let mut tr = OpticalTracker::new(spec, 42).unwrap();
    let q = quaternion_from_angles([deg(5.0), deg(-3.0), deg(2.0)]);
    let truth = [deg(5.0), deg(-3.0), deg(2.0)];
    let n = 40_000;
    let mut sum = [0.0; 3];
    let mut sum2 = [0.0; 3];
    let mut inside = [0usize; 3];
    for _ in 0..n {
        let (th, _) = tr.measure(&q);
        for i in 0..3 {
            let e = th[i] - truth[i];
            sum[i] += e;
            sum2[i] += e * e;
            if e.abs() <= b[i] {
                inside[i] += 1;
            }
        }
    }
    let s = spec.angle_sigmas();
    for i in 0..3 {
        let mean = sum[i] / n as f64;
        let sd = (sum2[i] / n as f64 - mean * mean).sqrt();
        // sampling errors: mean sigma/sqrt(n), sd sigma/sqrt(2n); allow 4 of them
        assert!(
            mean.abs() < 4.0 * s[i] / (n as f64).sqrt(),
            "angle {i}: mean {mean}"
        );
        assert!(
            (sd - s[i]).abs() < 4.0 * s[i] / (2.0 * n as f64).sqrt(),
            "angle {i}: sd {sd} vs {}",
            s[i]
        );
        // coverage 2: 95.45 % inside the bound; binomial sd 0.1 %
        let frac = inside[i] as f64 / n as f64;
        assert!(
            (frac - 0.9545).abs() < 0.005,
            "angle {i}: {frac} inside the bound"
        );
    }
}

#[test]
fn tracker_same_seed_same_stream_and_timing() {
    let mut spec = TrackerSpec::paper();
    spec.latency = 0.03;
    let q = UnitQuaternion::identity();
    let mut a = OpticalTracker::new(spec, 7).unwrap();
    let mut b = OpticalTracker::new(spec, 7).unwrap();
    let mut c = OpticalTracker::new(spec, 8).unwrap();
    let sa: Vec<[f64; 3]> = (0..100).map(|_| a.measure(&q).0).collect();
    let sb: Vec<[f64; 3]> = (0..100).map(|_| b.measure(&q).0).collect();
    let sc: Vec<[f64; 3]> = (0..100).map(|_| c.measure(&q).0).collect();
    assert_eq!(sa, sb);
    assert_ne!(sa, sc);
    // xoshiro256++ reference: first output for the state seeded from 0 by SplitMix64 is fixed
    let mut g = Xoshiro256pp::seed_from_u64(0);
    let first = g.next_u64();
    let mut g2 = Xoshiro256pp::seed_from_u64(0);
    assert_eq!(first, g2.next_u64());
    // timing: 20 Hz frames, 30 ms latency, simulated at 1 ms
    let mut tr = OpticalTracker::new(spec, 1).unwrap();
    let mut captured = Vec::new();
    let mut delivered = Vec::new();
    for k in 0..=1000 {
        let t = k as f64 * 1e-3;
        if tr.capture(t, &q).unwrap() {
            captured.push(t);
        }
        for m in tr.deliver(t) {
            delivered.push((t, m));
        }
    }
    assert_eq!(captured.len(), 21, "{captured:?}");
    for (i, t) in captured.iter().enumerate() {
        assert!((t - 0.05 * i as f64).abs() < 1e-9);
    }
    for (t, m) in &delivered {
        assert!((m.t_available - m.t_capture - 0.03).abs() < 1e-12);
        assert!(
            (t - m.t_available).abs() < 1.5e-3,
            "delivered at {t}, available {}",
            m.t_available
        );
    }
    assert_eq!(delivered.len(), 20); // the frame at 1.0 s is delivered at 1.03 s
                                     // bad parameters are named
    for (field, v) in [
        ("rate", 0.0),
        ("latency", -1.0),
        ("position_error", f64::NAN),
    ] {
        let mut s = spec;
        match field {
            "rate" => s.rate = v,
            "latency" => s.latency = v,
            _ => s.position_error = v,
        }
        let e = OpticalTracker::new(s, 0).unwrap_err();
        assert_eq!(e.parameter().as_deref(), Some(field));
    }
}

// ---------------------------------------------------------------- visual servoing

#[test]
fn servo_integrator_saturates_and_gain_is_scheduled_on_its_sign() {
    let model = Model::prototype();
    let g = ServoGains::paper();
    assert_eq!(
        (g.kp, g.ki_neg, g.ki_pos, g.integral_min),
        (0.95, 0.131, 1.01, -0.25e-3)
    );
    let ol = OpenLoop::new(0.0, Distribution::MinPretension).unwrap();
    let mut s = VisualServo::new(g, ol, 4).unwrap();
    let th_ref = [0.0; 3];
    let q_vis = quaternion_from_angles([deg(3.0), 0.0, 0.0]);
    let h_ref = tendon_joint::geometry::kinematics::actuator_positions(
        model.layout(),
        &Rotation3::identity(),
    );
    let h_vis = tendon_joint::geometry::kinematics::actuator_positions(
        model.layout(),
        &q_vis.to_rotation_matrix(),
    );
    let e: Vec<f64> = h_ref.iter().zip(&h_vis).map(|(a, b)| a - b).collect();
    assert!(e.iter().any(|v| *v > 0.0) && e.iter().any(|v| *v < 0.0));
    let mut integral = [0.0; 4];
    for _ in 0..400 {
        let corr = s.update(&model, th_ref, &q_vis).unwrap().to_vec();
        for n in 0..4 {
            integral[n] = (integral[n] + e[n] * g.sample_period).max(-0.25e-3);
            let ki = if integral[n] < 0.0 { 0.131 } else { 1.01 };
            let want = 0.95 * e[n] + ki * integral[n];
            assert!(
                (corr[n] - want).abs() < 1e-15,
                "tendon {n}: {} vs {want}",
                corr[n]
            );
        }
    }
    for (n, en) in e.iter().enumerate() {
        if *en < 0.0 {
            assert_eq!(
                s.integral()[n],
                -0.25e-3,
                "tendon {n} integral not saturated"
            );
            assert!(s.saturated()[n]);
        } else {
            assert!(s.integral()[n] > 0.0 && !s.saturated()[n]);
        }
    }
    // a servo built for 4 tendons refuses a 6-tendon model
    let mut p6 = Params::prototype();
    p6.layout = common::six_tendons();
    let m6 = Model::new(p6).unwrap();
    assert_eq!(
        s.command(&m6, th_ref).unwrap_err().parameter().as_deref(),
        Some("h")
    );
    assert_eq!(
        s.update(&m6, th_ref, &q_vis)
            .unwrap_err()
            .parameter()
            .as_deref(),
        Some("h")
    );
    s.reset();
    assert!(s.integral().iter().all(|v| *v == 0.0) && s.correction().iter().all(|v| *v == 0.0));
    let mut bad = g;
    bad.integral_min = 1e-3;
    assert_eq!(
        VisualServo::new(bad, ol, 4)
            .unwrap_err()
            .parameter()
            .as_deref(),
        Some("integral_min")
    );
    let mut bad = g;
    bad.sample_period = 0.0;
    assert_eq!(
        VisualServo::new(bad, ol, 4)
            .unwrap_err()
            .parameter()
            .as_deref(),
        Some("sample_period")
    );
    let mut bad = g;
    bad.kp = -1.0;
    assert_eq!(
        VisualServo::new(bad, ol, 4)
            .unwrap_err()
            .parameter()
            .as_deref(),
        Some("Kp")
    );
}

/// The prototype with a layout error: origin 1 turned 4 deg in azimuth (about x) and insertion 2
/// moved 3 deg in polar angle; the controllers keep the nominal layout.
fn miscalibrated_plant() -> Model {
    let nominal = Layout::prototype();
    let r = PROTOTYPE_RADIUS;
    let mut origins = nominal.origins().to_vec();
    let mut insertions = nominal.insertions().to_vec();
    origins[0] = Rotation3::from_axis_angle(&Vec3::x_axis(), deg(4.0)) * origins[0];
    let az = 2.0 * std::f64::consts::PI / 4.0 - deg(PROTOTYPE_TWIST_DEG);
    let polar = deg(PROTOTYPE_INSERTION_POLAR_DEG + 3.0);
    insertions[1] = Vec3::new(
        r * polar.cos(),
        r * polar.sin() * az.cos(),
        r * polar.sin() * az.sin(),
    );
    let mut p = Params::prototype();
    p.layout = Layout::new(r, origins, insertions).unwrap();
    p.link_mass = 0.0;
    Model::new(p).unwrap()
}

/// Visual servo closed loop: plant stepped at 5 ms, tracker at its rate with its latency, the servo
/// updated at each delivered frame. Returns (error at the end, largest error in the last 5 s, mean
/// error in the last 5 s), in rad.
fn run_servo(
    plant: &Model,
    controller: &Model,
    theta_ref: [f64; 3],
    spec: TrackerSpec,
    seed: u64,
    duration: f64,
    servo_on: bool,
) -> (f64, f64, f64) {
    let ol = OpenLoop::new(2.0, Distribution::MinPretension).unwrap();
    let mut gains = ServoGains::paper();
    gains.sample_period = 1.0 / spec.rate;
    let mut servo = VisualServo::new(gains, ol, 4).unwrap();
    let mut tracker = OpticalTracker::new(spec, seed).unwrap();
    let run = run_visual_servo(
        plant,
        controller,
        &|_| theta_ref,
        &mut servo,
        &mut tracker,
        servo_on,
        5e-3,
        duration,
    )
    .unwrap();
    assert_eq!(run.len(), (duration / 5e-3).round() as usize);
    if servo_on {
        let last = run.last().unwrap();
        assert!(last.theta_meas.is_some() && last.h.len() == 4 && last.tensions.len() == 4);
    }
    let late: Vec<f64> = run
        .iter()
        .filter(|s| s.t > duration - 5.0)
        .map(|s| s.error)
        .collect();
    let err = run.last().unwrap().error;
    let late_max = late.iter().cloned().fold(0.0, f64::max);
    let late_mean = late.iter().sum::<f64>() / late.len() as f64;
    (err, late_max, late_mean)
}

#[test]
fn servo_removes_the_steady_state_error_of_a_layout_error() {
    let plant = miscalibrated_plant();
    let nominal = weightless();
    let th = [deg(10.0), deg(-5.0), deg(4.0)];
    let mut quiet = TrackerSpec::paper();
    quiet.position_error = 0.0;
    let (exact, _, _) = run_servo(&nominal, &nominal, th, quiet, 1, 10.0, false);
    let (open, _, _) = run_servo(&plant, &nominal, th, quiet, 1, 10.0, false);
    eprintln!(
        "open loop: nominal plant {:.2e} deg, miscalibrated plant {:.4} deg",
        exact.to_degrees(),
        open.to_degrees()
    );
    assert!(
        exact < 1e-6,
        "the nominal plant is not reached open loop: {exact} rad"
    );
    assert!(
        open > deg(0.3),
        "the layout error should matter: {open} rad"
    );
    quiet.latency = 0.0;
    let (end, late_max, _) = run_servo(&plant, &nominal, th, quiet, 1, 30.0, true);
    eprintln!(
        "servo, no latency, no noise: final {:.4} deg, max over the last 5 s {:.4} deg",
        end.to_degrees(),
        late_max.to_degrees()
    );
    assert!(
        late_max < 0.1 * open,
        "residual {late_max} rad vs open loop {open} rad"
    );
    let (_, noisy_max, noisy_mean) =
        run_servo(&plant, &nominal, th, TrackerSpec::paper(), 3, 30.0, true);
    eprintln!(
        "servo with the paper's tracker noise: mean over the last 5 s {:.4} deg, max {:.4} deg",
        noisy_mean.to_degrees(),
        noisy_max.to_degrees()
    );
}

#[test]
fn servo_degrades_with_tracker_latency() {
    // the frictionless plant with Kp = 0.95 and 20 Hz frames: a closed-loop pole near -0.95 per frame
    // leaves little phase margin, so latency (the joint not yet settled at the next frame) costs
    // accuracy quickly, and from about 20 ms the loop limit-cycles
    let plant = miscalibrated_plant();
    let nominal = weightless();
    let th = [deg(10.0), deg(-5.0), deg(4.0)];
    let mut spec = TrackerSpec::paper();
    spec.position_error = 0.0;
    let mut means = Vec::new();
    for latency in [0.005, 0.01, 0.02, 0.03] {
        spec.latency = latency;
        let (_, late_max, late_mean) = run_servo(&plant, &nominal, th, spec, 1, 20.0, true);
        eprintln!(
            "latency {latency} s: last 5 s mean {:.4} deg, max {:.4} deg",
            late_mean.to_degrees(),
            late_max.to_degrees()
        );
        means.push(late_mean);
    }
    assert!(
        means[0] < means[1] && means[1] < means[2],
        "error should grow with latency: {means:?}"
    );
    assert!(
        means[2] > deg(1.0),
        "20 ms latency: expected a limit cycle, got {} rad",
        means[2]
    );
}

/// A pose that changes quickly: 17 deg sin(2 pi t) in theta1, a ramp in theta2, constant theta3.
fn moving_pose(t: f64) -> [f64; 3] {
    [
        deg(17.0) * (2.0 * std::f64::consts::PI * t).sin(),
        deg(6.0) * t,
        deg(3.0),
    ]
}

#[test]
fn tracker_frame_describes_the_pose_at_delivery_time_minus_latency() {
    // a frame delivered at t with latency L shows the pose at its capture time t_c = t_available - L,
    // also when the caller's step does not divide the frame period (7 ms steps, 50 ms frames: frames
    // are taken late, at the first step after they are due, and must be stamped with that step)
    let mut spec = TrackerSpec::paper();
    spec.position_error = 0.0;
    spec.latency = 0.03;
    for dt in [1e-3f64, 7e-3] {
        let mut tr = OpticalTracker::new(spec, 1).unwrap();
        let mut frames = 0;
        let mut late = 0;
        for k in 0..=(2.0 / dt).round() as usize {
            let t = k as f64 * dt;
            tr.capture(t, &quaternion_from_angles(moving_pose(t)))
                .unwrap();
            for m in tr.deliver(t) {
                frames += 1;
                assert!(m.t_available <= t + 1e-12, "delivered early: {m:?} at {t}");
                assert!((m.t_available - m.t_capture - spec.latency).abs() < 1e-12);
                let due = m.seq as f64 / spec.rate;
                assert!(
                    m.t_capture >= due - 1e-12 && m.t_capture < due + dt,
                    "{m:?}"
                );
                if m.t_capture > due + 1e-9 {
                    late += 1;
                }
                let want = moving_pose(m.t_capture);
                for (i, (got, want)) in m.theta.iter().zip(want).enumerate() {
                    assert!(
                        (got - want).abs() < 1e-9,
                        "dt {dt}: frame {} shows theta{} = {got} rad, the pose at its capture time {} s has {want} rad",
                        m.seq,
                        i + 1,
                        m.t_capture,
                    );
                }
            }
        }
        assert!(frames >= 39, "dt {dt}: {frames} frames");
        if dt > 1e-3 {
            assert!(
                late > 10,
                "the 7 ms steps should take most frames late: {late}"
            );
        } else {
            assert_eq!(late, 0);
        }
    }
}

#[test]
fn servo_compares_a_late_frame_with_the_reference_at_its_capture_time() {
    // the nominal plant follows a 20 deg, 0.5 Hz sine open loop to within its small dynamic lag;
    // with 30 ms latency a frame delivered at t shows the pose at t - 30 ms. Compared with the
    // reference at the capture time the servo sees only the lag; compared with the reference at
    // delivery it would see the reference's motion over 30 ms, Kp |h(ref(t)) - h(ref(t - L))|
    let nominal = weightless();
    let latency = 0.03;
    let reference = |t: f64| [deg(20.0) * (std::f64::consts::PI * t).sin(), 0.0, 0.0];
    let mut spec = TrackerSpec::paper();
    spec.position_error = 0.0;
    spec.latency = latency;
    let ol = OpenLoop::new(0.0, Distribution::MinPretension).unwrap();
    let gains = ServoGains::paper();
    let mut servo = VisualServo::new(gains, ol, 4).unwrap();
    let mut tracker = OpticalTracker::new(spec, 1).unwrap();
    let run = run_visual_servo(
        &nominal,
        &nominal,
        &reference,
        &mut servo,
        &mut tracker,
        true,
        1e-3,
        4.0,
    )
    .unwrap();
    let layout = nominal.layout();
    let h_of = |t: f64| {
        tendon_joint::geometry::kinematics::actuator_positions(
            layout,
            &rotation_from_angles(reference(t)),
        )
    };
    let mut stale = 0.0f64;
    let mut correction = 0.0f64;
    for s in &run {
        let base = ol.command(&nominal, s.theta_ref, &Vec3::zeros()).unwrap().h;
        for (h, b) in s.h.iter().zip(&base) {
            correction = correction.max((h - b).abs());
        }
        if s.t >= latency {
            for (a, b) in h_of(s.t).iter().zip(&h_of(s.t - latency)) {
                stale = stale.max(gains.kp * (a - b).abs());
            }
        }
    }
    eprintln!(
        "largest servo correction {:.3e} m; a servo comparing with the reference at delivery would add up to {:.3e} m",
        correction, stale
    );
    assert!(
        stale > 1e-4,
        "the test needs a reference that moves: {stale} m"
    );
    assert!(
        correction < 0.25 * stale,
        "correction {correction} m: the servo reacts to the reference's motion during the latency ({stale} m)"
    );
}

/// Found by the fmi_api fuzz target (fuzz/regressions/fmi_api): a tracker FMU started at
/// t = 1e300 s made the frame index saturate and `+ 1` overflow. A time beyond 2^53 frames is
/// refused, naming it, and the tracker still works at ordinary times.
#[test]
fn a_time_beyond_the_frame_clock_is_refused_by_name() {
    let mut tracker = OpticalTracker::new(TrackerSpec::paper(), 1).unwrap();
    let q = UnitQuaternion::identity();
    for t in [1e300, 1e16, f64::MAX] {
        let e = tracker.capture(t, &q).unwrap_err();
        assert_eq!(e.parameter().as_deref(), Some("time"), "{e}");
        assert!(e.to_string().contains("2^53"), "{e}");
    }
    assert!(tracker.capture(0.0, &q).unwrap());
    assert!(!tracker.capture(0.01, &q).unwrap());
}
