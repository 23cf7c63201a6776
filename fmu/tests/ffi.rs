//! The exported C functions called directly: bad pointers, wrong lengths, wrong versions, log
//! categories, FMU-state objects. (The importer-level behaviour is tested in importer.rs and in
//! tests/python.)

use fmi_sys::fmi3::*;
use modeldescription::{table, vr, Causality, VarType};
use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;
use TendonJoint::fmi2::{fmi2DoStep, fmi2FreeInstance, fmi2GetReal};
use TendonJoint::fmi3::*;

type Log = Mutex<Vec<(fmi3Status, String, String)>>;

unsafe extern "C" fn log_cb(
    env: fmi3InstanceEnvironment,
    status: fmi3Status,
    cat: fmi3String,
    msg: fmi3String,
) {
    let log = unsafe { &*(env as *const Log) };
    let cat = unsafe { CStr::from_ptr(cat) }
        .to_string_lossy()
        .into_owned();
    let msg = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    log.lock().unwrap().push((status, cat, msg));
}

struct Inst {
    ptr: fmi3Instance,
    log: Box<Log>,
}

/// fmi3InstantiateCoSimulation of TendonJoint, logging into `log`.
fn instantiate_cs(log: &Log, logging_on: bool, event_mode_used: bool) -> fmi3Instance {
    let name = CString::new("ffi").unwrap();
    let token = CString::new(table().token()).unwrap();
    unsafe {
        fmi3InstantiateCoSimulation(
            name.as_ptr(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            logging_on,
            event_mode_used,
            false,
            std::ptr::null(),
            0,
            log as *const Log as *mut c_void,
            Some(log_cb),
            None,
        )
    }
}

impl Inst {
    fn cs(logging_on: bool) -> Inst {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let ptr = instantiate_cs(&log, logging_on, false);
        assert!(!ptr.is_null());
        Inst { ptr, log }
    }
    fn me() -> Inst {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let name = CString::new("ffi").unwrap();
        let token = CString::new(table().token()).unwrap();
        let ptr = unsafe {
            fmi3InstantiateModelExchange(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                false,
                &*log as *const Log as *mut c_void,
                Some(log_cb),
            )
        };
        assert!(!ptr.is_null());
        Inst { ptr, log }
    }
    /// Model exchange: initialised, through the event iteration, in Continuous-Time Mode.
    fn continuous_time(&self) {
        self.init();
        let (mut a, mut b, mut c, mut d, mut e, mut t) = (false, false, false, false, false, 0.0);
        unsafe {
            assert_eq!(
                fmi3UpdateDiscreteStates(self.ptr, &mut a, &mut b, &mut c, &mut d, &mut e, &mut t),
                fmi3Status_fmi3OK
            );
            assert_eq!(fmi3EnterContinuousTimeMode(self.ptr), fmi3Status_fmi3OK);
        }
    }
    /// setContinuousStates (model exchange).
    fn set_states(&self, x: &[f64; 7]) -> fmi3Status {
        unsafe { fmi3SetContinuousStates(self.ptr, x.as_ptr(), 7) }
    }
    /// getContinuousStateDerivatives (model exchange): the status and the derivatives.
    fn derivatives(&self) -> (fmi3Status, [f64; 7]) {
        let mut der = [0.0; 7];
        let status = unsafe { fmi3GetContinuousStateDerivatives(self.ptr, der.as_mut_ptr(), 7) };
        (status, der)
    }
    fn set_string(&self, v: u32, text: &str) -> fmi3Status {
        let c = CString::new(text).unwrap();
        let p = c.as_ptr();
        unsafe { fmi3SetString(self.ptr, &v, 1, &p, 1) }
    }
    fn init(&self) {
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(self.ptr, false, 0.0, 0.0, false, 0.0),
                fmi3Status_fmi3OK
            );
            assert_eq!(fmi3ExitInitializationMode(self.ptr), fmi3Status_fmi3OK);
        }
    }
    fn messages(&self) -> Vec<(fmi3Status, String, String)> {
        self.log.lock().unwrap().clone()
    }
    fn last_error(&self) -> String {
        self.messages()
            .iter()
            .rev()
            .find(|m| m.0 >= fmi3Status_fmi3Error)
            .map(|m| m.2.clone())
            .unwrap_or_default()
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.ptr) };
    }
}

