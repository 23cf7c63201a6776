//! The controller and sensor models through the exported FMI 3.0 functions of the one shared
//! library (selected by instantiation token): closed loops with the plant against the library's own
//! loops, the model-exchange interface refused, FMU state refused as declared.

// the indices name the variables (theta1.., h1..) in the messages
#![allow(clippy::needless_range_loop)]
use fmi_sys::fmi3::*;
use modeldescription::controllers::cvr;
use modeldescription::{table_of, vr, ModelKind};
use std::ffi::{c_void, CStr, CString};
use std::sync::Mutex;
use tendon_joint::control::{
    run_visual_servo, Distribution, OpenLoop, OpticalTracker, ServoGains, TrackerSpec, VisualServo,
};
use tendon_joint::scenario::{run, Scenario};
use tendon_joint::Model;
use TendonJoint::fmi3::*;

type Log = Mutex<Vec<(fmi3Status, String)>>;

unsafe extern "C" fn log_cb(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    _cat: fmi3String,
    msg: fmi3String,
) {
    let log = unsafe { &*(env as *const Log) };
    let msg = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    log.lock().unwrap().push((status, msg));
}

struct Cs {
    ptr: fmi3Instance,
    log: Box<Log>,
    t: f64,
}

impl Cs {
    fn new(kind: ModelKind) -> Cs {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let name = CString::new(kind.identifier()).unwrap();
        let token = CString::new(table_of(kind).token()).unwrap();
        let ptr = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                &*log as *const Log as *mut c_void,
                Some(log_cb),
                None,
            )
        };
        assert!(!ptr.is_null(), "{:?}", log.lock().unwrap());
        let c = Cs { ptr, log, t: 0.0 };
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(c.ptr, false, 0.0, 0.0, false, 0.0),
                fmi3Status_fmi3OK
            );
            assert_eq!(fmi3ExitInitializationMode(c.ptr), fmi3Status_fmi3OK);
        }
        c
    }
    fn set(&self, vr0: u32, v: &[f64]) {
        let vrs: Vec<u32> = (0..v.len() as u32).map(|k| vr0 + k).collect();
        let s = unsafe { fmi3SetFloat64(self.ptr, vrs.as_ptr(), vrs.len(), v.as_ptr(), v.len()) };
        assert_eq!(s, fmi3Status_fmi3OK, "{:?}", self.log.lock().unwrap());
    }
    fn get(&self, vr0: u32, n: usize) -> Vec<f64> {
        let vrs: Vec<u32> = (0..n as u32).map(|k| vr0 + k).collect();
        let mut v = vec![0.0; n];
        let s = unsafe { fmi3GetFloat64(self.ptr, vrs.as_ptr(), n, v.as_mut_ptr(), n) };
        assert_eq!(s, fmi3Status_fmi3OK, "{:?}", self.log.lock().unwrap());
        v
    }
    fn step(&mut self, dt: f64) {
        let (mut a, mut b, mut c, mut d) = (false, false, false, 0.0);
        let s = unsafe { fmi3DoStep(self.ptr, self.t, dt, true, &mut a, &mut b, &mut c, &mut d) };
        assert_eq!(s, fmi3Status_fmi3OK, "{:?}", self.log.lock().unwrap());
        self.t += dt;
    }
}

impl Drop for Cs {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.ptr) };
    }
}

const DT: f64 = 1e-3;
const STEPS: usize = 400;

#[test]
fn controller_and_plant_reproduce_the_library_scenario() {
    let mut sc = Scenario::paper_sine();
    sc.duration = STEPS as f64 * DT;
    let lib = run(&Model::prototype(), &sc, |_| {}).expect("library run");
    let mut plant = Cs::new(ModelKind::Plant);
    let mut ctrl = Cs::new(ModelKind::Controller);
    for (k, sample) in lib.iter().enumerate() {
        let t = k as f64 * DT;
        ctrl.set(cvr::THETA_REF, &sc.reference.theta(t));
        let h = ctrl.get(cvr::H, 4);
        plant.set(vr::H, &h);
        let theta = plant.get(vr::THETA, 3);
        for j in 0..3 {
            assert!(
                (theta[j] - sample.theta[j]).abs() <= 1e-12,
                "t = {t}: theta{} {} vs {}",
                j + 1,
                theta[j],
                sample.theta[j]
            );
        }
        plant.step(DT);
        ctrl.step(DT);
    }
    assert!(lib.last().unwrap().theta[0].abs() > 0.1, "the joint moved");
}

#[test]
fn servo_tracker_and_plant_reproduce_the_library_visual_servo() {
    let model = Model::prototype();
    let sc = Scenario::paper_sine();
    let ol = OpenLoop::new(5.0, Distribution::MinPretension).unwrap();
    let mut servo = VisualServo::new(ServoGains::paper(), ol, 4).unwrap();
    let mut tracker = OpticalTracker::new(TrackerSpec::paper(), 0).unwrap();
    let reference = |t: f64| sc.reference.theta(t);
    let lib = run_visual_servo(
        &model,
        &model,
        &reference,
        &mut servo,
        &mut tracker,
        true,
        DT,
        STEPS as f64 * DT,
    )
    .expect("library loop");
    let mut plant = Cs::new(ModelKind::Plant);
    let mut trk = Cs::new(ModelKind::Tracker);
    let mut srv = Cs::new(ModelKind::Servo);
    for (k, sample) in lib.iter().enumerate() {
        let t = k as f64 * DT;
        trk.set(cvr::Q_IN, &plant.get(vr::Q, 4));
        let meas = trk.get(cvr::THETA_MEAS_OUT, 3);
        srv.set(cvr::THETA_REF, &reference(t));
        srv.set(cvr::THETA_MEAS_IN, &meas);
        let h = srv.get(cvr::H, 4);
        plant.set(vr::H, &h);
        for n in 0..4 {
            assert!(
                (h[n] - sample.h[n]).abs() <= 1e-15,
                "t = {t}: h{} {} vs {}",
                n + 1,
                h[n],
                sample.h[n]
            );
        }
        let theta = plant.get(vr::THETA, 3);
        for j in 0..3 {
            assert!((theta[j] - sample.theta[j]).abs() <= 1e-10, "t = {t}");
        }
        plant.step(DT);
        trk.step(DT);
        srv.step(DT);
    }
}

#[test]
fn controllers_refuse_model_exchange_and_fmu_state() {
    for kind in [ModelKind::Controller, ModelKind::Servo, ModelKind::Tracker] {
        let log: Log = Mutex::new(Vec::new());
        let name = CString::new("me").unwrap();
        let token = CString::new(table_of(kind).token()).unwrap();
        let p = unsafe {
            fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                &log as *const Log as *mut c_void,
                Some(log_cb),
            )
        };
        assert!(p.is_null());
        assert!(
            log.lock()
                .unwrap()
                .iter()
                .any(|m| m.1.contains("co-simulation FMU only")),
            "{kind:?}"
        );
        let c = Cs::new(kind);
        let mut s: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(
            unsafe { fmi3GetFMUState(c.ptr, &mut s) },
            fmi3Status_fmi3Error
        );
        assert!(s.is_null());
        let bytes = [0u8; 64];
        assert_eq!(
            unsafe { fmi3DeserializeFMUState(c.ptr, bytes.as_ptr(), bytes.len(), &mut s) },
            fmi3Status_fmi3Error
        );
        assert!(c
            .log
            .lock()
            .unwrap()
            .iter()
            .any(|m| m.1.contains("does not support FMU state")));
    }
}
