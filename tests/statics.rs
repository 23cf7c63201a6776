//! Statics: force closure (eq. 8) by independent tests, minimum pretension (eqs. 9-10), and the
//! inverse-kinematics / static-forward-kinematics round trip.

mod common;

use proptest::prelude::*;
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::geometry::kinematics::moment_arms;
use tendon_joint::geometry::rotation::{angles_from_quaternion, rotation_from_angles};
use tendon_joint::scenario::open_loop_command;
use tendon_joint::statics::{
    closure_margin, force_closure, force_closure_general, force_closure_lanes, min_pretension,
    StaticsError, LANES,
};
use tendon_joint::{Layout, Model, Params, Vec3};

fn wide_angles() -> impl Strategy<Value = [f64; 3]> {
    [-1.6f64..1.6, -1.6f64..1.6, -1.6f64..1.6]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// LANES poses at once give each pose's own result, for 4 tendons (the lanes path) and 6
    /// (pose by pose).
    #[test]
    fn force_closure_in_lanes_is_force_closure_of_each_pose(
        thetas in proptest::collection::vec(wide_angles(), LANES)
    ) {
        let rots: Vec<_> = thetas.iter().map(|&t| rotation_from_angles(t)).collect();
        let mut r = [[0.0; LANES]; 9];
        for (l, rot) in rots.iter().enumerate() {
            for (k, row) in r.iter_mut().enumerate() {
                row[l] = rot[(k / 3, k % 3)];
            }
        }
        for layout in [Layout::prototype(), common::six_tendons()] {
            let lanes = force_closure_lanes(&layout, &r);
            for (l, rot) in rots.iter().enumerate() {
                prop_assert_eq!(lanes[l], force_closure(&layout, rot), "pose {} {:?}", l, thetas[l]);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Three independent tests agree: the N = 4 cofactor sign test, the dual-cone (extreme ray)
    /// test for any N, and the sign of the convex-hull margin.
    #[test]
    fn force_closure_tests_agree(theta in wide_angles()) {
        let layout = Layout::prototype();
        let rot = rotation_from_angles(theta);
        let fast = force_closure(&layout, &rot);
        let a = moment_arms(&layout, &rot);
        let w: Vec<Vec3> = (0..4).map(|n| a.column(n).into_owned()).collect();
        let dual = force_closure_general(&w);
        let margin = closure_margin(&layout, &rot);
        if margin.abs() > 1e-9 {
            prop_assert_eq!(fast, dual, "theta {:?}", theta);
            prop_assert_eq!(fast, margin > 0.0, "theta {:?} margin {}", theta, margin);
        }
        let six = common::six_tendons();
        let m6 = closure_margin(&six, &rot);
        if m6.abs() > 1e-9 {
            prop_assert_eq!(force_closure(&six, &rot), m6 > 0.0);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// The minimum-pretension set balances the load and its smallest tension is t_min; for N = 4 the
    /// paper's iteration gives the least total tension, as the LP-vertex enumeration does for N = 6.
    #[test]
    fn min_pretension_balances_and_is_minimal(theta in [-0.5f64..0.5, -0.5f64..0.5, -0.35f64..0.35],
                                              t_min in 0.0f64..10.0,
                                              load in [-0.05f64..0.05, -0.05f64..0.05, -0.05f64..0.05]) {
        let load = Vec3::new(load[0], load[1], load[2]);
        for layout in [Layout::prototype(), common::six_tendons()] {
            let rot = rotation_from_angles(theta);
            prop_assume!(force_closure(&layout, &rot));
            let t = min_pretension(&layout, &rot, t_min, &load).unwrap();
            let a = moment_arms(&layout, &rot);
            let tv = nalgebra::DVector::from_vec(t.clone());
            let resid = (&a * tv) + load;
            prop_assert!(resid.norm() < 1e-10 * (1.0 + t.iter().sum::<f64>()), "residual {}", resid.norm());
            let mn = t.iter().cloned().fold(f64::INFINITY, f64::min);
            prop_assert!((mn - t_min).abs() < 1e-9 * (1.0 + t_min), "min {} vs t_min {}", mn, t_min);
            if layout.len() == 4 {
                // the solution set is t_p + lambda n with n > 0: any other balanced set with min >= t_min
                // has larger total tension. Check against a nudged one.
                let minor = |skip: usize| {
                    let cols: Vec<usize> = (0..4).filter(|c| *c != skip).collect();
                    nalgebra::Matrix3::from_columns(&[a.column(cols[0]), a.column(cols[1]), a.column(cols[2])]).determinant()
                };
                let null: Vec<f64> = (0..4).map(|j| if j % 2 == 0 { minor(j) } else { -minor(j) }).collect();
                let s = if null.iter().all(|x| *x > 0.0) { 1.0 } else { -1.0 };
                prop_assert!(null.iter().all(|x| s * x > 0.0), "force closure means a positive null vector");
                let bigger: Vec<f64> = (0..4).map(|k| t[k] + 1e-3 * s * null[k]).collect();
                prop_assert!(bigger.iter().sum::<f64>() > t.iter().sum::<f64>());
            }
        }
    }

    /// Inverse kinematics with pretension, then static forward kinematics, returns the pose.
    #[test]
    fn ik_then_static_fk_returns_the_pose(theta in [-0.45f64..0.45, -0.45f64..0.45, -0.3f64..0.3], t_min in 0.5f64..10.0) {
        let model = Model::new(Params { gravity: Vec3::zeros(), ..Params::prototype() }).unwrap();
        let h = open_loop_command(&model, theta, t_min).unwrap();
        let eq = static_forward_kinematics(&model, &h, &Vec3::zeros(), &FkOptions::default()).unwrap();
        for (i, (got, want)) in eq.theta.iter().zip(&theta).enumerate() {
            prop_assert!((got - want).abs() < 1e-9, "theta{}: {} vs {}", i + 1, got, want);
        }
        let mn = eq.tensions.iter().cloned().fold(f64::INFINITY, f64::min);
        prop_assert!((mn - t_min).abs() < 1e-6 * t_min, "min tension {} vs {}", mn, t_min);
        prop_assert!(eq.slack.iter().all(|s| !s));
    }
}

#[test]
fn fk_with_gravity_and_torque_balances() {
    let model = Model::prototype();
    let theta = [0.2, -0.1, 0.05];
    let h = open_loop_command(&model, theta, 3.0).unwrap();
    let tau = Vec3::new(0.0, 0.01, -0.005);
    let eq = static_forward_kinematics(&model, &h, &tau, &FkOptions::default()).unwrap();
    // independent residual: tendon torque + load + gravity at the returned pose
    let rot = eq.q.to_rotation_matrix();
    let p = model.params();
    let t = tendon_joint::mechanics::tensions(model.layout(), &rot, p.ea, p.l_route, &h);
    let tau_t = tendon_joint::mechanics::torque_from_tensions(model.layout(), &rot, &t);
    let tau_g = (rot * p.com).cross(&(p.gravity * p.link_mass));
    assert!((tau_t + tau + tau_g).norm() < 1e-11);
    assert_eq!(angles_from_quaternion(&eq.q), eq.theta);
    // the load moved the joint off the commanded pose
    assert!((eq.theta[1] - theta[1]).abs() > 1e-4);
}

#[test]
fn fk_reports_slack_and_refuses_what_it_cannot_solve() {
    let model = Model::new(Params {
        gravity: Vec3::zeros(),
        ..Params::prototype()
    })
    .unwrap();
    // all actuators let out: every tendon slack, no unique equilibrium
    let err = static_forward_kinematics(&model, &[-1e-3; 4], &Vec3::zeros(), &FkOptions::default())
        .unwrap_err();
    assert!(
        matches!(
            err,
            StaticsError::Unstable { .. } | StaticsError::NotConverged { .. }
        ),
        "{err}"
    );
    // NaN input is named
    let err = static_forward_kinematics(
        &model,
        &[0.0, f64::NAN, 0.0, 0.0],
        &Vec3::zeros(),
        &FkOptions::default(),
    )
    .unwrap_err();
    assert!(
        matches!(&err, StaticsError::NotFinite { name, value } if name == "h2" && value.is_nan()),
        "{err}"
    );
    // a slack tendon is reported: pull 1 and 3 and let 2 and 4 out a little: tilt about one axis
    let h = open_loop_command(&model, [0.3, 0.0, 0.0], 0.0).unwrap();
    let h2: Vec<f64> = h.iter().map(|v| v + 2e-5).collect();
    let eq = static_forward_kinematics(
        &model,
        &h2,
        &Vec3::new(0.0, 0.02, 0.0),
        &FkOptions::default(),
    )
    .unwrap();
    assert!(
        eq.slack.iter().any(|s| *s),
        "a large load slackens a tendon: {:?}",
        eq.tensions
    );
    for (t, s) in eq.tensions.iter().zip(&eq.slack) {
        if *s {
            assert_eq!(*t, 0.0);
        }
    }
}

#[test]
fn force_closure_needs_rank_three_and_positive_tensions() {
    let layout = Layout::prototype();
    assert!(force_closure(&layout, &nalgebra::Rotation3::identity()));
    assert!(closure_margin(&layout, &nalgebra::Rotation3::identity()) > 0.25);
    // four coplanar directions: rank 2
    let w = vec![Vec3::x(), Vec3::y(), -Vec3::x(), -Vec3::y()];
    assert!(!force_closure_general(&w));
    // all in one half-space
    let w = vec![Vec3::x(), Vec3::y(), Vec3::z(), Vec3::new(1.0, 1.0, 1.0)];
    assert!(!force_closure_general(&w));
    // a tetrahedron around the origin
    let w = vec![
        Vec3::new(1.0, 1.0, 1.0),
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::new(-1.0, -1.0, 1.0),
    ];
    assert!(force_closure_general(&w));
    assert!(tendon_joint::statics::force_closure4(&[
        w[0], w[1], w[2], w[3]
    ]));
}

#[test]
fn default_layout_covers_the_required_workspace() {
    let layout = Layout::prototype();
    for (axis, limit) in [(0usize, 30.0f64), (1, 30.0), (2, 20.0)] {
        for k in -100..=100 {
            let mut th = [0.0; 3];
            th[axis] = (limit * k as f64 / 100.0).to_radians();
            let rot = rotation_from_angles(th);
            assert!(
                force_closure(&layout, &rot),
                "no force closure at theta{} = {:.2} deg",
                axis + 1,
                th[axis].to_degrees()
            );
            assert!(closure_margin(&layout, &rot) > 0.1);
        }
    }
}

/// Tendons let out so far that they are slack at home (the first command of `excite` on a
/// rig whose actuator offsets are 0.3-0.5 mm off, as the calibration's hidden truths have them):
/// Levenberg-Marquardt on the residual stalled here at |f| ~ 1e-5 N.m, a stationary point of
/// |f|^2 that is no equilibrium (the ball must turn on to take the slack up). The solver settles
/// down the potential energy from there; the pose it returns is checked independently, by the
/// torque balance and by the dynamics, which leave it at rest.
#[test]
fn fk_settles_where_tendons_start_slack() {
    let model = Model::prototype();
    let home = nalgebra::UnitQuaternion::identity();
    // the last: every tendon let out 4 mm, so that the link (its weight above the ball) falls
    // over until two tendons hold it
    let pretensioned: [f64; 4] = open_loop_command(&model, [0.0; 3], 3.0)
        .unwrap()
        .try_into()
        .unwrap();
    for (out, seed_like) in [
        ([4.5e-4, 0.0, 2.5e-4, 0.0], "1 and 3"),
        ([0.0, 3e-4, 0.0, 5e-4], "2 and 4"),
        (pretensioned.map(|h| h + 4e-3), "all"),
    ] {
        let mut h = pretensioned.to_vec();
        for (v, o) in h.iter_mut().zip(out) {
            *v -= o;
        }
        let inputs = tendon_joint::Inputs {
            h: h.clone(),
            tau_ext: Vec3::zeros(),
        };
        let at_home = model.stretches(&home, &inputs);
        assert!(
            at_home.iter().filter(|s| **s <= 0.0).count() >= 2,
            "{at_home:?}"
        );
        let eq = static_forward_kinematics(&model, &h, &Vec3::zeros(), &FkOptions::default())
            .unwrap_or_else(|e| panic!("tendons {seed_like} let out: {e}"));
        let rot = eq.q.to_rotation_matrix();
        let p = model.params();
        let t = tendon_joint::mechanics::tensions(model.layout(), &rot, p.ea, p.l_route, &h);
        let tau_t = tendon_joint::mechanics::torque_from_tensions(model.layout(), &rot, &t);
        let tau_g = (rot * p.com).cross(&(p.gravity * p.link_mass));
        assert!(
            (tau_t + tau_g).norm() < 1e-11,
            "{:e}",
            (tau_t + tau_g).norm()
        );
        let mut state = model.initial_state(eq.theta, Vec3::zeros());
        let mut moved: f64 = 0.0;
        for _ in 0..500 {
            model.step(&mut state, 1e-3, &inputs).unwrap();
            moved = moved.max(state.q.angle_to(&eq.q));
        }
        assert!(
            moved < 1e-6,
            "tendons {seed_like}: the dynamics moved {moved:e} rad from it"
        );
    }
}
