//! Closed-loop co-simulation of the controller and sensor FMUs with the plant FMU, through the
//! `fmi` crate's importer (FMI 2.0 and FMI 3.0), against the library's own closed loops.
//!
//! Every FMU (`TendonJoint`, `TendonJointController`, `TendonJointServo`, `OpticalTracker`) is
//! imported as an importing tool would: its archive is assembled in memory from the cdylib of this
//! test run and its generated modelDescription.xml (`support::fmu_bytes_of`), unpacked and parsed
//! by `fmi::import::new`, and instantiated for co-simulation. Variables are wired by value
//! references looked up by NAME in the parsed modelDescription, never by hard-coded numbers.
//!
//! # The master
//!
//! A fixed communication step `DT`; at each communication point `t = k DT` the master
//!
//! 1. sets the inputs of the delayed wires to the values their sources had at the previous
//!    communication point (nothing at t = 0: the inputs keep their start values); then walks the
//!    other wires in data-flow order: each reads its source (the reference `theta_ref(t)` or an
//!    FMU's outputs at `t`) and sets the destination FMU's inputs;
//! 2. records the probed outputs (the sample at `t`), and reads the sources of delayed wires;
//! 3. steps every FMU from `t` to `t + DT` with its inputs held (`doStep`, in any order: no FMU
//!    reads another during a step).
//!
//! The plant's orientation does not depend on its inputs at the same instant (no direct
//! feedthrough from `h` to `theta`/`q`), so the wires in data-flow order leave no algebraic loop.
//! This is the order of the library's loops (`tendon_joint::scenario::run`,
//! `tendon_joint::control::run_visual_servo`) and of the fmpy master, tests/python/cosim.py:
//!
//! * open loop, `TendonJointController -> TendonJoint`:
//!   `theta_ref(t) -> controller.theta_ref1..3`; `controller.h1..4 -> plant.h1..4`.
//! * visual servo, `TendonJoint -> OpticalTracker -> TendonJointServo -> TendonJoint`:
//!   `plant.q_w..q_z -> tracker.q_w..q_z`; `tracker.theta_meas1..3 -> servo.theta_meas1..3`;
//!   `theta_ref(t) -> servo.theta_ref1..3`; `servo.h1..4 -> plant.h1..4`.
//! * load compensation (eq. 11, `Kg > 0`): the open loop plus the delayed wire
//!   `plant.t1..4 -> controller.t_obs1..4` (the plant's tensions depend on its `h` at the same
//!   instant, so an undelayed wire would be an algebraic loop; tests/python/cosim.py delays it
//!   the same way). The library has no function for this loop; [`load_compensation_library`]
//!   composes it from `LoadCompensation` and `Model::step` in the same order.
//!
//! The master loop is written once ([`Master`]) over a small [`Slave`] trait that the FMI 2.0 and
//! FMI 3.0 importer instances implement.

use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::{CoSimulation as _, Common as _, Fmi3Model as _, GetSet as _};
use fmi::traits::FmiImport;
use modeldescription::{table_of, ModelKind};
use std::io::Cursor;
use tendon_joint::control::{
    run_visual_servo, Distribution, LoadCompensation, OpenLoop, OpticalTracker, ServoGains,
    TrackerSpec, VisualServo,
};
use tendon_joint::scenario::{run, Scenario};
use tendon_joint::{Inputs, Model, Vec3};

mod support;
use support::fmu_bytes_of;

/// Communication step (s): the library's scenarios' step.
const DT: f64 = 1e-3;
/// 0.4 s of the paper's sine: theta1 reaches about 0.3 rad, the servo is updated 8 times (20 Hz).
const STEPS: usize = 400;

const THETA_REF: [&str; 3] = ["theta_ref1", "theta_ref2", "theta_ref3"];
const THETA: [&str; 3] = ["theta1", "theta2", "theta3"];
const THETA_MEAS: [&str; 3] = ["theta_meas1", "theta_meas2", "theta_meas3"];
const H: [&str; 4] = ["h1", "h2", "h3", "h4"];
const Q: [&str; 4] = ["q_w", "q_x", "q_y", "q_z"];
const TENSION: [&str; 4] = ["t1", "t2", "t3", "t4"];
const T_OBS: [&str; 4] = ["t_obs1", "t_obs2", "t_obs3", "t_obs4"];

