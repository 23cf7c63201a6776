//! Kinematics and mechanics checked against finite differences and virtual work (eqs. 1-6).

mod common;

use nalgebra::Rotation3;
use proptest::prelude::*;
use tendon_joint::geometry::kinematics::{
    actuator_positions, arc_lengths, moment_arms, rest_lengths, tendon_jacobian,
};
use tendon_joint::geometry::rotation::rotation_from_angles;
use tendon_joint::mechanics::{stiffness, stretch, tension, torque_from_tensions};
use tendon_joint::{Layout, Params, Vec3};

fn angles() -> impl Strategy<Value = [f64; 3]> {
    [-0.6f64..0.6, -0.6f64..0.6, -0.5f64..0.5]
}

fn unit3() -> impl Strategy<Value = [f64; 3]> {
    [-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0]
        .prop_filter("non-zero", |v| v.iter().map(|x| x * x).sum::<f64>() > 1e-2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// dh/dt = A^T omega: finite differences of h = L0 - L(R) along R(eps) = exp(eps [omega]x) R.
    #[test]
    fn moment_arms_match_finite_differences(theta in angles(), w in unit3()) {
        for layout in [Layout::prototype(), common::six_tendons()] {
            let rot = rotation_from_angles(theta);
            let omega = Vec3::new(w[0], w[1], w[2]);
            let eps = 1e-6;
            let rp = Rotation3::from_scaled_axis(omega * eps) * rot;
            let rm = Rotation3::from_scaled_axis(-omega * eps) * rot;
            let hp = actuator_positions(&layout, &rp);
            let hm = actuator_positions(&layout, &rm);
            let a = moment_arms(&layout, &rot);
            let pred = a.transpose() * omega;
            for n in 0..layout.len() {
                let fd = (hp[n] - hm[n]) / (2.0 * eps);
                prop_assert!((fd - pred[n]).abs() < 1e-8 * layout.radius() * 10.0, "tendon {}: fd {} vs A^T w {}", n + 1, fd, pred[n]);
            }
        }
    }

    /// P = dh/dtheta (eq. 4) against central differences in each angle.
    #[test]
    fn tendon_jacobian_matches_finite_differences(theta in angles()) {
        let layout = Layout::prototype();
        let p = tendon_jacobian(&layout, theta);
        let eps = 1e-6;
        for i in 0..3 {
            let mut tp = theta;
            let mut tm = theta;
            tp[i] += eps;
            tm[i] -= eps;
            let hp = actuator_positions(&layout, &rotation_from_angles(tp));
            let hm = actuator_positions(&layout, &rotation_from_angles(tm));
            for n in 0..layout.len() {
                let fd = (hp[n] - hm[n]) / (2.0 * eps);
                prop_assert!((fd - p[(i, n)]).abs() < 1e-9, "P[{i},{n}] = {} vs fd {}", p[(i, n)], fd);
            }
        }
    }

    /// Virtual work: the tendon torque A t equals minus the rotational gradient of the elastic
    /// energy sum 0.5 k_n max(0, s_n)^2 at fixed actuator positions (normalised eq. 3).
    #[test]
    fn torque_is_the_gradient_of_elastic_energy(theta in angles(), pull in prop::array::uniform4(0.0f64..2e-4)) {
        let params = Params::prototype();
        let layout = &params.layout;
        let rot = rotation_from_angles(theta);
        let l0 = rest_lengths(layout);
        let mut h = actuator_positions(layout, &rot);
        for n in 0..4 { h[n] += pull[n]; }
        let energy = |r: &Rotation3<f64>| -> f64 {
            let l = arc_lengths(layout, r);
            (0..4).map(|n| {
                let k = stiffness(params.ea, params.l_route, l0[n], h[n]);
                let s = stretch(h[n], l0[n], l[n]).max(0.0);
                0.5 * k * s * s
            }).sum()
        };
        let l = arc_lengths(layout, &rot);
        let t: Vec<f64> = (0..4).map(|n| tension(stiffness(params.ea, params.l_route, l0[n], h[n]), stretch(h[n], l0[n], l[n]))).collect();
        let tau = torque_from_tensions(layout, &rot, &t);
        let eps = 1e-7;
        for axis in 0..3 {
            let mut d = Vec3::zeros();
            d[axis] = eps;
            let grad = (energy(&(Rotation3::from_scaled_axis(d) * rot)) - energy(&(Rotation3::from_scaled_axis(-d) * rot))) / (2.0 * eps);
            // power: tau . omega = -dV/dt
            prop_assert!((tau[axis] + grad).abs() < 1e-6 * (1.0 + tau.norm()), "axis {axis}: tau {} vs -dV {}", tau[axis], -grad);
        }
    }

    /// Turning the whole layout by Q turns every result: L'(Q R Q^T) = L(R), A' = Q A.
    #[test]
    fn kinematics_invariant_under_layout_rotation(theta in angles(), qv in unit3()) {
        let layout = Layout::prototype();
        let q = common::rotvec([qv[0] * 0.8, qv[1] * 0.8, qv[2] * 0.8]);
        let turned = layout.rotated(&q).unwrap();
        let rot = rotation_from_angles(theta);
        let rot_t = q * rot * q.inverse();
        let l = arc_lengths(&layout, &rot);
        let lt = arc_lengths(&turned, &rot_t);
        for n in 0..4 { prop_assert!((l[n] - lt[n]).abs() < 1e-15); }
        let a = moment_arms(&layout, &rot);
        let at = moment_arms(&turned, &rot_t);
        prop_assert!((q.matrix() * a - at).norm() < 1e-14);
        prop_assert_eq!(
            tendon_joint::statics::force_closure(&layout, &rot),
            tendon_joint::statics::force_closure(&turned, &rot_t)
        );
    }
}

#[test]
fn arc_length_and_home_values() {
    let layout = Layout::prototype();
    let home = Rotation3::identity();
    let h = actuator_positions(&layout, &home);
    assert!(h.iter().all(|v| *v == 0.0), "h = 0 at home (eq. 2)");
    // L = r acos(O.I/r^2) by the contract's formula
    let r = layout.radius();
    for n in 0..4 {
        let c = layout.origins()[n].dot(&layout.insertions()[n]) / (r * r);
        let expect = r * c.clamp(-1.0, 1.0).acos();
        assert!((arc_lengths(&layout, &home)[n] - expect).abs() < 1e-15);
    }
}

#[test]
fn slack_tendons_carry_zero_tension() {
    let p = Params::prototype();
    let layout = &p.layout;
    let rot = rotation_from_angles([0.2, -0.1, 0.05]);
    let mut h = actuator_positions(layout, &rot);
    h[0] -= 1e-4; // let tendon 1 out: slack
    h[1] += 1e-4; // pull tendon 2: taut
    let t = tendon_joint::mechanics::tensions(layout, &rot, p.ea, p.l_route, &h);
    assert_eq!(t[0], 0.0);
    assert!(t[1] > 0.0);
    // exactly at h = h_kin, zero stretch, zero tension
    assert!(t[2].abs() < 1e-9, "t3 = {}", t[2]);
    assert_eq!(tension(1000.0, -1e-3), 0.0, "never pushes");
}
