//! Load the FMU through the `fmi` crate's importer (FMI 2.0 and FMI 3.0) and simulate; compare with
//! the library called directly on the same inputs.
//!
//! The FMU archive is assembled in memory from the cdylib that cargo built for this test run
//! (`target/<profile>/deps/libTendonJoint.so`) and the generated modelDescription.xml, so the test always
//! exercises the current code (the packaged `dist/` FMUs are tested by tests/python).

use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _, ModelExchange as _};
use fmi::traits::FmiImport;
use modeldescription::{table, vr};
use std::io::Cursor;
use tendon_joint::scenario::{commands, Scenario};
use tendon_joint::{Inputs, Model, Vec3};

const DT: f64 = 1e-3;
const STEPS: usize = 600;
const THETA1_0: f64 = 0.1;

mod support;
use support::fmu_bytes;

/// The library's open-loop command for the paper's sine: the FMU's inputs.
fn sine_commands() -> Vec<Vec<f64>> {
    let mut sc = Scenario::paper_sine();
    sc.duration = STEPS as f64 * DT;
    commands(&Model::prototype(), &sc).expect("commands")
}

/// theta after each step, the library called directly.
fn library_run(cmds: &[Vec<f64>]) -> Vec<[f64; 3]> {
    let model = Model::prototype();
    let mut s = model.initial_state([THETA1_0, 0.0, 0.0], Vec3::zeros());
    let mut inputs = Inputs::zeros(4);
    let mut out = Vec::new();
    for h in cmds {
        inputs.h.clone_from(h);
        model.step(&mut s, DT, &inputs).expect("library step");
        out.push(model.outputs(&s, &inputs).theta);
    }
    out
}

fn h_vrs() -> [u32; 4] {
    [vr::H, vr::H + 1, vr::H + 2, vr::H + 3]
}

fn theta_vrs() -> [u32; 3] {
    [vr::THETA, vr::THETA + 1, vr::THETA + 2]
}

fn assert_close(fmu: &[[f64; 3]], lib: &[[f64; 3]], tol: f64) {
    assert_eq!(fmu.len(), lib.len());
    let mut worst: f64 = 0.0;
    for (a, b) in fmu.iter().zip(lib) {
        for k in 0..3 {
            worst = worst.max((a[k] - b[k]).abs());
        }
    }
    assert!(
        worst <= tol,
        "FMU and library differ by {worst:e} rad (> {tol:e})"
    );
    let moved = lib.iter().map(|t| t[0].abs()).fold(0.0, f64::max);
    assert!(
        moved > 0.05,
        "the run should move the joint (max |theta1| = {moved})"
    );
}

#[test]
fn fmi2_co_simulation_through_the_fmi_importer_matches_the_library() {
    let import: fmi::fmi2::import::Fmi2Import =
        fmi::import::new(Cursor::new(fmu_bytes(2))).expect("fmi crate imports the FMI 2.0 FMU");
    assert_eq!(import.model_description().guid, table().token());
    let mut inst = import
        .instantiate_cs("cs2", false, false)
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[vr::THETA0], &[THETA1_0]).unwrap();
    inst.exit_initialization_mode().unwrap();
    let cmds = sine_commands();
    let mut got = Vec::new();
    let mut t = 0.0;
    for h in &cmds {
        inst.set_real(&h_vrs(), h).unwrap();
        inst.do_step(t, DT, true).unwrap();
        t += DT;
        let mut th = [0.0; 3];
        inst.get_real(&theta_vrs(), &mut th).unwrap();
        got.push(th);
    }
    // same integrator, same inputs, same steps: equal to round-off
    assert_close(&got, &library_run(&cmds), 1e-12);
    // a NaN input is refused through the importer too
    assert!(inst.set_real(&[vr::H], &[f64::NAN]).is_err());
}

#[test]
fn fmi3_co_simulation_through_the_fmi_importer_matches_the_library() {
    let import: fmi::fmi3::import::Fmi3Import =
        fmi::import::new(Cursor::new(fmu_bytes(3))).expect("fmi crate imports the FMI 3.0 FMU");
    assert_eq!(
        import.model_description().instantiation_token,
        table().token()
    );
    let mut inst = import
        .instantiate_cs("cs3", false, false, false, false, &[])
        .expect("instantiate");
    inst.enter_initialization_mode(None, 0.0, None).unwrap();
    inst.set_float64(&[vr::THETA0], &[THETA1_0]).unwrap();
    inst.exit_initialization_mode().unwrap();
    let cmds = sine_commands();
    let mut got = Vec::new();
    let mut t = 0.0;
    for h in &cmds {
        inst.set_float64(&h_vrs(), h).unwrap();
        let (mut ev, mut term, mut early, mut last) = (false, false, false, 0.0);
        inst.do_step(t, DT, true, &mut ev, &mut term, &mut early, &mut last)
            .unwrap();
        assert!(!ev && !term && !early);
        t += DT;
        assert_eq!(last, t);
        let mut th = [0.0; 3];
        inst.get_float64(&theta_vrs(), &mut th).unwrap();
        got.push(th);
    }
    assert_close(&got, &library_run(&cmds), 1e-12);
}