#[test]
fn null_instances_are_errors_not_crashes() {
    let null = std::ptr::null_mut();
    unsafe {
        assert_eq!(fmi3ExitInitializationMode(null), fmi3Status_fmi3Error);
        let mut v = [0.0];
        assert_eq!(
            fmi3GetFloat64(null, [vr::THETA].as_ptr(), 1, v.as_mut_ptr(), 1),
            fmi3Status_fmi3Error
        );
        let (mut a, mut b, mut c, mut d) = (false, false, false, 0.0);
        assert_eq!(
            fmi3DoStep(null, 0.0, 1e-3, false, &mut a, &mut b, &mut c, &mut d),
            fmi3Status_fmi3Error
        );
        fmi3FreeInstance(null);
        assert_eq!(fmi2DoStep(null, 0.0, 1e-3, 0), 3);
        fmi2FreeInstance(null);
    }
}

#[test]
fn a_wrong_instantiation_token_is_refused_and_logged() {
    let log: Log = Mutex::new(Vec::new());
    let name = CString::new("x").unwrap();
    let token = CString::new("{not-the-token}").unwrap();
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
    let msgs = log.lock().unwrap();
    assert!(
        msgs.iter().any(|m| m.2.contains("instantiationToken")),
        "{msgs:?}"
    );
    // a null name is refused too
    let p = unsafe {
        fmi3InstantiateModelExchange(
            std::ptr::null(),
            token.as_ptr(),
            std::ptr::null(),
            false,
            false,
            std::ptr::null_mut(),
            None,
        )
    };
    assert!(p.is_null());
}

#[test]
fn null_arrays_and_wrong_lengths_are_errors_naming_the_argument() {
    let i = Inst::cs(false);
    i.init();
    unsafe {
        let vrs = [vr::THETA, vr::THETA + 1];
        assert_eq!(
            fmi3GetFloat64(i.ptr, vrs.as_ptr(), 2, std::ptr::null_mut(), 2),
            fmi3Status_fmi3Error
        );
        assert!(
            i.last_error().contains("values is a null pointer"),
            "{}",
            i.last_error()
        );
        let mut v = [0.0; 2];
        assert_eq!(
            fmi3GetFloat64(i.ptr, vrs.as_ptr(), 2, v.as_mut_ptr(), 1),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("nValues = 1"), "{}", i.last_error());
        assert_eq!(
            fmi3GetFloat64(i.ptr, [9999].as_ptr(), 1, v.as_mut_ptr(), 1),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("9999"), "{}", i.last_error());
        assert_eq!(
            fmi3GetInt32(i.ptr, vrs.as_ptr(), 1, std::ptr::null_mut(), 1),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("Int32"), "{}", i.last_error());
        // an empty request of a type without variables is fine
        assert_eq!(
            fmi3GetInt32(i.ptr, std::ptr::null(), 0, std::ptr::null_mut(), 0),
            fmi3Status_fmi3OK
        );
        let (mut a, mut b, mut c) = (false, false, false);
        assert_eq!(
            fmi3DoStep(
                i.ptr,
                0.0,
                1e-3,
                false,
                &mut a,
                &mut b,
                &mut c,
                std::ptr::null_mut()
            ),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("null pointer"));
    }
}

#[test]
fn an_fmi2_function_on_an_fmi3_instance_is_refused() {
    let i = Inst::cs(false);
    i.init();
    let mut v = [0.0];
    let s = unsafe { fmi2GetReal(i.ptr, [vr::THETA].as_ptr(), 1, v.as_mut_ptr()) };
    assert_eq!(s, 3);
    assert!(i.last_error().contains("FMI V3"), "{}", i.last_error());
}

