//! FMI 2.0: every function of `fmi2Functions.h`, each a thin wrapper over [`Fmu`]: C arguments
//! in, one call, a status out.
//!
//! Types and function typedefs come from the fmi-sys bindgen bindings; the `check!` lines at the
//! end tie each exported function to its header typedef at compile time.

#![allow(non_snake_case)]
#![allow(clippy::missing_safety_doc)]

use crate::error::{FmuError, FmuResult};
use crate::ffi::{c_string, c_strings, fmu_state, slice, slice_mut, with_instance, write_out};
use crate::instance::{Fmu, Instantiation};
use crate::log::LogSink;
use crate::status::{FmiVersion, Interface, Status};
use fmi_sys::fmi2::*;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

fn status(s: Status) -> fmi2Status {
    match s {
        Status::Ok => fmi2Status_fmi2OK,
        Status::Warning => fmi2Status_fmi2Warning,
        Status::Discard => fmi2Status_fmi2Discard,
        Status::Error => fmi2Status_fmi2Error,
        Status::Fatal => fmi2Status_fmi2Fatal,
    }
}

/// Run a closure on the instance and map the status.
unsafe fn run(
    c: fmi2Component,
    func: &str,
    f: impl FnOnce(&mut dyn Fmu) -> FmuResult,
) -> fmi2Status {
    // SAFETY: c is an fmi2Component from fmi2Instantiate (or null), per the standard.
    status(unsafe { with_instance(c, FmiVersion::V2, func, f) })
}

/// Escape '%' so that an importer that treats the message as a printf format prints it verbatim.
fn escape_percent(s: &str) -> String {
    s.replace('%', "%%")
}