/// What the master needs of one co-simulation FMU, the same for FMI 2.0 and FMI 3.0.
trait Slave {
    /// The value reference and causality (`Input`, `Output`, `Parameter`, ...) of variable
    /// `name`, from the FMU's parsed modelDescription.xml.
    fn variable(&self, name: &str) -> (u32, String);
    fn set(&mut self, vrs: &[u32], values: &[f64]);
    fn get(&mut self, vrs: &[u32]) -> Vec<f64>;
    fn do_step(&mut self, t: f64, dt: f64);
    fn exit_init(&mut self);
}

/// An FMI 2.0 co-simulation instance and the import it came from (the import owns the unpacked
/// archive; fields drop in order, the instance first).
struct Fmi2Slave {
    inst: fmi::fmi2::instance::InstanceCS,
    import: fmi::fmi2::import::Fmi2Import,
}

impl Slave for Fmi2Slave {
    fn variable(&self, name: &str) -> (u32, String) {
        let v = self
            .import
            .model_description()
            .model_variables
            .variables
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable {name} in the FMI 2.0 modelDescription"));
        (v.value_reference, format!("{:?}", v.causality))
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) {
        self.inst.set_real(vrs, values).expect("fmi2SetReal");
    }
    fn get(&mut self, vrs: &[u32]) -> Vec<f64> {
        let mut v = vec![0.0; vrs.len()];
        self.inst.get_real(vrs, &mut v).expect("fmi2GetReal");
        v
    }
    fn do_step(&mut self, t: f64, dt: f64) {
        self.inst.do_step(t, dt, true).expect("fmi2DoStep");
    }
    fn exit_init(&mut self) {
        self.inst
            .exit_initialization_mode()
            .expect("fmi2ExitInitializationMode");
    }
}

/// An FMI 3.0 co-simulation instance and the import it came from.
struct Fmi3Slave {
    inst: fmi::fmi3::instance::InstanceCS,
    import: fmi::fmi3::import::Fmi3Import,
}