#[test]
fn log_categories_are_honoured() {
    // off by default: no mode-change messages; errors still reach the logger
    let i = Inst::cs(false);
    i.init();
    assert!(
        i.messages().iter().all(|m| m.1 != "logEvents"),
        "{:?}",
        i.messages()
    );
    unsafe {
        let cat = CString::new("logEvents").unwrap();
        let cats = [cat.as_ptr()];
        assert_eq!(
            fmi3SetDebugLogging(i.ptr, true, 1, cats.as_ptr()),
            fmi3Status_fmi3OK
        );
        assert_eq!(fmi3Terminate(i.ptr), fmi3Status_fmi3OK);
        assert!(i
            .messages()
            .iter()
            .any(|m| m.1 == "logEvents" && m.2.contains("Terminated")));
        let n = i.messages().len();
        // logCalls is still off
        let mut v = [0.0];
        fmi3GetFloat64(i.ptr, [vr::THETA].as_ptr(), 1, v.as_mut_ptr(), 1);
        assert_eq!(i.messages().len(), n);
        // errors can be switched off by name
        let err = CString::new("logStatusError").unwrap();
        fmi3SetDebugLogging(i.ptr, false, 1, [err.as_ptr()].as_ptr());
        assert_eq!(fmi3ExitInitializationMode(i.ptr), fmi3Status_fmi3Error);
        assert_eq!(i.messages().len(), n);
        // unknown category names are refused
        let bad = CString::new("logEverything").unwrap();
        fmi3SetDebugLogging(i.ptr, true, 1, [err.as_ptr()].as_ptr());
        assert_eq!(
            fmi3SetDebugLogging(i.ptr, true, 1, [bad.as_ptr()].as_ptr()),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("logEverything"));
    }
    // loggingOn at instantiation: every call is logged (logCalls)
    let j = Inst::cs(true);
    j.init();
    assert!(j
        .messages()
        .iter()
        .any(|m| m.1 == "logCalls" && m.2 == "fmi3ExitInitializationMode"));
}

#[test]
fn fmu_state_objects_are_checked() {
    let i = Inst::cs(false);
    i.init();
    unsafe {
        let mut s: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(i.ptr, &mut s), fmi3Status_fmi3OK);
        assert!(!s.is_null());
        let mut size = 0usize;
        assert_eq!(
            fmi3SerializedFMUStateSize(i.ptr, s, &mut size),
            fmi3Status_fmi3OK
        );
        let mut buf = vec![0u8; size];
        assert_eq!(
            fmi3SerializeFMUState(i.ptr, s, buf.as_mut_ptr(), size - 1),
            fmi3Status_fmi3Error
        );
        assert!(i.last_error().contains("too small"));
        assert_eq!(
            fmi3SerializeFMUState(i.ptr, s, buf.as_mut_ptr(), size),
            fmi3Status_fmi3OK
        );
        // a pointer that is not one of our states
        let mut foreign = [0u64; 8];
        let fp = foreign.as_mut_ptr() as fmi3FMUState;
        assert_eq!(fmi3SetFMUState(i.ptr, fp), fmi3Status_fmi3Error);
        assert_eq!(
            fmi3SetFMUState(i.ptr, std::ptr::null_mut()),
            fmi3Status_fmi3Error
        );
        // deserialize -> a new state object that restores
        let mut s2: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(i.ptr, buf.as_ptr(), size, &mut s2),
            fmi3Status_fmi3OK
        );
        assert_eq!(fmi3SetFMUState(i.ptr, s2), fmi3Status_fmi3OK);
        buf[size / 2] ^= 1;
        let mut s3: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(i.ptr, buf.as_ptr(), size, &mut s3),
            fmi3Status_fmi3Error
        );
        assert!(s3.is_null());
        assert!(i.last_error().contains("checksum"), "{}", i.last_error());
        assert_eq!(fmi3FreeFMUState(i.ptr, &mut s), fmi3Status_fmi3OK);
        assert!(s.is_null());
        assert_eq!(fmi3FreeFMUState(i.ptr, &mut s), fmi3Status_fmi3OK); // null: no-op
        assert_eq!(fmi3FreeFMUState(i.ptr, &mut s2), fmi3Status_fmi3OK);
    }
}