fn sink(functions: &fmi2CallbackFunctions, name: &str) -> Option<LogSink> {
    let logger = functions.logger?;
    let env = functions.componentEnvironment;
    let name = CString::new(name.replace('\0', " ")).unwrap_or_default();
    Some(Box::new(move |s: Status, category: &str, message: &str| {
        let cat = CString::new(category).unwrap_or_default();
        let msg = CString::new(escape_percent(&message.replace('\0', " "))).unwrap_or_default();
        // SAFETY: the importer's logger, called with valid NUL-terminated strings; the message has
        // its '%' escaped, so no variadic argument is read.
        unsafe { logger(env, name.as_ptr(), status(s), cat.as_ptr(), msg.as_ptr()) };
    }))
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetDebugLogging", |inst| {
            let names = c_strings(categories, nCategories, "categories")?;
            inst.set_debug_logging(loggingOn != 0, &names)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    _fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        // SAFETY: non-null, per the standard a valid callback struct; copied.
        let functions = unsafe { *functions };
        let name = if instanceName.is_null() {
            None
        } else {
            // SAFETY: NUL-terminated per the standard.
            unsafe { c_string(instanceName, "instanceName") }.ok()
        };
        let shown = name.clone().unwrap_or_else(|| "TendonJoint".into());
        let log_sink = sink(&functions, &shown);
        let fail = |e: FmuError| {
            if let Some(s) = &log_sink {
                s(
                    Status::Error,
                    "logStatusError",
                    &format!("fmi2Instantiate: {e}"),
                );
            }
            std::ptr::null_mut()
        };
        let Some(name) = name else {
            return fail(FmuError::null("instanceName"));
        };
        let interface = if fmuType == fmi2Type_fmi2CoSimulation {
            Interface::CoSimulation
        } else if fmuType == fmi2Type_fmi2ModelExchange {
            Interface::ModelExchange
        } else {
            return fail(FmuError::UnknownFmuType(fmuType));
        };
        // SAFETY: NUL-terminated per the standard, or null (refused).
        let guid = match unsafe { c_string(fmuGUID, "fmuGUID") } {
            Ok(g) => g,
            Err(e) => return fail(e),
        };
        let kind = match crate::ffi::model_of(&guid, "fmuGUID", interface) {
            Ok(k) => k,
            Err(e) => return fail(e),
        };
        let instantiation = Instantiation {
            name,
            version: FmiVersion::V2,
            interface,
            logging_on: loggingOn != 0,
            log_sink,
            event_mode_used: false,
        };
        crate::ffi::instantiate(kind, instantiation)
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    // SAFETY: per the standard, a component from fmi2Instantiate (or null), freed once.
    unsafe { crate::ffi::free(c, FmiVersion::V2) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetupExperiment", |inst| {
            inst.setup_experiment(
                (toleranceDefined != 0).then_some(tolerance),
                startTime,
                (stopTimeDefined != 0).then_some(stopTime),
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        run(c, "fmi2EnterInitializationMode", |inst| {
            inst.enter_initialization_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        run(c, "fmi2ExitInitializationMode", |inst| {
            inst.exit_initialization_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe { run(c, "fmi2Terminate", |inst| inst.terminate()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe { run(c, "fmi2Reset", |inst| inst.reset()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetReal", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            inst.get_real(vrs, out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetInteger", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            inst.no_variables_of_type("Integer", vrs)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetBoolean", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            let mut b = vec![false; nvr];
            inst.get_boolean(vrs, &mut b)?;
            for (o, x) in out.iter_mut().zip(b) {
                *o = x as fmi2Boolean;
            }
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetString", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            let ptrs = inst.get_string(vrs)?;
            out.copy_from_slice(&ptrs);
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetReal", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let values = slice(value, nvr, "value")?;
            inst.set_real(vrs, values)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetInteger", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            inst.no_variables_of_type("Integer", vrs)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetBoolean", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let values = slice(value, nvr, "value")?;
            let b: Vec<bool> = values.iter().map(|&x| x != 0).collect();
            inst.set_boolean(vrs, &b)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetString", |inst| {
            let vrs = slice(vr, nvr, "vr")?;
            let values = c_strings(value, nvr, "value")?;
            inst.set_string(vrs, &values)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe { run(c, "fmi2GetFMUstate", |inst| fmu_state::get(inst, FMUstate)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    unsafe { run(c, "fmi2SetFMUstate", |inst| fmu_state::set(inst, FMUstate)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2FreeFMUstate", |inst| {
            fmu_state::free(inst, FMUstate)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SerializedFMUstateSize", |_| {
            fmu_state::size(FMUstate, size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SerializeFMUstate", |_| {
            fmu_state::serialize(FMUstate, serializedState as *mut u8, size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2DeSerializeFMUstate", |inst| {
            fmu_state::deserialize(inst, serializedState as *const u8, size, FMUstate)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    _vUnknown_ref: *const fmi2ValueReference,
    _nUnknown: usize,
    _vKnown_ref: *const fmi2ValueReference,
    _nKnown: usize,
    _dvKnown: *const fmi2Real,
    _dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetDirectionalDerivative", |_| {
            Err(FmuError::Unsupported(
                "not supported (providesDirectionalDerivative = false in modelDescription.xml)",
            ))
        })
    }
}

// ---------------------------------------------------------------- model exchange

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterEventMode(c: fmi2Component) -> fmi2Status {
    unsafe { run(c, "fmi2EnterEventMode", |inst| inst.enter_event_mode()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2NewDiscreteStates(
    c: fmi2Component,
    fmi2eventInfo: *mut fmi2EventInfo,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2NewDiscreteStates", |inst| {
            if fmi2eventInfo.is_null() {
                return Err(FmuError::null("fmi2eventInfo"));
            }
            inst.update_discrete_states()?;
            write_out(fmi2eventInfo, fmi2EventInfo::default(), "fmi2eventInfo")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterContinuousTimeMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        run(c, "fmi2EnterContinuousTimeMode", |inst| {
            inst.enter_continuous_time_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CompletedIntegratorStep(
    c: fmi2Component,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
    enterEventMode: *mut fmi2Boolean,
    terminateSimulation: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2CompletedIntegratorStep", |inst| {
            if enterEventMode.is_null() || terminateSimulation.is_null() {
                return Err(FmuError::null("enterEventMode or terminateSimulation"));
            }
            inst.completed_integrator_step()?;
            write_out(enterEventMode, fmi2False as fmi2Boolean, "enterEventMode")?;
            write_out(
                terminateSimulation,
                fmi2False as fmi2Boolean,
                "terminateSimulation",
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetTime(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    unsafe { run(c, "fmi2SetTime", |inst| inst.set_time(time)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetContinuousStates(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetContinuousStates", |inst| {
            let x = slice(x, nx, "x")?;
            inst.set_continuous_states(x)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDerivatives(
    c: fmi2Component,
    derivatives: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetDerivatives", |inst| {
            let out = slice_mut(derivatives, nx, "derivatives")?;
            inst.get_derivatives(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetEventIndicators(
    c: fmi2Component,
    eventIndicators: *mut fmi2Real,
    ni: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetEventIndicators", |inst| {
            let out = slice_mut(eventIndicators, ni, "eventIndicators")?;
            inst.get_event_indicators(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetContinuousStates(
    c: fmi2Component,
    x: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetContinuousStates", |inst| {
            let out = slice_mut(x, nx, "x")?;
            inst.get_continuous_states(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetNominalsOfContinuousStates(
    c: fmi2Component,
    x_nominal: *mut fmi2Real,
    nx: usize,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetNominalsOfContinuousStates", |inst| {
            let out = slice_mut(x_nominal, nx, "x_nominal")?;
            inst.get_nominals(out)
        })
    }
}

// ---------------------------------------------------------------- co-simulation

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2SetRealInputDerivatives", |_| {
            Err(FmuError::Unsupported(
                "not supported (canInterpolateInputs = false): inputs are held over a step",
            ))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    _vr: *const fmi2ValueReference,
    _nvr: usize,
    _order: *const fmi2Integer,
    _value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetRealOutputDerivatives", |_| {
            Err(FmuError::Unsupported(
                "not supported (maxOutputDerivativeOrder = 0)",
            ))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2DoStep", |inst| {
            inst.do_step(currentCommunicationPoint, communicationStepSize)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe { run(c, "fmi2CancelStep", |_| Err(FmuError::NothingToCancel)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetStatus", |_| {
            let _ = value;
            Err(FmuError::NoStatus(s))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetRealStatus", |inst| {
            if s == fmi2StatusKind_fmi2LastSuccessfulTime {
                write_out(value, inst.time(), "value")
            } else {
                Err(FmuError::NotARealStatus(s))
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetIntegerStatus", |_| {
            Err(FmuError::NotAnIntegerStatus(s))
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        run(c, "fmi2GetBooleanStatus", |_| {
            if s == fmi2StatusKind_fmi2Terminated {
                // the FMU never asks to terminate
                write_out(value, fmi2False as fmi2Boolean, "value")
            } else {
                Err(FmuError::NotABooleanStatus(s))
            }
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    unsafe { run(c, "fmi2GetStringStatus", |_| Err(FmuError::NoStatus(s))) }
}

// ---------------------------------------------------------------- compile-time signature checks

// Each line fails to compile if the exported function does not have the header typedef's type.
const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: fmi2TerminateTYPE = Some(fmi2Terminate);
const _: fmi2ResetTYPE = Some(fmi2Reset);
const _: fmi2GetRealTYPE = Some(fmi2GetReal);
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: fmi2GetStringTYPE = Some(fmi2GetString);
const _: fmi2SetRealTYPE = Some(fmi2SetReal);
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: fmi2SetStringTYPE = Some(fmi2SetString);
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: fmi2EnterEventModeTYPE = Some(fmi2EnterEventMode);
const _: fmi2NewDiscreteStatesTYPE = Some(fmi2NewDiscreteStates);
const _: fmi2EnterContinuousTimeModeTYPE = Some(fmi2EnterContinuousTimeMode);
const _: fmi2CompletedIntegratorStepTYPE = Some(fmi2CompletedIntegratorStep);
const _: fmi2SetTimeTYPE = Some(fmi2SetTime);
const _: fmi2SetContinuousStatesTYPE = Some(fmi2SetContinuousStates);
const _: fmi2GetDerivativesTYPE = Some(fmi2GetDerivatives);
const _: fmi2GetEventIndicatorsTYPE = Some(fmi2GetEventIndicators);
const _: fmi2GetContinuousStatesTYPE = Some(fmi2GetContinuousStates);
const _: fmi2GetNominalsOfContinuousStatesTYPE = Some(fmi2GetNominalsOfContinuousStates);
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: fmi2DoStepTYPE = Some(fmi2DoStep);
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);

/// Number of exported FMI 2.0 functions (all of fmi2Functions.h).
pub const N_FUNCTIONS: usize = 44;
