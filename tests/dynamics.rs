//! Dynamics against independent evidence: frame invariance of the whole model, and the dynamic
//! equilibrium against static forward kinematics.

use nalgebra::{Rotation3, UnitQuaternion};
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::scenario::open_loop_command;
use tendon_joint::{Inputs, Model, Params, Vec3};

/// Turning the whole joint (layout, inertia, centre of mass, gravity) by Q turns its motion:
/// q'(t) = Q q(t) Q^-1, omega' = Q omega, with the same tensions. Damping is isotropic, so B' = B.
#[test]
fn motion_is_invariant_when_the_whole_joint_is_turned() {
    let p = Params {
        tolerance: tendon_joint::Tolerance {
            rtol: 1e-10,
            atol: 1e-12,
            ..Default::default()
        },
        ..Params::prototype()
    };
    let q = Rotation3::from_scaled_axis(Vec3::new(0.3, -0.7, 0.4));
    let turned = Params {
        layout: p.layout.rotated(&q).unwrap(),
        inertia: q.matrix() * p.inertia * q.matrix().transpose(),
        com: q * p.com,
        gravity: q * p.gravity,
        ..p.clone()
    };
    let a = Model::new(p).unwrap();
    let b = Model::new(turned).unwrap();
    let qq = UnitQuaternion::from_rotation_matrix(&q);
    let mut sa = a.initial_state([0.15, -0.1, 0.05], Vec3::new(0.5, -0.3, 1.0));
    let mut sb = sa;
    sb.q = qq * sa.q * qq.inverse();
    sb.omega = q * sa.omega;
    let inputs = Inputs {
        h: open_loop_command(&a, [0.1, 0.05, -0.05], 3.0).unwrap(),
        tau_ext: Vec3::new(0.002, 0.0, -0.001),
    };
    let inputs_b = Inputs {
        tau_ext: q * inputs.tau_ext,
        ..inputs.clone()
    };
    for _ in 0..200 {
        a.step(&mut sa, 1e-3, &inputs).unwrap();
        b.step(&mut sb, 1e-3, &inputs_b).unwrap();
    }
    let expect = qq * sa.q * qq.inverse();
    assert!(
        expect.angle_to(&sb.q) < 1e-8,
        "orientation differs by {}",
        expect.angle_to(&sb.q)
    );
    assert!((q * sa.omega - sb.omega).norm() < 1e-6 * (1.0 + sa.omega.norm()));
    let ta = a.outputs(&sa, &inputs).tensions;
    let tb = b.outputs(&sb, &inputs_b).tensions;
    for (x, y) in ta.iter().zip(&tb) {
        assert!((x - y).abs() < 1e-6 * (1.0 + x.abs()), "{x} vs {y}");
    }
}

/// Held actuator positions and a constant torque: the damped motion comes to rest at the pose that
/// static forward kinematics finds (two independent solvers of the same physics).
#[test]
fn dynamics_comes_to_rest_at_the_static_equilibrium() {
    let model = Model::prototype();
    let h = open_loop_command(&model, [0.25, -0.15, 0.1], 2.0).unwrap();
    let tau = Vec3::new(0.0, 0.004, 0.002);
    let eq = static_forward_kinematics(&model, &h, &tau, &FkOptions::default()).unwrap();
    let mut s = model.initial_state([0.0; 3], Vec3::zeros());
    let inputs = Inputs { h, tau_ext: tau };
    for _ in 0..40 {
        model.step(&mut s, 0.05, &inputs).unwrap();
    }
    assert!(s.omega.norm() < 1e-6, "still moving: {}", s.omega.norm());
    assert!(
        s.q.angle_to(&eq.q) < 1e-6,
        "rest pose differs from FK by {} rad",
        s.q.angle_to(&eq.q)
    );
}