#[test]
fn fmu_states_belong_to_their_instance_and_are_freed_with_it() {
    let a = Inst::cs(false);
    let b = Inst::cs(false);
    a.init();
    b.init();
    unsafe {
        let mut s: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(a.ptr, &mut s), fmi3Status_fmi3OK);
        // another instance may restore it (the same model), but not free it
        assert_eq!(fmi3SetFMUState(b.ptr, s), fmi3Status_fmi3OK);
        assert_eq!(fmi3FreeFMUState(b.ptr, &mut s), fmi3Status_fmi3Error);
        assert!(!s.is_null());
        assert!(
            b.last_error().contains("another instance"),
            "{}",
            b.last_error()
        );
        assert_eq!(fmi3SetFMUState(a.ptr, s), fmi3Status_fmi3OK);
        // nor write into it: a's state object stays a's state
        let before = state_bytes(&a, s);
        assert_eq!(
            fmi3DoStep(b.ptr, 0.0, 1e-3, false, &mut false, &mut false, &mut false, &mut 0.0),
            fmi3Status_fmi3OK
        );
        assert_eq!(fmi3GetFMUState(b.ptr, &mut s), fmi3Status_fmi3Error);
        assert!(
            b.last_error().contains("another instance"),
            "{}",
            b.last_error()
        );
        let mut other: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(b.ptr, &mut other), fmi3Status_fmi3OK);
        let theirs = state_bytes(&b, other);
        assert_ne!(theirs, before);
        assert_eq!(
            fmi3DeserializeFMUState(b.ptr, theirs.as_ptr(), theirs.len(), &mut s),
            fmi3Status_fmi3Error
        );
        assert_eq!(state_bytes(&a, s), before);
        // states left for freeInstance (Inst's drop): LeakSanitizer and valgrind
        // (scripts/memcheck.sh) see them freed
        for _ in 0..3 {
            let mut t: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(fmi3GetFMUState(a.ptr, &mut t), fmi3Status_fmi3OK);
        }
    }
}

/// The joint at home and at rest, as model-exchange states.
const HOME: [f64; 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];

/// The serialized bytes of a state object.
unsafe fn state_bytes(i: &Inst, s: fmi3FMUState) -> Vec<u8> {
    let mut size = 0usize;
    unsafe {
        assert_eq!(
            fmi3SerializedFMUStateSize(i.ptr, s, &mut size),
            fmi3Status_fmi3OK
        );
        let mut buf = vec![0u8; size];
        assert_eq!(
            fmi3SerializeFMUState(i.ptr, s, buf.as_mut_ptr(), size),
            fmi3Status_fmi3OK
        );
        buf
    }
}

#[test]
fn event_mode_used_is_refused_as_the_model_description_declares_no_event_mode() {
    let log: Log = Mutex::new(Vec::new());
    assert!(instantiate_cs(&log, false, true).is_null());
    let log = log.lock().unwrap();
    assert!(
        log.iter()
            .any(|m| m.0 == fmi3Status_fmi3Error && m.2.contains("hasEventMode = false")),
        "{log:?}"
    );
}

