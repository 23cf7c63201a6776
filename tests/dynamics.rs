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
