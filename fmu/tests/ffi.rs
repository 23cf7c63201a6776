//! The exported C functions called directly: bad pointers, wrong lengths, wrong versions, log
//! categories, FMU-state objects. (The importer-level behaviour is tested in importer.rs and in
//! tests/python.)

use fmi_sys::fmi3::*;
use modeldescription::{table, vr};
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

impl Inst {
    fn cs(logging_on: bool) -> Inst {
        let log: Box<Log> = Box::new(Mutex::new(Vec::new()));
        let name = CString::new("ffi").unwrap();
        let token = CString::new(table().token()).unwrap();
        let ptr = unsafe {
            fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                std::ptr::null(),
                false,
                logging_on,
                false,
                false,
                std::ptr::null(),
                0,
                &*log as *const Log as *mut c_void,
                Some(log_cb),
                None,
            )
        };
        assert!(!ptr.is_null());
        Inst { ptr, log }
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
        // states left for freeInstance (Inst's drop): LeakSanitizer and valgrind
        // (scripts/memcheck.sh) see them freed
        for _ in 0..3 {
            let mut t: fmi3FMUState = std::ptr::null_mut();
            assert_eq!(fmi3GetFMUState(a.ptr, &mut t), fmi3Status_fmi3OK);
        }
    }
}

#[test]
fn version_strings() {
    let v = unsafe { CStr::from_ptr(fmi3GetVersion() as *const c_char) };
    assert_eq!(v.to_str().unwrap(), "3.0");
    let v = unsafe { CStr::from_ptr(TendonJoint::fmi2::fmi2GetVersion()) };
    assert_eq!(v.to_str().unwrap(), "2.0");
}
