//! The controller and sensor models through the exported FMI 3.0 functions of the one shared
//! library (selected by instantiation token): the model-exchange interface refused, FMU state
//! refused as declared; and their documentation page, docs/controller-fmus.md, lists every variable
//! as the tables declare it.
//!
//! The closed loops with the plant (against the library's own loops) are run through the `fmi`
//! importer in tests/closed_loop.rs.

use fmi_sys::fmi3::*;
use modeldescription::xml::fmt_f64;
use modeldescription::{table_of, ModelKind};
use std::ffi::{c_void, CStr, CString};
use std::sync::Mutex;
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
        let c = Cs { ptr, log };
        unsafe {
            assert_eq!(
                fmi3EnterInitializationMode(c.ptr, false, 0.0, 0.0, false, 0.0),
                fmi3Status_fmi3OK
            );
            assert_eq!(fmi3ExitInitializationMode(c.ptr), fmi3Status_fmi3OK);
        }
        c
    }
}

impl Drop for Cs {
    fn drop(&mut self) {
        unsafe { fmi3FreeInstance(self.ptr) };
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

/// docs/controller-fmus.md, the documentation page of the controller and sensor FMUs.
const DOC: &str = include_str!("../../docs/controller-fmus.md");

/// The section of [`DOC`] about one model: from its heading `## <identifier>` to the next `## `.
fn doc_section(identifier: &str) -> &'static str {
    let heading = format!("\n## {identifier}\n");
    let start = DOC
        .find(&heading)
        .unwrap_or_else(|| panic!("docs/controller-fmus.md has no heading '## {identifier}'"))
        + 1;
    let rest = &DOC[start..];
    let end = rest[3..].find("\n## ").map_or(rest.len(), |e| e + 3);
    &rest[..end]
}

#[test]
fn the_documentation_lists_every_variable_of_every_controller_table() {
    // One table row per variable, in its model's section, starting with its name, causality, unit
    // and start value exactly as the table (and so the modelDescription.xml) declares them; the
    // description column is free text.
    let mut missing = Vec::new();
    for kind in [ModelKind::Controller, ModelKind::Servo, ModelKind::Tracker] {
        let section = doc_section(kind.identifier());
        let table = table_of(kind);
        for v in table.variables() {
            let row = format!(
                "| `{}` | {} | {} | {} |",
                v.name,
                v.causality.as_str(),
                v.unit().unwrap_or("-"),
                v.start_f64().map_or("-".to_string(), fmt_f64)
            );
            if !section.lines().any(|l| l.starts_with(&row)) {
                missing.push(format!("{}: {row}", kind.identifier()));
            }
        }
        // and no row for a variable the table does not have
        for l in section.lines().filter(|l| l.starts_with("| `")) {
            let name = l[3..].split('`').next().unwrap();
            assert!(
                table.by_name(name).is_some(),
                "docs/controller-fmus.md documents {name} under {}, which has no such variable",
                kind.identifier()
            );
        }
    }
    assert!(
        missing.is_empty(),
        "docs/controller-fmus.md lacks these rows (or they drifted):\n{}",
        missing.join("\n")
    );
}