#[test]
fn the_hard_case_against_an_independent_solution() {
    // the hard case against DOPRI5 at rtol 1e-12, itself checked against fixed-step RK4 (2 us
    // steps) over the first 0.2 s: the exponential method and RODAS4 hold 1e-6 rad at rtol 1e-5,
    // atol 1e-7, and so do DOPRI5 and the default tolerance (rtol 1e-5, atol 1e-6; Auto: the
    // exponential method for held calls that start with every tendon taut, DOPRI5 for the
    // others), now that a DOPRI5 step ends where a tendon goes slack or taut (measured: 3.4e-7
    // rad, where steps across the kink gave 1.17e-6, and the former default, rtol 1e-4 with
    // DOPRI5, 4.6e-6; `STUDY_CASES=hard cargo run --release --example integrator_study`)
    use tendon_joint::scenario::HardCase;
    use tendon_joint::Method;
    let model = Model::new(HardCase::params()).unwrap();
    let with = |method, rtol, atol| {
        Model::new(HardCase::params().with_tolerance(method, rtol, atol)).unwrap()
    };
    let tight = with(Method::Dopri5, 1e-12, 1e-14);
    let cmds = HardCase::commands(&model, 2.0).unwrap();
    let reference = HardCase::replay(&tight, &cmds).unwrap();
    // the tendons do go slack and taut again
    let mut slack = [false; 4];
    let mut changes = 0;
    for (q, h) in reference.iter().zip(&cmds) {
        let inputs = Inputs {
            h: h.clone(),
            tau_ext: Vec3::zeros(),
        };
        for (n, s) in model.stretches(q, &inputs).iter().enumerate() {
            changes += usize::from((*s <= 0.0) != slack[n]);
            slack[n] = *s <= 0.0;
        }
    }
    assert!(changes >= 20, "{changes} slack/taut transitions");
    // the reference against RK4
    let n_rk4 = 200;
    let mut state = model.initial_state(HardCase::theta(0.0), Vec3::zeros());
    let mut worst_ref: f64 = 0.0;
    for (k, h) in cmds.iter().take(n_rk4).enumerate() {
        let inputs = Inputs {
            h: h.clone(),
            tau_ext: Vec3::zeros(),
        };
        // 500 explicit RK4 steps of 2 us through the public derivatives (model exchange)
        let hh = HardCase::DT / 500.0;
        let mut y = [
            state.q.w,
            state.q.i,
            state.q.j,
            state.q.k,
            state.omega.x,
            state.omega.y,
            state.omega.z,
        ];
        let f = |y: &[f64; 7]| model.derivatives(y, &inputs).unwrap();
        for _ in 0..500 {
            let add = |a: &[f64; 7], b: &[f64; 7], c: f64| std::array::from_fn(|i| a[i] + c * b[i]);
            let k1 = f(&y);
            let k2 = f(&add(&y, &k1, hh / 2.0));
            let k3 = f(&add(&y, &k2, hh / 2.0));
            let k4 = f(&add(&y, &k3, hh));
            y = std::array::from_fn(|i| {
                y[i] + hh / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        state.q = UnitQuaternion::new_normalize(nalgebra::Quaternion::new(y[0], y[1], y[2], y[3]));
        state.omega = Vec3::new(y[4], y[5], y[6]);
        worst_ref = worst_ref.max(state.q.angle_to(&reference[k]));
    }
    assert!(worst_ref < 1e-9, "DOPRI5 1e-12 vs RK4: {worst_ref:e} rad");
    let worst = |m: &Model| {
        HardCase::replay(m, &cmds)
            .unwrap()
            .iter()
            .zip(&reference)
            .map(|(a, b)| a.angle_to(b))
            .fold(0.0, f64::max)
    };
    for method in [Method::Exponential, Method::Rodas4, Method::Dopri5] {
        let e = worst(&with(method, 1e-5, 1e-7));
        assert!(e <= 1e-6, "{method:?}, rtol 1e-5: {e:e} rad");
    }
    let e = worst(&model);
    assert!(e <= 1e-6, "the default tolerance: {e:e} rad");
}
