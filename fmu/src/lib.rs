//! `TendonJoint`: the tendon-driven spherical joint ([`tendon_joint`]) as an FMU.
//!
//! One shared library exports every FMI 2.0 function (`fmi2*`, [`fmi2`]) and every FMI 3.0 function
//! (`fmi3*`, [`fmi3`]); both are thin wrappers over one model core, [`instance::Instance`]. Each
//! instance carries all its state; there are no globals (the variable table of
//! [`modeldescription`] is immutable), so instances can run in parallel threads.
//!
//! The same library also serves the controller and sensor models of [`modeldescription::ModelKind`]
//! (`TendonJointController`, `TendonJointServo`, `OpticalTracker`, co-simulation only, without FMU
//! state): the guid / instantiationToken given at instantiation selects the model's table, and
//! [`controllers::Core`] adapts its values to `tendon_joint::control`. `cargo xtask dist` packs the
//! library into each FMU under that FMU's model identifier.
//!
//! Every entry point runs inside `catch_unwind`: no panic crosses the FFI boundary. A caught panic
//! returns Fatal and poisons the instance (only free is then allowed).

// The library is named after the model identifier, as FMI requires.
#![allow(non_snake_case)]

pub mod controllers;
pub mod fmi2;
pub mod fmi3;
pub mod instance;
pub mod rig;
pub mod state_format;

use instance::{FmiVersion, FmuError, FmuResult, Instance, Status};
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// The message of a caught panic.
pub(crate) fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// A slice from an importer's pointer and length; a null pointer with n > 0 is an error.
///
/// # Safety
/// `ptr` must point to `n` valid elements when it is not null.
pub(crate) unsafe fn slice<'a, T>(ptr: *const T, n: usize, what: &str) -> FmuResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(FmuError::error(format!(
            "{what} is a null pointer (n = {n})"
        )));
    }
    // SAFETY: the caller (the importer, per the FMI standard) provides n elements.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// A mutable slice from an importer's pointer and length; a null pointer with n > 0 is an error.
///
/// # Safety
/// `ptr` must point to `n` writable elements when it is not null.
pub(crate) unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize, what: &str) -> FmuResult<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(FmuError::error(format!(
            "{what} is a null pointer (n = {n})"
        )));
    }
    // SAFETY: the caller (the importer, per the FMI standard) provides n elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// A C string from the importer; null is an error naming the argument.
///
/// # Safety
/// `ptr` must be null or a NUL-terminated string.
pub(crate) unsafe fn c_string(ptr: *const c_char, what: &str) -> FmuResult<String> {
    if ptr.is_null() {
        return Err(FmuError::error(format!("{what} is a null pointer")));
    }
    // SAFETY: non-null, NUL-terminated per the FMI standard.
    let s = unsafe { CStr::from_ptr(ptr) };
    Ok(s.to_string_lossy().into_owned())
}

/// Write through an importer's output pointer; null is an error naming the argument.
///
/// # Safety
/// `ptr` must be null or valid for writes.
pub(crate) unsafe fn write_out<T>(ptr: *mut T, value: T, what: &str) -> FmuResult {
    if ptr.is_null() {
        return Err(FmuError::error(format!("{what} is a null pointer")));
    }
    // SAFETY: non-null output argument per the FMI standard.
    unsafe { ptr.write(value) };
    Ok(())
}

