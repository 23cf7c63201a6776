//! FMI 3.0: every function of `fmi3Functions.h`, each a thin wrapper over [`Fmu`]: C arguments
//! in, one call, a status out.
//!
//! Types and function typedefs come from the fmi-sys bindgen bindings; the `const _` lines at the
//! end tie each exported function to its header typedef at compile time. Functions of features
//! this FMU does not have (clocks, scheduled execution, directional derivatives, variable types
//! other than Float64 and Boolean) exist, return fmi3Error and log why.

#![allow(non_snake_case)]
#![allow(clippy::missing_safety_doc)]

use crate::error::{FmuError, FmuResult};
use crate::ffi::{c_string, c_strings, fmu_state, slice, slice_mut, with_instance, write_out};
use crate::instance::{Fmu, Instantiation};
use crate::log::LogSink;
use crate::status::{FmiVersion, Interface, Status};
use fmi_sys::fmi3::*;
use std::ffi::{c_char, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

fn status(s: Status) -> fmi3Status {
    match s {
        Status::Ok => fmi3Status_fmi3OK,
        Status::Warning => fmi3Status_fmi3Warning,
        Status::Discard => fmi3Status_fmi3Discard,
        Status::Error => fmi3Status_fmi3Error,
        Status::Fatal => fmi3Status_fmi3Fatal,
    }
}

unsafe fn run(
    instance: fmi3Instance,
    func: &str,
    f: impl FnOnce(&mut dyn Fmu) -> FmuResult,
) -> fmi3Status {
    // SAFETY: instance is an fmi3Instance from our instantiate functions (or null), per the standard.
    status(unsafe { with_instance(instance, FmiVersion::V3, func, f) })
}

fn sink(env: fmi3InstanceEnvironment, log: fmi3LogMessageCallback) -> Option<LogSink> {
    let log = log?;
    Some(Box::new(move |s: Status, category: &str, message: &str| {
        let cat = CString::new(category).unwrap_or_default();
        let msg = CString::new(message.replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer's callback with valid NUL-terminated strings.
        unsafe { log(env, status(s), cat.as_ptr(), msg.as_ptr()) };
    }))
}

/// The common part of the instantiate functions.
#[allow(clippy::too_many_arguments)]
unsafe fn instantiate(
    func: &str,
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    loggingOn: bool,
    interface: Interface,
    event_mode_used: bool,
    env: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let log_sink = sink(env, logMessage);
        let fail = |e: FmuError| {
            if let Some(s) = &log_sink {
                s(Status::Error, "logStatusError", &format!("{func}: {e}"));
            }
            std::ptr::null_mut()
        };
        if event_mode_used {
            // FMI 3.0, fmi3InstantiateCoSimulation: eventModeUsed may be true only where the
            // modelDescription says hasEventMode = true, which ours does not
            return fail(FmuError::EventModeNotDeclared);
        }
        // SAFETY: NUL-terminated per the standard, or null (refused).
        let name = match unsafe { c_string(instanceName, "instanceName") } {
            Ok(n) => n,
            Err(e) => return fail(e),
        };
        // SAFETY: as above.
        let token = match unsafe { c_string(instantiationToken, "instantiationToken") } {
            Ok(t) => t,
            Err(e) => return fail(e),
        };
        let kind = match crate::ffi::model_of(&token, "instantiationToken", interface) {
            Ok(k) => k,
            Err(e) => return fail(e),
        };
        let instantiation = Instantiation {
            name,
            version: FmiVersion::V3,
            interface,
            logging_on: loggingOn,
            log_sink,
            event_mode_used,
        };
        crate::ffi::instantiate(kind, instantiation)
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetDebugLogging", |inst| {
            let names = c_strings(categories, nCategories, "categories")?;
            inst.set_debug_logging(loggingOn, &names)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    unsafe {
        instantiate(
            "fmi3InstantiateModelExchange",
            instanceName,
            instantiationToken,
            loggingOn,
            Interface::ModelExchange,
            false,
            instanceEnvironment,
            logMessage,
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    _earlyReturnAllowed: fmi3Boolean,
    _requiredIntermediateVariables: *const fmi3ValueReference,
    _nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _intermediateUpdate: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    unsafe {
        instantiate(
            "fmi3InstantiateCoSimulation",
            instanceName,
            instantiationToken,
            loggingOn,
            Interface::CoSimulation,
            eventModeUsed,
            instanceEnvironment,
            logMessage,
        )
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    _instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _clockUpdate: fmi3ClockUpdateCallback,
    _lockPreemption: fmi3LockPreemptionCallback,
    _unlockPreemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(s) = sink(instanceEnvironment, logMessage) {
            s(
                Status::Error,
                "logStatusError",
                "fmi3InstantiateScheduledExecution: TendonJoint has no ScheduledExecution interface",
            );
        }
    }));
    std::ptr::null_mut()
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    // SAFETY: per the standard, an instance from our instantiate functions (or null), freed once.
    unsafe { crate::ffi::free(instance, FmiVersion::V3) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    toleranceDefined: fmi3Boolean,
    tolerance: fmi3Float64,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3EnterInitializationMode", |inst| {
            inst.setup_experiment(
                toleranceDefined.then_some(tolerance),
                startTime,
                stopTimeDefined.then_some(stopTime),
            )?;
            inst.enter_initialization_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3ExitInitializationMode", |inst| {
            inst.exit_initialization_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterEventMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3EnterEventMode", |inst| {
            inst.enter_event_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    unsafe { run(instance, "fmi3Terminate", |inst| inst.terminate()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    unsafe { run(instance, "fmi3Reset", |inst| inst.reset()) }
}

fn check_n_values(n_vr: usize, n_values: usize) -> FmuResult {
    if n_vr == n_values {
        Ok(())
    } else {
        Err(FmuError::NValues { n_values, n_vr })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetFloat64", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            let out = slice_mut(values, nValues, "values")?;
            inst.get_real(vrs, out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetFloat64", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            let v = slice(values, nValues, "values")?;
            inst.set_real(vrs, v)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetBoolean", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            let out = slice_mut(values, nValues, "values")?;
            inst.get_boolean(vrs, out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetBoolean(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Boolean,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetBoolean", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            // read as bytes: a C bool other than 0/1 must not become an invalid Rust bool
            let raw = slice(values as *const u8, nValues, "values")?;
            let b: Vec<bool> = raw.iter().map(|&x| x != 0).collect();
            inst.set_boolean(vrs, &b)
        })
    }
}

/// Get/set functions of variable types TendonJoint has none of.
macro_rules! no_variables {
    ($get:ident, $set:ident, $ty:ty, $label:expr) => {
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *mut $ty,
            _nValues: usize,
        ) -> fmi3Status {
            unsafe {
                run(instance, stringify!($get), |inst| {
                    let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
                    inst.no_variables_of_type($label, vrs)
                })
            }
        }

        #[no_mangle]
        pub unsafe extern "C" fn $set(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            _values: *const $ty,
            _nValues: usize,
        ) -> fmi3Status {
            unsafe {
                run(instance, stringify!($set), |inst| {
                    let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
                    inst.no_variables_of_type($label, vrs)
                })
            }
        }
    };
}

no_variables!(fmi3GetFloat32, fmi3SetFloat32, fmi3Float32, "Float32");
no_variables!(fmi3GetInt8, fmi3SetInt8, fmi3Int8, "Int8");
no_variables!(fmi3GetUInt8, fmi3SetUInt8, fmi3UInt8, "UInt8");
no_variables!(fmi3GetInt16, fmi3SetInt16, fmi3Int16, "Int16");
no_variables!(fmi3GetUInt16, fmi3SetUInt16, fmi3UInt16, "UInt16");
no_variables!(fmi3GetInt32, fmi3SetInt32, fmi3Int32, "Int32");
no_variables!(fmi3GetUInt32, fmi3SetUInt32, fmi3UInt32, "UInt32");
no_variables!(fmi3GetInt64, fmi3SetInt64, fmi3Int64, "Int64");
no_variables!(fmi3GetUInt64, fmi3SetUInt64, fmi3UInt64, "UInt64");

#[no_mangle]
pub unsafe extern "C" fn fmi3GetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3String,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetString", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            let out = slice_mut(values, nValues, "values")?;
            let ptrs = inst.get_string(vrs)?;
            out.copy_from_slice(&ptrs);
            Ok(())
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetString(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3String,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetString", |inst| {
            check_n_values(nValueReferences, nValues)?;
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            let strings = c_strings(values, nValues, "values")?;
            inst.set_string(vrs, &strings)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _valueSizes: *mut usize,
    _values: *mut fmi3Binary,
    _nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetBinary", |inst| {
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            inst.no_variables_of_type("Binary", vrs)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _valueSizes: *const usize,
    _values: *const fmi3Binary,
    _nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetBinary", |inst| {
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            inst.no_variables_of_type("Binary", vrs)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _values: *mut fmi3Clock,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetClock", |inst| {
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            inst.no_variables_of_type("Clock", vrs)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetClock(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    _values: *const fmi3Clock,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetClock", |inst| {
            let vrs = slice(valueReferences, nValueReferences, "valueReferences")?;
            inst.no_variables_of_type("Clock", vrs)
        })
    }
}

/// A function of a capability the FMU does not declare.
macro_rules! unsupported {
    ($what:literal) => {
        Err(FmuError::Unsupported(concat!("not supported: ", $what)))
    };
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfVariableDependencies(
    instance: fmi3Instance,
    _valueReference: fmi3ValueReference,
    _nDependencies: *mut usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetNumberOfVariableDependencies", |_| {
            unsupported!("providesPerElementDependencies = false; the dependencies are in modelDescription.xml")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetVariableDependencies(
    instance: fmi3Instance,
    _dependent: fmi3ValueReference,
    _elementIndicesOfDependent: *mut usize,
    _independents: *mut fmi3ValueReference,
    _elementIndicesOfIndependents: *mut usize,
    _dependencyKinds: *mut fmi3DependencyKind,
    _nDependencies: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetVariableDependencies", |_| {
            unsupported!("providesPerElementDependencies = false; the dependencies are in modelDescription.xml")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetFMUState", |inst| {
            fmu_state::get(inst, FMUState)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetFMUState", |inst| {
            fmu_state::set(inst, FMUState)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3FreeFMUState", |inst| {
            fmu_state::free(inst, FMUState)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SerializedFMUStateSize", |_| {
            fmu_state::size(FMUState, size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    serializedState: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SerializeFMUState", |_| {
            fmu_state::serialize(FMUState, serializedState, size)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serializedState: *const fmi3Byte,
    size: usize,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3DeserializeFMUState", |inst| {
            fmu_state::deserialize(inst, serializedState, size, FMUState)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
    instance: fmi3Instance,
    _unknowns: *const fmi3ValueReference,
    _nUnknowns: usize,
    _knowns: *const fmi3ValueReference,
    _nKnowns: usize,
    _seed: *const fmi3Float64,
    _nSeed: usize,
    _sensitivity: *mut fmi3Float64,
    _nSensitivity: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetDirectionalDerivative", |_| {
            unsupported!("providesDirectionalDerivatives = false")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetAdjointDerivative(
    instance: fmi3Instance,
    _unknowns: *const fmi3ValueReference,
    _nUnknowns: usize,
    _knowns: *const fmi3ValueReference,
    _nKnowns: usize,
    _seed: *const fmi3Float64,
    _nSeed: usize,
    _sensitivity: *mut fmi3Float64,
    _nSensitivity: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetAdjointDerivative", |_| {
            unsupported!("providesAdjointDerivatives = false")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3EnterConfigurationMode", |_| {
            unsupported!("TendonJoint has no structural parameters")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ExitConfigurationMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3ExitConfigurationMode", |_| {
            unsupported!("TendonJoint has no structural parameters")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalDecimal(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _intervals: *mut fmi3Float64,
    _qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetIntervalDecimal", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetIntervalFraction(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _counters: *mut fmi3UInt64,
    _resolutions: *mut fmi3UInt64,
    _qualifiers: *mut fmi3IntervalQualifier,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetIntervalFraction", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftDecimal(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _shifts: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetShiftDecimal", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetShiftFraction(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _counters: *mut fmi3UInt64,
    _resolutions: *mut fmi3UInt64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetShiftFraction", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalDecimal(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _intervals: *const fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetIntervalDecimal", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetIntervalFraction(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _counters: *const fmi3UInt64,
    _resolutions: *const fmi3UInt64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetIntervalFraction", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftDecimal(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _shifts: *const fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetShiftDecimal", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetShiftFraction(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _counters: *const fmi3UInt64,
    _resolutions: *const fmi3UInt64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetShiftFraction", |_| {
            unsupported!("TendonJoint has no clocks")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EvaluateDiscreteStates(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3EvaluateDiscreteStates", |_| {
            unsupported!(
                "providesEvaluateDiscreteStates = false (TendonJoint has no discrete states)"
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3UpdateDiscreteStates(
    instance: fmi3Instance,
    discreteStatesNeedUpdate: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    nominalsOfContinuousStatesChanged: *mut fmi3Boolean,
    valuesOfContinuousStatesChanged: *mut fmi3Boolean,
    nextEventTimeDefined: *mut fmi3Boolean,
    nextEventTime: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3UpdateDiscreteStates", |inst| {
            for (p, n) in [
                (discreteStatesNeedUpdate, "discreteStatesNeedUpdate"),
                (terminateSimulation, "terminateSimulation"),
                (
                    nominalsOfContinuousStatesChanged,
                    "nominalsOfContinuousStatesChanged",
                ),
                (
                    valuesOfContinuousStatesChanged,
                    "valuesOfContinuousStatesChanged",
                ),
                (nextEventTimeDefined, "nextEventTimeDefined"),
            ] {
                if p.is_null() {
                    return Err(FmuError::null(n));
                }
            }
            if nextEventTime.is_null() {
                return Err(FmuError::null("nextEventTime"));
            }
            inst.update_discrete_states()?;
            for p in [
                discreteStatesNeedUpdate,
                terminateSimulation,
                nominalsOfContinuousStatesChanged,
                valuesOfContinuousStatesChanged,
                nextEventTimeDefined,
            ] {
                write_out(p, false, "flag")?;
            }
            write_out(nextEventTime, 0.0, "nextEventTime")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterContinuousTimeMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        run(instance, "fmi3EnterContinuousTimeMode", |inst| {
            inst.enter_continuous_time_mode()
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3CompletedIntegratorStep(
    instance: fmi3Instance,
    _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    enterEventMode: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3CompletedIntegratorStep", |inst| {
            if enterEventMode.is_null() || terminateSimulation.is_null() {
                return Err(FmuError::null("enterEventMode or terminateSimulation"));
            }
            inst.completed_integrator_step()?;
            write_out(enterEventMode, false, "enterEventMode")?;
            write_out(terminateSimulation, false, "terminateSimulation")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetTime(instance: fmi3Instance, time: fmi3Float64) -> fmi3Status {
    unsafe { run(instance, "fmi3SetTime", |inst| inst.set_time(time)) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3SetContinuousStates(
    instance: fmi3Instance,
    continuousStates: *const fmi3Float64,
    nContinuousStates: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3SetContinuousStates", |inst| {
            let x = slice(continuousStates, nContinuousStates, "continuousStates")?;
            inst.set_continuous_states(x)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStateDerivatives(
    instance: fmi3Instance,
    derivatives: *mut fmi3Float64,
    nContinuousStates: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetContinuousStateDerivatives", |inst| {
            let out = slice_mut(derivatives, nContinuousStates, "derivatives")?;
            inst.get_derivatives(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetEventIndicators(
    instance: fmi3Instance,
    eventIndicators: *mut fmi3Float64,
    nEventIndicators: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetEventIndicators", |inst| {
            let out = slice_mut(eventIndicators, nEventIndicators, "eventIndicators")?;
            inst.get_event_indicators(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetContinuousStates(
    instance: fmi3Instance,
    continuousStates: *mut fmi3Float64,
    nContinuousStates: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetContinuousStates", |inst| {
            let out = slice_mut(continuousStates, nContinuousStates, "continuousStates")?;
            inst.get_continuous_states(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetNominalsOfContinuousStates(
    instance: fmi3Instance,
    nominals: *mut fmi3Float64,
    nContinuousStates: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetNominalsOfContinuousStates", |inst| {
            let out = slice_mut(nominals, nContinuousStates, "nominals")?;
            inst.get_nominals(out)
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfEventIndicators(
    instance: fmi3Instance,
    nEventIndicators: *mut usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetNumberOfEventIndicators", |inst| {
            write_out(
                nEventIndicators,
                inst.n_event_indicators(),
                "nEventIndicators",
            )
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetNumberOfContinuousStates(
    instance: fmi3Instance,
    nContinuousStates: *mut usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetNumberOfContinuousStates", |inst| {
            write_out(nContinuousStates, inst.n_states(), "nContinuousStates")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3EnterStepMode(instance: fmi3Instance) -> fmi3Status {
    unsafe { run(instance, "fmi3EnterStepMode", |inst| inst.enter_step_mode()) }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3GetOutputDerivatives(
    instance: fmi3Instance,
    _valueReferences: *const fmi3ValueReference,
    _nValueReferences: usize,
    _orders: *const fmi3Int32,
    _values: *mut fmi3Float64,
    _nValues: usize,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3GetOutputDerivatives", |_| {
            unsupported!("maxOutputDerivativeOrder = 0")
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    currentCommunicationPoint: fmi3Float64,
    communicationStepSize: fmi3Float64,
    _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3DoStep", |inst| {
            if eventHandlingNeeded.is_null()
                || terminateSimulation.is_null()
                || earlyReturn.is_null()
                || lastSuccessfulTime.is_null()
            {
                return Err(FmuError::null(
                    "eventHandlingNeeded, terminateSimulation, earlyReturn or lastSuccessfulTime",
                ));
            }
            let r = inst.do_step(currentCommunicationPoint, communicationStepSize);
            write_out(eventHandlingNeeded, false, "eventHandlingNeeded")?;
            write_out(terminateSimulation, false, "terminateSimulation")?;
            write_out(earlyReturn, false, "earlyReturn")?;
            write_out(lastSuccessfulTime, inst.time(), "lastSuccessfulTime")?;
            r
        })
    }
}

#[no_mangle]
pub unsafe extern "C" fn fmi3ActivateModelPartition(
    instance: fmi3Instance,
    _clockReference: fmi3ValueReference,
    _activationTime: fmi3Float64,
) -> fmi3Status {
    unsafe {
        run(instance, "fmi3ActivateModelPartition", |_| {
            unsupported!("TendonJoint has no ScheduledExecution interface")
        })
    }
}

// ---------------------------------------------------------------- compile-time signature checks
// Each line fails to compile if the exported function does not have the header typedef's type.

const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);
const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);
const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);
const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);
const _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);
const _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);
const _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);
const _: fmi3ExitInitializationModeTYPE = Some(fmi3ExitInitializationMode);
const _: fmi3EnterEventModeTYPE = Some(fmi3EnterEventMode);
const _: fmi3TerminateTYPE = Some(fmi3Terminate);
const _: fmi3ResetTYPE = Some(fmi3Reset);
const _: fmi3GetFloat32TYPE = Some(fmi3GetFloat32);
const _: fmi3GetFloat64TYPE = Some(fmi3GetFloat64);
const _: fmi3GetInt8TYPE = Some(fmi3GetInt8);
const _: fmi3GetUInt8TYPE = Some(fmi3GetUInt8);
const _: fmi3GetInt16TYPE = Some(fmi3GetInt16);
const _: fmi3GetUInt16TYPE = Some(fmi3GetUInt16);
const _: fmi3GetInt32TYPE = Some(fmi3GetInt32);
const _: fmi3GetUInt32TYPE = Some(fmi3GetUInt32);
const _: fmi3GetInt64TYPE = Some(fmi3GetInt64);
const _: fmi3GetUInt64TYPE = Some(fmi3GetUInt64);
const _: fmi3GetBooleanTYPE = Some(fmi3GetBoolean);
const _: fmi3GetStringTYPE = Some(fmi3GetString);
const _: fmi3GetBinaryTYPE = Some(fmi3GetBinary);
const _: fmi3GetClockTYPE = Some(fmi3GetClock);
const _: fmi3SetFloat32TYPE = Some(fmi3SetFloat32);
const _: fmi3SetFloat64TYPE = Some(fmi3SetFloat64);
const _: fmi3SetInt8TYPE = Some(fmi3SetInt8);
const _: fmi3SetUInt8TYPE = Some(fmi3SetUInt8);
const _: fmi3SetInt16TYPE = Some(fmi3SetInt16);
const _: fmi3SetUInt16TYPE = Some(fmi3SetUInt16);
const _: fmi3SetInt32TYPE = Some(fmi3SetInt32);
const _: fmi3SetUInt32TYPE = Some(fmi3SetUInt32);
const _: fmi3SetInt64TYPE = Some(fmi3SetInt64);
const _: fmi3SetUInt64TYPE = Some(fmi3SetUInt64);
const _: fmi3SetBooleanTYPE = Some(fmi3SetBoolean);
const _: fmi3SetStringTYPE = Some(fmi3SetString);
const _: fmi3SetBinaryTYPE = Some(fmi3SetBinary);
const _: fmi3SetClockTYPE = Some(fmi3SetClock);
const _: fmi3GetNumberOfVariableDependenciesTYPE = Some(fmi3GetNumberOfVariableDependencies);
const _: fmi3GetVariableDependenciesTYPE = Some(fmi3GetVariableDependencies);
const _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);
const _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);
const _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);
const _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);
const _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);
const _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);
const _: fmi3GetDirectionalDerivativeTYPE = Some(fmi3GetDirectionalDerivative);
const _: fmi3GetAdjointDerivativeTYPE = Some(fmi3GetAdjointDerivative);
const _: fmi3EnterConfigurationModeTYPE = Some(fmi3EnterConfigurationMode);
const _: fmi3ExitConfigurationModeTYPE = Some(fmi3ExitConfigurationMode);
const _: fmi3GetIntervalDecimalTYPE = Some(fmi3GetIntervalDecimal);
const _: fmi3GetIntervalFractionTYPE = Some(fmi3GetIntervalFraction);
const _: fmi3GetShiftDecimalTYPE = Some(fmi3GetShiftDecimal);
const _: fmi3GetShiftFractionTYPE = Some(fmi3GetShiftFraction);
const _: fmi3SetIntervalDecimalTYPE = Some(fmi3SetIntervalDecimal);
const _: fmi3SetIntervalFractionTYPE = Some(fmi3SetIntervalFraction);
const _: fmi3SetShiftDecimalTYPE = Some(fmi3SetShiftDecimal);
const _: fmi3SetShiftFractionTYPE = Some(fmi3SetShiftFraction);
const _: fmi3EvaluateDiscreteStatesTYPE = Some(fmi3EvaluateDiscreteStates);
const _: fmi3UpdateDiscreteStatesTYPE = Some(fmi3UpdateDiscreteStates);
const _: fmi3EnterContinuousTimeModeTYPE = Some(fmi3EnterContinuousTimeMode);
const _: fmi3CompletedIntegratorStepTYPE = Some(fmi3CompletedIntegratorStep);
const _: fmi3SetTimeTYPE = Some(fmi3SetTime);
const _: fmi3SetContinuousStatesTYPE = Some(fmi3SetContinuousStates);
const _: fmi3GetContinuousStateDerivativesTYPE = Some(fmi3GetContinuousStateDerivatives);
const _: fmi3GetEventIndicatorsTYPE = Some(fmi3GetEventIndicators);
const _: fmi3GetContinuousStatesTYPE = Some(fmi3GetContinuousStates);
const _: fmi3GetNominalsOfContinuousStatesTYPE = Some(fmi3GetNominalsOfContinuousStates);
const _: fmi3GetNumberOfEventIndicatorsTYPE = Some(fmi3GetNumberOfEventIndicators);
const _: fmi3GetNumberOfContinuousStatesTYPE = Some(fmi3GetNumberOfContinuousStates);
const _: fmi3EnterStepModeTYPE = Some(fmi3EnterStepMode);
const _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);
const _: fmi3DoStepTYPE = Some(fmi3DoStep);
const _: fmi3ActivateModelPartitionTYPE = Some(fmi3ActivateModelPartition);