impl Slave for Fmi3Slave {
    fn variable(&self, name: &str) -> (u32, String) {
        let v = self
            .import
            .model_description()
            .model_variables
            .find_by_name(name)
            .unwrap_or_else(|| panic!("no variable {name} in the FMI 3.0 modelDescription"));
        (v.value_reference(), format!("{:?}", v.causality()))
    }
    fn set(&mut self, vrs: &[u32], values: &[f64]) {
        self.inst.set_float64(vrs, values).expect("fmi3SetFloat64");
    }
    fn get(&mut self, vrs: &[u32]) -> Vec<f64> {
        let mut v = vec![0.0; vrs.len()];
        self.inst.get_float64(vrs, &mut v).expect("fmi3GetFloat64");
        v
    }
    fn do_step(&mut self, t: f64, dt: f64) {
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        self.inst
            .do_step(
                t,
                dt,
                true,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
            .expect("fmi3DoStep");
        assert!(!event && !terminate && !early, "a plain step from t = {t}");
        assert!(
            (last - (t + dt)).abs() <= 1e-12,
            "lastSuccessfulTime {last} at t + dt = {}",
            t + dt
        );
    }
    fn exit_init(&mut self) {
        self.inst
            .exit_initialization_mode()
            .expect("fmi3ExitInitializationMode");
    }
}

/// Imports the FMI `major` FMU of `kind`, instantiates it for co-simulation from t = 0, sets
/// `params` by name in initialization mode and leaves it.
fn load(major: u8, kind: ModelKind, params: &[(&str, f64)]) -> Box<dyn Slave> {
    let bytes = Cursor::new(fmu_bytes_of(kind, major));
    let mut slave: Box<dyn Slave> = match major {
        2 => {
            let import: fmi::fmi2::import::Fmi2Import =
                fmi::import::new(bytes).expect("the fmi crate imports the FMI 2.0 FMU");
            let md = import.model_description();
            assert_eq!(md.model_name, kind.identifier());
            assert_eq!(md.guid, table_of(kind).token());
            let mut inst = import
                .instantiate_cs(kind.identifier(), false, false)
                .expect("instantiate");
            inst.setup_experiment(None, 0.0, None).unwrap();
            inst.enter_initialization_mode().unwrap();
            Box::new(Fmi2Slave { inst, import })
        }
        _ => {
            let import: fmi::fmi3::import::Fmi3Import =
                fmi::import::new(bytes).expect("the fmi crate imports the FMI 3.0 FMU");
            let md = import.model_description();
            assert_eq!(md.model_name, kind.identifier());
            assert_eq!(md.instantiation_token, table_of(kind).token());
            let mut inst = import
                .instantiate_cs(kind.identifier(), false, false, false, false, &[])
                .expect("instantiate");
            inst.enter_initialization_mode(None, 0.0, None).unwrap();
            Box::new(Fmi3Slave { inst, import })
        }
    };
    for (name, value) in params {
        let (vr, causality) = slave.variable(name);
        assert_eq!(causality, "Parameter", "{name}");
        slave.set(&[vr], &[*value]);
    }
    slave.exit_init();
    slave
}

/// Where a wire takes its values from.
enum Source {
    /// The reference angles `theta_ref(t)`.
    Reference,
    /// Outputs of slave `.0` (value references `.1`).
    Outputs(usize, Vec<u32>),
}

/// Source values to the inputs `to_vrs` of slave `to`; `delayed`: the source's values at the
/// previous communication point (`held`).
struct Wire {
    from: Source,
    to: usize,
    to_vrs: Vec<u32>,
    delayed: bool,
    held: Option<Vec<f64>>,
}

/// The fixed-step master of the module documentation.
struct Master {
    names: Vec<&'static str>,
    slaves: Vec<Box<dyn Slave>>,
    wires: Vec<Wire>,
    probes: Vec<(usize, Vec<u32>)>,
}

impl Master {
    fn new(slaves: Vec<(&'static str, Box<dyn Slave>)>) -> Master {
        let (names, slaves) = slaves.into_iter().unzip();
        Master {
            names,
            slaves,
            wires: Vec::new(),
            probes: Vec::new(),
        }
    }

    /// Slave `name` and the value references of its variables `vars`, looked up by name; each
    /// must have this causality.
    fn port(&self, name: &str, vars: &[&str], causality: &str) -> (usize, Vec<u32>) {
        let i = self
            .names
            .iter()
            .position(|n| *n == name)
            .unwrap_or_else(|| panic!("no slave {name}"));
        let vrs = vars
            .iter()
            .map(|v| {
                let (vr, c) = self.slaves[i].variable(v);
                assert_eq!(c, causality, "{name}.{v}");
                vr
            })
            .collect();
        (i, vrs)
    }

    /// Wire `from` (`("reference", ..)` for the reference angles) to `to`; wires run in the order
    /// they are added, which must be the data-flow order.
    fn wire(&mut self, from: (&str, &[&str]), to: (&str, &[&str])) {
        self.add_wire(from, to, false);
    }

    /// Wire `from` to `to` with one communication step of delay (set before the other wires).
    fn wire_delayed(&mut self, from: (&str, &[&str]), to: (&str, &[&str])) {
        self.add_wire(from, to, true);
    }

    fn add_wire(&mut self, from: (&str, &[&str]), to: (&str, &[&str]), delayed: bool) {
        assert_eq!(from.1.len(), to.1.len(), "a wire joins as many variables");
        let from = match from.0 {
            "reference" => Source::Reference,
            name => {
                let (i, vrs) = self.port(name, from.1, "Output");
                Source::Outputs(i, vrs)
            }
        };
        let (to, to_vrs) = self.port(to.0, to.1, "Input");
        self.wires.push(Wire {
            from,
            to,
            to_vrs,
            delayed,
            held: None,
        });
    }

    /// Record these outputs at every communication point (concatenated, in the order added).
    fn probe(&mut self, at: (&str, &[&str])) {
        let p = self.port(at.0, at.1, "Output");
        self.probes.push(p);
    }

    /// `points` communication points from t = 0: the samples (probed values) at each.
    fn run(&mut self, reference: &dyn Fn(f64) -> [f64; 3], points: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(points);
        for k in 0..points {
            let t = k as f64 * DT;
            // delayed wires first: their values are known before anything is read at t
            for w in self.wires.iter().filter(|w| w.delayed) {
                if let Some(values) = &w.held {
                    self.slaves[w.to].set(&w.to_vrs, values);
                }
            }
            for w in self.wires.iter().filter(|w| !w.delayed) {
                let values = match &w.from {
                    Source::Reference => reference(t).to_vec(),
                    Source::Outputs(i, vrs) => self.slaves[*i].get(vrs),
                };
                self.slaves[w.to].set(&w.to_vrs, &values);
            }
            let mut sample = Vec::new();
            for (i, vrs) in &self.probes {
                sample.extend(self.slaves[*i].get(vrs));
            }
            out.push(sample);
            for w in self.wires.iter_mut().filter(|w| w.delayed) {
                w.held = Some(match &w.from {
                    Source::Reference => reference(t).to_vec(),
                    Source::Outputs(i, vrs) => self.slaves[*i].get(vrs),
                });
            }
            for s in &mut self.slaves {
                s.do_step(t, DT);
            }
        }
        out
    }
}

/// The paper's sine (theta1 = 20 deg sin(2 pi 0.5 t)), the scenario of both library loops.
fn scenario() -> Scenario {
    let mut sc = Scenario::paper_sine();
    sc.duration = STEPS as f64 * DT;
    assert_eq!(sc.dt, DT);
    sc
}

/// Open loop through the importer. `plant_h`: the plant inputs the controller's h1..h4 go to
/// (`H` when wired right). With `kg > 0`, load compensation: the plant's tensions t1..4 go to
/// `t_obs`, delayed one step (`T_OBS` when wired right). Samples: plant theta1..3, controller h1..4.
fn open_loop_cosim(
    major: u8,
    plant_h: &[&str],
    kg: f64,
    t_obs: &[&str],
    points: usize,
) -> Vec<Vec<f64>> {
    let sc = scenario();
    let mut m = Master::new(vec![
        ("plant", load(major, ModelKind::Plant, &[])),
        (
            "controller",
            load(
                major,
                ModelKind::Controller,
                &[("t_min", sc.t_min), ("Kg", kg)],
            ),
        ),
    ]);
    m.wire(("reference", &THETA_REF), ("controller", &THETA_REF));
    m.wire(("controller", &H), ("plant", plant_h));
    if kg > 0.0 {
        m.wire_delayed(("plant", &TENSION), ("controller", t_obs));
    }
    m.probe(("plant", &THETA));
    m.probe(("controller", &H));
    m.run(&|t| sc.reference.theta(t), points)
}

/// The open loop with load compensation (eq. 11), composed from the library's parts in the
/// master's order: at each point the command from the reference and the tensions observed at
/// the previous point (none, zero, at t = 0), the plant's outputs, then the step.
fn load_compensation_library(kg: f64) -> Vec<([f64; 3], Vec<f64>)> {
    let model = Model::prototype();
    let sc = scenario();
    let lc = LoadCompensation::new(
        OpenLoop::new(sc.t_min, Distribution::MinPretension).unwrap(),
        kg,
    )
    .unwrap();
    let mut state = model.initial_state(sc.reference.theta(0.0), Vec3::zeros());
    let mut inputs = Inputs::zeros(4);
    let mut t_obs = vec![0.0; 4];
    let mut out = Vec::new();
    for k in 0..=STEPS {
        let t = k as f64 * DT;
        inputs.h = lc
            .command(&model, sc.reference.theta(t), &t_obs)
            .expect("library command")
            .h;
        let o = model.outputs(&state, &inputs);
        out.push((o.theta, inputs.h.clone()));
        t_obs = o.tensions;
        model.step(&mut state, DT, &inputs).expect("library step");
    }
    out
}

/// The library's open loop (`scenario::run`): (theta, h) at each communication point.
fn open_loop_library() -> Vec<([f64; 3], Vec<f64>)> {
    run(&Model::prototype(), &scenario(), |_| {})
        .expect("library run")
        .into_iter()
        .map(|s| (s.theta, s.h))
        .collect()
}

const T_MIN: f64 = 5.0;
const SEED: u64 = 0;

/// Visual servo through the importer, the tracker's `latency` (s) given. `servo_meas`: the servo
/// inputs the tracker's theta_meas1..3 go to (`THETA_MEAS` when wired right). `t_meas`: also wire
/// the tracker's `t_capture` to the servo's `t_meas` (frame-triggered servo; without it the servo
/// samples on its own clock). Samples: plant theta1..3, servo h1..4.
fn servo_cosim(
    major: u8,
    servo_meas: &[&str],
    latency: f64,
    t_meas: bool,
    points: usize,
) -> Vec<Vec<f64>> {
    let sc = scenario();
    let mut m = Master::new(vec![
        ("plant", load(major, ModelKind::Plant, &[])),
        (
            "tracker",
            load(
                major,
                ModelKind::Tracker,
                &[("seed", SEED as f64), ("latency", latency)],
            ),
        ),
        ("servo", load(major, ModelKind::Servo, &[("t_min", T_MIN)])),
    ]);
    m.wire(("plant", &Q), ("tracker", &Q));
    m.wire(("tracker", &THETA_MEAS), ("servo", servo_meas));
    if t_meas {
        m.wire(("tracker", &["t_capture"]), ("servo", &["t_meas"]));
    }
    m.wire(("reference", &THETA_REF), ("servo", &THETA_REF));
    m.wire(("servo", &H), ("plant", &H));
    m.probe(("plant", &THETA));
    m.probe(("servo", &H));
    m.run(&|t| sc.reference.theta(t), points)
}

/// The library's visual-servo loop (`control::run_visual_servo`) with the FMUs' defaults: the
/// paper's gains and tracker (with this `latency`, s), t_min = 5 N, seed 0, plant = controller
/// model = the prototype.
fn servo_library(latency: f64) -> Vec<([f64; 3], Vec<f64>)> {
    let model = Model::prototype();
    let sc = scenario();
    let ol = OpenLoop::new(T_MIN, Distribution::MinPretension).unwrap();
    let mut servo = VisualServo::new(ServoGains::paper(), ol, 4).unwrap();
    let spec = TrackerSpec {
        latency,
        ..TrackerSpec::paper()
    };
    let mut tracker = OpticalTracker::new(spec, SEED).unwrap();
    run_visual_servo(
        &model,
        &model,
        &|t| sc.reference.theta(t),
        &mut servo,
        &mut tracker,
        true,
        DT,
        sc.duration,
    )
    .expect("library loop")
    .into_iter()
    .map(|s| (s.theta, s.h))
    .collect()
}

/// Largest |difference| of theta (rad) and of h (m) over the run.
fn worst(cosim: &[Vec<f64>], lib: &[([f64; 3], Vec<f64>)]) -> (f64, f64) {
    assert_eq!(cosim.len(), lib.len());
    let (mut theta, mut h) = (0.0f64, 0.0f64);
    for (c, (lt, lh)) in cosim.iter().zip(lib) {
        for j in 0..3 {
            theta = theta.max((c[j] - lt[j]).abs());
        }
        for n in 0..4 {
            h = h.max((c[3 + n] - lh[n]).abs());
        }
    }
    (theta, h)
}

/// Agreement required of a correctly wired co-simulation. Each FMU runs the library's own code
/// (the plant `Model::step`, the controllers `tendon_joint::control`) on the same f64 inputs, at
/// the same instants, in the same order, and get/set pass f64 values unchanged: the loops are
/// expected to agree to round-off (measured: exactly 0 in both FMI versions, the 20 ms tracker
/// latency, where the loop limit-cycles, included, since the tracker takes the plant's unit
/// quaternion as it is instead of normalising it again). The bounds leave
/// room for a different but equivalent floating-point evaluation order (e.g. a compiler
/// reassociating sums) accumulated over 400 steps, the bounds of the direct-FFI test this replaces
/// (1e-12 rad on theta there, with 1e-15 m on h): orders of magnitude below any wiring or
/// sampling error. A mis-wired variant is asserted to differ by more than 1e-4 rad (measured:
/// 0.24 rad with h1 and h2 swapped, 0.032 rad with t_obs1 and t_obs2 swapped, 0.78 rad with
/// theta_meas1 and theta_meas2 swapped, 0.079 rad with 5 ms or 20 ms tracker latency and no
/// t_capture -> t_meas wire; setting the delayed tensions after reading the controller,
/// one extra step of delay, gave 0.040 rad), and a
/// servo sample taken one step early or late would shift h by a sizeable part of the servo's
/// correction (up to 2e-4 m in this run).
const THETA_TOL: f64 = 1e-12;
const H_TOL: f64 = 1e-15;

fn assert_agrees(what: &str, cosim: &[Vec<f64>], lib: &[([f64; 3], Vec<f64>)]) {
    let (theta, h) = worst(cosim, lib);
    println!("{what}: max |dtheta| = {theta:e} rad, max |dh| = {h:e} m");
    assert!(
        theta <= THETA_TOL && h <= H_TOL,
        "{what}: co-simulation and library differ by {theta:e} rad (> {THETA_TOL:e}) or {h:e} m (> {H_TOL:e})"
    );
    let moved = lib.iter().map(|(t, _)| t[0].abs()).fold(0.0, f64::max);
    assert!(
        moved > 0.1,
        "{what}: the joint should move (max |theta1| = {moved} rad)"
    );
}

/// A mis-wired loop must be told apart: the plant's response to it differs from the library's far
/// above the bounds (h need not: the open-loop command does not depend on the plant).
fn assert_miswired_differs(what: &str, cosim: &[Vec<f64>], lib: &[([f64; 3], Vec<f64>)]) {
    let (theta, h) = worst(cosim, lib);
    println!("{what} (mis-wired): max |dtheta| = {theta:e} rad, max |dh| = {h:e} m");
    assert!(
        theta > 1e-4,
        "{what}: a mis-wired loop should differ (by {theta:e} rad, {h:e} m)"
    );
}

fn open_loop_matches_the_library(major: u8) {
    let lib = open_loop_library();
    let what = format!("FMI {major}.0 open loop");
    assert_agrees(
        &what,
        &open_loop_cosim(major, &H, 0.0, &[], lib.len()),
        &lib,
    );
    // h1 <-> h2 swapped at the plant
    let wrong = ["h2", "h1", "h3", "h4"];
    assert_miswired_differs(
        &what,
        &open_loop_cosim(major, &wrong, 0.0, &[], lib.len()),
        &lib,
    );
}

/// Eq. 11's gain in the test (the fmpy test's value).
const KG: f64 = 0.3;

fn load_compensation_matches_the_library(major: u8) {
    let lib = load_compensation_library(KG);
    let what = format!("FMI {major}.0 load compensation (Kg = {KG})");
    assert_agrees(
        &what,
        &open_loop_cosim(major, &H, KG, &T_OBS, lib.len()),
        &lib,
    );
    // the feedback matters: the command differs from the plain open loop's
    let (_, effect) = worst(
        &lib.iter()
            .map(|(t, h)| t.iter().chain(h).copied().collect())
            .collect::<Vec<Vec<f64>>>(),
        &open_loop_library(),
    );
    println!("{what}: compensation changes h by up to {effect:e} m");
    assert!(effect > 1e-6, "load compensation should change the command");
    // the observed tensions of tendons 1 and 2 swapped
    let wrong = ["t_obs2", "t_obs1", "t_obs3", "t_obs4"];
    assert_miswired_differs(
        &what,
        &open_loop_cosim(major, &H, KG, &wrong, lib.len()),
        &lib,
    );
}

fn servo_loop_matches_the_library(major: u8) {
    let lib = servo_library(0.0);
    let what = format!("FMI {major}.0 visual servo");
    assert_agrees(
        &what,
        &servo_cosim(major, &THETA_MEAS, 0.0, false, lib.len()),
        &lib,
    );
    // with latency 0, the frame-triggered servo (t_capture -> t_meas) is the same loop
    assert_agrees(
        &format!("{what}, t_capture -> t_meas"),
        &servo_cosim(major, &THETA_MEAS, 0.0, true, lib.len()),
        &lib,
    );
    // the servo would now matter: its h differs from the plain open-loop command
    let (_, servo_effect) = worst(
        &lib.iter()
            .map(|(t, h)| t.iter().chain(h).copied().collect())
            .collect::<Vec<Vec<f64>>>(),
        &open_loop_library()[..lib.len()],
    );
    println!("{what}: servo correction of h up to {servo_effect:e} m");
    assert!(servo_effect > 1e-6, "the servo should correct the command");
    // theta_meas1 and theta_meas2 swapped at the servo
    let wrong = ["theta_meas2", "theta_meas1", "theta_meas3"];
    assert_miswired_differs(
        &what,
        &servo_cosim(major, &wrong, 0.0, false, lib.len()),
        &lib,
    );
}

/// Tracker latencies (s) of the latency tests: 5 ms (the loop still converges) and 20 ms (where
/// the paper's gains start to limit-cycle, tracker.rs), neither a multiple of the frame period.
const LATENCIES: [f64; 2] = [0.005, 0.02];

/// With latency, the frame-triggered servo (the tracker's `t_capture` wired to the servo's
/// `t_meas`) is the library's loop: each frame updates the servo in the step it is delivered,
/// against the reference at its capture time. The servo on its own clock (no `t_meas` wire, the
/// wiring before `t_meas` existed) compares each frame, one frame period late, with the current
/// reference: a different loop, which must be told apart.
fn servo_loop_with_latency_matches_the_library(major: u8) {
    for latency in LATENCIES {
        let lib = servo_library(latency);
        let what = format!("FMI {major}.0 visual servo, latency {} ms", latency * 1e3);
        assert_agrees(
            &what,
            &servo_cosim(major, &THETA_MEAS, latency, true, lib.len()),
            &lib,
        );
        // the latency matters: the library's loop differs from the one without latency
        let (effect, _) = worst(
            &lib.iter()
                .map(|(t, h)| t.iter().chain(h).copied().collect())
                .collect::<Vec<Vec<f64>>>(),
            &servo_library(0.0),
        );
        println!("{what}: latency changes theta by up to {effect:e} rad");
        assert!(effect > 1e-4, "the latency should change the loop");
        assert_miswired_differs(
            &format!("{what}, without t_meas"),
            &servo_cosim(major, &THETA_MEAS, latency, false, lib.len()),
            &lib,
        );
    }
}

#[test]
fn fmi2_controller_and_plant_match_the_library_open_loop() {
    open_loop_matches_the_library(2);
}

#[test]
fn fmi3_controller_and_plant_match_the_library_open_loop() {
    open_loop_matches_the_library(3);
}

#[test]
fn fmi2_controller_with_load_compensation_and_plant_match_the_library() {
    load_compensation_matches_the_library(2);
}

#[test]
fn fmi3_controller_with_load_compensation_and_plant_match_the_library() {
    load_compensation_matches_the_library(3);
}

#[test]
fn fmi2_tracker_servo_and_plant_match_the_library_visual_servo() {
    servo_loop_matches_the_library(2);
}

#[test]
fn fmi3_tracker_servo_and_plant_match_the_library_visual_servo() {
    servo_loop_matches_the_library(3);
}

#[test]
fn fmi2_tracker_with_latency_servo_and_plant_match_the_library_visual_servo() {
    servo_loop_with_latency_matches_the_library(2);
}

#[test]
fn fmi3_tracker_with_latency_servo_and_plant_match_the_library_visual_servo() {
    servo_loop_with_latency_matches_the_library(3);
}