/// Run `f` on the instance behind `ptr`: checks the pointer, the FMI version and the poison flag,
/// logs the call (category logCalls), catches panics, and logs an error naming the function and
/// the reason.
///
/// # Safety
/// `ptr` must be null or an instance pointer returned by this library's instantiate functions.
pub(crate) unsafe fn with_instance(
    ptr: *mut c_void,
    version: FmiVersion,
    func: &str,
    f: impl FnOnce(&mut Instance) -> FmuResult,
) -> Status {
    let outer = catch_unwind(AssertUnwindSafe(|| {
        if ptr.is_null() {
            return Status::Error;
        }
        let inst_ptr = ptr as *mut Instance;
        // SAFETY: per the contract above the pointer is one of ours (checked by its tag).
        let inst = unsafe { &mut *inst_ptr };
        if !inst.tag_ok() {
            return Status::Error;
        }
        if inst.version != version {
            inst.log_status(
                Status::Error,
                &format!(
                    "{func}: this instance was created through FMI {:?}",
                    inst.version
                ),
            );
            return Status::Error;
        }
        if inst.poisoned {
            inst.log_status(
                Status::Fatal,
                &format!("{func}: the instance failed fatally before; only free is allowed"),
            );
            return Status::Fatal;
        }
        if inst.logs(instance::category::CALLS) {
            inst.log(Status::Ok, instance::category::CALLS, func);
        }
        match catch_unwind(AssertUnwindSafe(|| f(&mut *inst))) {
            Ok(Ok(())) => Status::Ok,
            Ok(Err(e)) => {
                inst.log_status(e.status, &format!("{func}: {}", e.message));
                e.status
            }
            Err(payload) => {
                // SAFETY: the closure's borrow ended with the unwind.
                let inst = unsafe { &mut *inst_ptr };
                inst.poisoned = true;
                inst.log_status(
                    Status::Fatal,
                    &format!(
                        "{func}: internal error (panic): {}",
                        panic_message(&*payload)
                    ),
                );
                Status::Fatal
            }
        }
    }));
    outer.unwrap_or(Status::Fatal)
}

/// The model whose guid / instantiationToken is `token` (every model of
/// [`modeldescription::ModelKind`] is served by this one library), refusing an interface the
/// model does not offer.
pub(crate) fn model_for_token(
    token: &str,
    what: &str,
    interface: instance::Interface,
) -> Result<modeldescription::ModelKind, String> {
    let Some(t) = modeldescription::table_by_token(token) else {
        let known: Vec<String> = modeldescription::ModelKind::ALL
            .iter()
            .map(|k| {
                format!(
                    "{} {}",
                    k.identifier(),
                    modeldescription::table_of(*k).token()
                )
            })
            .collect();
        return Err(format!(
            "{what} {token} does not match this binary's guid/token of any model ({}) (modelDescription.xml from another build?)",
            known.join(", ")
        ));
    };
    let kind = t.kind();
    if interface == instance::Interface::ModelExchange && !kind.model_exchange() {
        return Err(format!(
            "{} is a co-simulation FMU only: it has no model-exchange interface",
            kind.identifier()
        ));
    }
    Ok(kind)
}

/// Re-exported for tests and tools: the variable table.
pub use modeldescription::table;

/// The FMU-state functions shared by both versions.
pub(crate) mod fmu_state {
    use crate::instance::{FmuError, FmuResult, Instance};
    use crate::state_format::{self, SavedState};
    use std::ffi::c_void;

    /// get(FMU)State: into `*state` (reused when it is one of ours, else newly allocated).
    ///
    /// # Safety
    /// `state` must be null or valid for reads and writes.
    pub unsafe fn get(inst: &mut Instance, state: *mut *mut c_void) -> FmuResult {
        inst.require_fmu_state()?;
        if state.is_null() {
            return Err(FmuError::error("FMUstate is a null pointer"));
        }
        let bytes = inst.snapshot_bytes()?;
        // SAFETY: non-null, and per the standard *state is null or a state we handed out.
        let existing = unsafe { *state };
        // SAFETY: as above.
        match unsafe { SavedState::from_ptr(existing) } {
            Some(s) => s.bytes = bytes,
            None if existing.is_null() => {
                // SAFETY: non-null output pointer.
                unsafe { *state = SavedState::into_raw(bytes) }
            }
            None => {
                return Err(FmuError::error(
                    "*FMUstate is neither null nor an FMU state of this FMU",
                ))
            }
        }
        Ok(())
    }

