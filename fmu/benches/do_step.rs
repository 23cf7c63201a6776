//! The cost of a 1 ms doStep through the `fmi` importer (FMI 2.0 and 3.0) against the library's own
//! `Model::step` on the same inputs (the paper's sine with pretension, 10 s). The FMU may cost no
//! more than 1.2x the library: an importer's overhead must stay small against the physics. Both
//! FMUs are imported as generated, unmodified.
//!
//! `cargo bench -p tendon_joint_fmu --bench do_step` (release profile). Prints one line per case
//! and the ratios; exits non-zero when a ratio exceeds 1.2.

use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _};
use modeldescription::vr;
use std::io::Cursor;
use std::time::{Duration, Instant};
use tendon_joint::scenario::{commands, Scenario};
use tendon_joint::{Inputs, Model, Vec3};

const DT: f64 = 1e-3;

#[path = "../tests/support/mod.rs"]
mod support;
use support::fmu_bytes;

fn h_vrs() -> [u32; 4] {
    [vr::H, vr::H + 1, vr::H + 2, vr::H + 3]
}

/// Time of the step calls only (inputs are set outside the timed region in every case).
fn library(cmds: &[Vec<f64>]) -> Duration {
    let model = Model::prototype();
    let mut s = model.initial_state([0.0; 3], Vec3::zeros());
    let mut inputs = Inputs::zeros(4);
    let mut total = Duration::ZERO;
    for h in cmds {
        inputs.h.clone_from(h);
        let t0 = Instant::now();
        model.step(&mut s, DT, &inputs).unwrap();
        total += t0.elapsed();
    }
    std::hint::black_box(s);
    total
}

fn fmi2(cmds: &[Vec<f64>]) -> Duration {
    let import: fmi::fmi2::import::Fmi2Import =
        fmi::import::new(Cursor::new(fmu_bytes(2))).unwrap();
    let mut inst = import.instantiate_cs("bench2", false, false).unwrap();
    inst.setup_experiment(None, 0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode().unwrap();
    let mut t = 0.0;
    let mut total = Duration::ZERO;
    for h in cmds {
        inst.set_real(&h_vrs(), h).unwrap();
        let t0 = Instant::now();
        inst.do_step(t, DT, true).unwrap();
        total += t0.elapsed();
        t += DT;
    }
    total
}

fn fmi3(cmds: &[Vec<f64>]) -> Duration {
    let import: fmi::fmi3::import::Fmi3Import =
        fmi::import::new(Cursor::new(fmu_bytes(3))).unwrap();
    let mut inst = import
        .instantiate_cs("bench3", false, false, false, false, &[])
        .unwrap();
    inst.enter_initialization_mode(None, 0.0, None).unwrap();
    inst.exit_initialization_mode().unwrap();
    let mut t = 0.0;
    let mut total = Duration::ZERO;
    for h in cmds {
        inst.set_float64(&h_vrs(), h).unwrap();
        let (mut a, mut b, mut c, mut d) = (false, false, false, 0.0);
        let t0 = Instant::now();
        inst.do_step(t, DT, true, &mut a, &mut b, &mut c, &mut d)
            .unwrap();
        total += t0.elapsed();
        t += DT;
    }
    total
}

fn main() {
    // `cargo test --benches` runs this with --bench absent: keep it quick then
    let quick = !std::env::args().any(|a| a == "--bench");
    let mut sc = Scenario::paper_sine();
    if quick {
        sc.duration = 0.05;
    }
    let cmds = commands(&Model::prototype(), &sc).unwrap();
    let n = cmds.len() as f64;
    let best = |f: &dyn Fn(&[Vec<f64>]) -> Duration| (0..3).map(|_| f(&cmds)).min().unwrap();
    let lib = best(&library);
    let f2 = best(&fmi2);
    let f3 = best(&fmi3);
    let us = |d: Duration| d.as_secs_f64() * 1e6 / n;
    println!("library Model::step, 1 ms:   {:8.3} us/step", us(lib));
    println!(
        "FMI 2.0 fmi2DoStep via fmi:  {:8.3} us/step  ({:.3}x)",
        us(f2),
        us(f2) / us(lib)
    );
    println!(
        "FMI 3.0 fmi3DoStep via fmi:  {:8.3} us/step  ({:.3}x)",
        us(f3),
        us(f3) / us(lib)
    );
    if !quick && (us(f2) / us(lib) > 1.2 || us(f3) / us(lib) > 1.2) {
        eprintln!("doStep through the importer costs more than 1.2x the library's step");
        std::process::exit(1);
    }
}