#[test]
fn fmi3_model_exchange_through_the_fmi_importer_gives_the_library_derivatives() {
    let import: fmi::fmi3::import::Fmi3Import =
        fmi::import::new(Cursor::new(fmu_bytes(3))).expect("import");
    let mut inst = import
        .instantiate_me("me3", false, false)
        .expect("instantiate");
    inst.enter_initialization_mode(None, 0.0, None).unwrap();
    inst.exit_initialization_mode().unwrap();
    let mut flags = fmi::EventFlags::default();
    inst.update_discrete_states(&mut flags).unwrap();
    inst.enter_continuous_time_mode().unwrap();
    assert_eq!(inst.get_number_of_continuous_states().unwrap(), 7);
    assert_eq!(inst.get_number_of_event_indicators().unwrap(), 4);

    let model = Model::prototype();
    let cmds = sine_commands();
    let mut inputs = Inputs::zeros(4);
    // Explicit Euler through both, side by side: derivatives must agree at every state visited.
    let mut y = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let dt = 1e-5;
    for (k, h) in cmds.iter().take(200).enumerate() {
        inst.set_float64(&h_vrs(), h).unwrap();
        inputs.h.clone_from(h);
        inst.set_time(k as f64 * dt).unwrap();
        inst.set_continuous_states(&y).unwrap();
        let mut dx = [0.0; 7];
        inst.get_continuous_state_derivatives(&mut dx).unwrap();
        let lib = model.derivatives(&y, &inputs).unwrap();
        for j in 0..7 {
            assert!(
                (dx[j] - lib[j]).abs() <= 1e-12 * (1.0 + lib[j].abs()),
                "state {j} step {k}"
            );
        }
        let mut z = [0.0; 4];
        inst.get_event_indicators(&mut z).unwrap();
        let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            y[0], y[1], y[2], y[3],
        ));
        let s = model.stretches(&q, &inputs);
        assert_eq!(z.to_vec(), s);
        for j in 0..7 {
            y[j] += dt * dx[j];
        }
    }
    assert!(
        y[4..].iter().any(|w| w.abs() > 0.0),
        "the derivatives should move the state"
    );
}

#[test]
fn fmi2_at_its_default_tolerance_holds_1e6_rad_on_the_hard_case() {
    // issue 15's hard case as a new user would set it up through an importer: the heavier link
    // (10 g at 2 cm, gravity across it), a full inertia tensor, the gyroscopic term, and tendons
    // that go slack and taut again under a wandering command held over 1 ms; the FMU at its
    // default tolerance against the library's DOPRI5 at rtol 1e-12 (itself checked against
    // fixed-step RK4 in tests/dynamics.rs). Measured 1.17e-6 rad before DOPRI5's steps ended at
    // the slack/taut crossings (src/integrate/adaptive.rs), as the library's default gives 3.4e-7
    use modeldescription::J_ENTRIES;
    use tendon_joint::scenario::HardCase;
    use tendon_joint::Method;
    let p = HardCase::params();
    let tight = Model::new(p.clone().with_tolerance(Method::Dopri5, 1e-12, 1e-14)).unwrap();
    let cmds = HardCase::commands(&tight, 2.0).unwrap();
    let reference = HardCase::replay(&tight, &cmds).unwrap();
    let import: fmi::fmi2::import::Fmi2Import =
        fmi::import::new(Cursor::new(fmu_bytes(2))).expect("fmi crate imports the FMI 2.0 FMU");
    let mut inst = import
        .instantiate_cs("hard", false, false)
        .expect("instantiate");
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let mut set = |vr: u32, v: f64| inst.set_real(&[vr], &[v]).unwrap();
    set(vr::M_LINK, p.link_mass);
    for a in 0..3 {
        set(vr::COM + a as u32, p.com[a]);
        set(vr::GRAVITY + a as u32, p.gravity[a]);
        set(vr::THETA0 + a as u32, HardCase::theta(0.0)[a]);
    }
    for (e, (i, j, _)) in J_ENTRIES.into_iter().enumerate() {
        set(vr::J + e as u32, p.inertia[(i, j)]);
    }
    assert!(
        p.gyroscopic,
        "the hard case keeps the gyroscopic term (the FMU's default)"
    );
    inst.exit_initialization_mode().unwrap();
    let mut worst: f64 = 0.0;
    let mut t = 0.0;
    for (h, r) in cmds.iter().zip(&reference) {
        inst.set_real(&h_vrs(), h).unwrap();
        inst.do_step(t, HardCase::DT, true).unwrap();
        t += HardCase::DT;
        let mut q = [0.0; 4];
        inst.get_real(&[vr::Q, vr::Q + 1, vr::Q + 2, vr::Q + 3], &mut q)
            .unwrap();
        let q = nalgebra::UnitQuaternion::new_normalize(nalgebra::Quaternion::new(
            q[0], q[1], q[2], q[3],
        ));
        worst = worst.max(q.angle_to(r));
    }
    assert!(
        worst <= 1e-6,
        "the FMU at its default tolerance is {worst:e} rad from the reference"
    );
}