    /// set(FMU)State.
    ///
    /// # Safety
    /// `state` must be null or a state handed out by this library.
    pub unsafe fn set(inst: &mut Instance, state: *mut c_void) -> FmuResult {
        inst.require_fmu_state()?;
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }
            .ok_or_else(|| FmuError::error("FMUstate is null or not an FMU state of this FMU"))?;
        let bytes = s.bytes.clone();
        inst.restore_bytes(&bytes)
    }

    /// free(FMU)State: frees `*state` and sets it to null; a null `*state` is a no-op.
    ///
    /// # Safety
    /// `state` must be null or valid for reads and writes.
    pub unsafe fn free(state: *mut *mut c_void) -> FmuResult {
        if state.is_null() {
            return Err(FmuError::error("FMUstate is a null pointer"));
        }
        // SAFETY: non-null.
        let p = unsafe { *state };
        if p.is_null() {
            return Ok(());
        }
        // SAFETY: per the standard a state we handed out.
        if unsafe { SavedState::free(p) } {
            // SAFETY: non-null.
            unsafe { *state = std::ptr::null_mut() };
            Ok(())
        } else {
            Err(FmuError::error("*FMUstate is not an FMU state of this FMU"))
        }
    }

    /// serializedFMUstateSize.
    ///
    /// # Safety
    /// As for [`set`]; `size` null or writable.
    pub unsafe fn size(state: *mut c_void, size: *mut usize) -> FmuResult {
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }
            .ok_or_else(|| FmuError::error("FMUstate is null or not an FMU state of this FMU"))?;
        // SAFETY: checked for null inside.
        unsafe { crate::write_out(size, s.bytes.len(), "size") }
    }

    /// serializeFMUstate: the buffer must have exactly the size from [`size`] (or more).
    ///
    /// # Safety
    /// As for [`set`]; `out` must be null or valid for `size` bytes.
    pub unsafe fn serialize(state: *mut c_void, out: *mut u8, size: usize) -> FmuResult {
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }
            .ok_or_else(|| FmuError::error("FMUstate is null or not an FMU state of this FMU"))?;
        if size < s.bytes.len() {
            return Err(FmuError::error(format!(
                "size = {size} bytes is too small: the serialized state has {} bytes",
                s.bytes.len()
            )));
        }
        // SAFETY: checked for null, size >= len.
        let dst = unsafe { crate::slice_mut(out, s.bytes.len(), "serializedState") }?;
        dst.copy_from_slice(&s.bytes);
        Ok(())
    }

    /// deSerializeFMUstate: the buffer is checked completely (magic, version, length, checksum,
    /// model, fields) before a state object is made from it.
    ///
    /// # Safety
    /// `bytes` must be null or valid for `size` bytes; `state` null or valid for reads and writes.
    pub unsafe fn deserialize(
        inst: &mut Instance,
        bytes: *const u8,
        size: usize,
        state: *mut *mut c_void,
    ) -> FmuResult {
        inst.require_fmu_state()?;
        if state.is_null() {
            return Err(FmuError::error("FMUstate is a null pointer"));
        }
        if bytes.is_null() {
            return Err(FmuError::error("serializedState is a null pointer"));
        }
        // SAFETY: non-null, size bytes per the standard.
        let b = unsafe { crate::slice(bytes, size, "serializedState") }?;
        state_format::decode(b, inst.table().token())
            .map_err(|e| FmuError::error(format!("the serialized FMU state is refused: {e}")))?;
        // SAFETY: non-null.
        let existing = unsafe { *state };
        // SAFETY: per the standard null or a state we handed out.
        match unsafe { SavedState::from_ptr(existing) } {
            Some(s) => s.bytes = b.to_vec(),
            // SAFETY: non-null output pointer.
            None => unsafe { *state = SavedState::into_raw(b.to_vec()) },
        }
        Ok(())
    }
}