#[test]
fn model_exchange_refuses_states_whose_derivatives_overflow_or_cannot_be_normalised() {
    let i = Inst::me();
    i.continuous_time();
    let fast = [1.0, 0.0, 0.0, 0.0, 1e200, 1e200, 1e200];
    assert_eq!(i.set_states(&fast), fmi3Status_fmi3OK);
    assert_eq!(i.derivatives().0, fmi3Status_fmi3Error);
    assert!(i.last_error().contains("domega_x/dt"), "{}", i.last_error());
    let tiny = [1e-160, 1e-160, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(i.set_states(&tiny), fmi3Status_fmi3Error);
    assert!(
        i.last_error().contains("too small or too large"),
        "{}",
        i.last_error()
    );
    assert_eq!(i.set_states(&HOME), fmi3Status_fmi3OK);
    let (status, der) = i.derivatives();
    assert_eq!(status, fmi3Status_fmi3OK);
    assert!(der.iter().all(|d| d.is_finite()));
}

#[test]
fn model_exchange_sets_states_in_continuous_time_and_enters_event_mode_from_it() {
    let i = Inst::me();
    i.init();
    // after exitInitializationMode: Event Mode
    assert_eq!(i.set_states(&HOME), fmi3Status_fmi3Error);
    assert!(i
        .last_error()
        .contains("setContinuousStates is not allowed in mode Event"));
    unsafe {
        assert_eq!(fmi3EnterEventMode(i.ptr), fmi3Status_fmi3Error);
        assert!(i
            .last_error()
            .contains("enterEventMode is not allowed in mode Event"));
        assert_eq!(fmi3EnterContinuousTimeMode(i.ptr), fmi3Status_fmi3OK);
        assert_eq!(i.set_states(&HOME), fmi3Status_fmi3OK);
        assert_eq!(fmi3EnterEventMode(i.ptr), fmi3Status_fmi3OK);
    }
}

#[test]
fn a_state_restores_its_strings_and_one_running_with_the_bridge_on_needs_it_open() {
    let a = Inst::cs(false);
    a.init();
    let b = Inst::cs(false);
    assert_eq!(b.set_string(vr::ZENOH_MODE, "drive"), fmi3Status_fmi3OK);
    unsafe {
        let mut s: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(fmi3GetFMUState(a.ptr, &mut s), fmi3Status_fmi3OK);
        // the state's zenoh_mode (off) comes with it
        assert_eq!(fmi3SetFMUState(b.ptr, s), fmi3Status_fmi3OK);
        let mut text: fmi3String = std::ptr::null();
        let v = vr::ZENOH_MODE;
        assert_eq!(fmi3GetString(b.ptr, &v, 1, &mut text, 1), fmi3Status_fmi3OK);
        assert_eq!(CStr::from_ptr(text).to_str().unwrap(), "off");
        // the same state with zenoh_mode = drive, restored into an instance with no open
        // bridge (never initialised): refused, where a doStep would have driven no rig
        let token = table().token();
        let layouts = <TendonJoint::models::Plant as TendonJoint::model::FmuModel>::LAYOUTS;
        let bytes = state_bytes(&a, s);
        let mut snap = TendonJoint::state_format::decode(&bytes, token, layouts).unwrap();
        let strings = snap.strings.as_mut().unwrap();
        let at = strings.iter().position(|t| t == "off").unwrap();
        strings[at] = "drive".into();
        let forged = TendonJoint::state_format::encode(&snap, token);
        // a value out of its variable's range, resealed with a fresh checksum, is refused
        let mut high = TendonJoint::state_format::decode(&bytes, token, layouts).unwrap();
        let settable: Vec<_> = table()
            .variables()
            .iter()
            .filter(|v| matches!(v.causality, Causality::Parameter | Causality::Input))
            .collect();
        let k = settable
            .iter()
            .position(|v| v.var_type == VarType::Real && v.max.is_some())
            .unwrap();
        high.values[k] = 2.0 * settable[k].max.unwrap() + 1.0;
        let high = TendonJoint::state_format::encode(&high, token);
        let mut h: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(a.ptr, high.as_ptr(), high.len(), &mut h),
            fmi3Status_fmi3Error
        );
        assert!(a.last_error().contains("maximum"), "{}", a.last_error());
        let c = Inst::cs(false);
        let mut t: fmi3FMUState = std::ptr::null_mut();
        assert_eq!(
            fmi3DeserializeFMUState(c.ptr, forged.as_ptr(), forged.len(), &mut t),
            fmi3Status_fmi3OK
        );
        assert_eq!(fmi3SetFMUState(c.ptr, t), fmi3Status_fmi3Error);
        assert!(
            c.last_error().contains("no open Zenoh bridge"),
            "{}",
            c.last_error()
        );
        // c is as it was: Instantiated
        assert_eq!(
            fmi3DoStep(c.ptr, 0.0, 1e-3, false, &mut false, &mut false, &mut false, &mut 0.0),
            fmi3Status_fmi3Error
        );
        assert!(
            c.last_error().contains("mode Instantiated"),
            "{}",
            c.last_error()
        );
    }
}

#[test]
fn version_strings() {
    let v = unsafe { CStr::from_ptr(fmi3GetVersion() as *const c_char) };
    assert_eq!(v.to_str().unwrap(), "3.0");
    let v = unsafe { CStr::from_ptr(TendonJoint::fmi2::fmi2GetVersion()) };
    assert_eq!(v.to_str().unwrap(), "2.0");
}
