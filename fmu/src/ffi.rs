//! The C boundary shared by [`crate::fmi2`] and [`crate::fmi3`]: the instance behind the
//! importer's opaque pointer, the checks on incoming pointers, and the FMU-state objects.
//!
//! An instance is handed out as a pointer to a [`Handle`]: a tag (to catch pointers that are not
//! ours) and the instance of its model behind the object-safe [`Fmu`]. Every entry point runs
//! inside `catch_unwind`: no panic crosses the FFI boundary. A caught panic returns Fatal and
//! poisons the instance (only free is then allowed).

use crate::error::{FmuError, FmuResult};
use crate::instance::{Fmu, Instance, Instantiation};
use crate::log::category;
use crate::models::{Controller, Plant, Servo, Tracker};
use crate::status::{FmiVersion, Interface, Status};
use modeldescription::{table_by_token, table_of, ModelKind};
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Tag in front of every instance, to catch pointers that are not ours (a cheap, partial check).
const INSTANCE_TAG: u64 = 0x5445_4e44_4f4e_4a54; // "TENDONJT"

/// What an instance pointer points to.
pub struct Handle {
    tag: u64,
    fmu: Box<dyn Fmu>,
}

/// Makes an instance of one model.
type Make = fn(Instantiation) -> Box<dyn Fmu>;

/// The model each kind is served by.
const MODELS: [(ModelKind, Make); 4] = [
    (ModelKind::Plant, |i| Box::new(Instance::<Plant>::new(i))),
    (ModelKind::Controller, |i| {
        Box::new(Instance::<Controller>::new(i))
    }),
    (ModelKind::Servo, |i| Box::new(Instance::<Servo>::new(i))),
    (ModelKind::Tracker, |i| {
        Box::new(Instance::<Tracker>::new(i))
    }),
];

/// The model whose guid / instantiationToken is `token` (every model of [`ModelKind`] is served
/// by this one library), refusing an interface the model does not offer. `what` names the token
/// argument.
pub fn model_of(token: &str, what: &'static str, interface: Interface) -> FmuResult<ModelKind> {
    let Some(t) = table_by_token(token) else {
        let known: Vec<String> = ModelKind::ALL
            .iter()
            .map(|k| format!("{} {}", k.identifier(), table_of(*k).token()))
            .collect();
        return Err(FmuError::UnknownToken {
            what,
            token: token.to_string(),
            known: known.join(", "),
        });
    };
    let kind = t.kind();
    if interface == Interface::ModelExchange && !kind.model_exchange() {
        return Err(FmuError::NoModelExchange {
            model: kind.identifier(),
        });
    }
    Ok(kind)
}

/// A new instance of a model, as a pointer for the importer.
pub fn instantiate(kind: ModelKind, i: Instantiation) -> *mut c_void {
    let (_, make) = MODELS
        .iter()
        .find(|(k, _)| *k == kind)
        .expect("every kind has a model");
    let handle = Handle {
        tag: INSTANCE_TAG,
        fmu: make(i),
    };
    Box::into_raw(Box::new(handle)) as *mut c_void
}

/// The handle behind `ptr` if it is one of ours of this FMI version.
///
/// # Safety
/// `ptr` must be null or an instance pointer returned by [`instantiate`] and not yet freed.
unsafe fn handle<'a>(ptr: *mut c_void) -> Option<&'a mut Handle> {
    if ptr.is_null() {
        return None;
    }
    // SAFETY: per the contract above the pointer is one of ours (checked by its tag).
    let h = unsafe { &mut *(ptr as *mut Handle) };
    (h.tag == INSTANCE_TAG).then_some(h)
}

/// freeInstance: a null pointer, a foreign one or one of the other FMI version is left alone.
///
/// # Safety
/// `ptr` must be null or an instance pointer returned by [`instantiate`] and not yet freed; it
/// must not be used afterwards.
pub unsafe fn free(ptr: *mut c_void, version: FmiVersion) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: per the contract above.
        let Some(h) = (unsafe { handle(ptr) }) else {
            return;
        };
        if h.fmu.version() != version {
            return;
        }
        h.tag = 0;
        // SAFETY: allocated by `instantiate` as a Box<Handle>.
        drop(unsafe { Box::from_raw(ptr as *mut Handle) });
    }));
}

/// The message of a caught panic.
fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// Run `f` on the instance behind `ptr`: checks the pointer, the FMI version and the poison flag,
/// logs the call (category logCalls), catches panics, and logs an error naming the function and
/// the reason.
///
/// # Safety
/// `ptr` must be null or an instance pointer returned by [`instantiate`].
pub unsafe fn with_instance(
    ptr: *mut c_void,
    version: FmiVersion,
    func: &str,
    f: impl FnOnce(&mut dyn Fmu) -> FmuResult,
) -> Status {
    let outer = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: per the contract above.
        let Some(h) = (unsafe { handle(ptr) }) else {
            return Status::Error;
        };
        let inst = h.fmu.as_mut();
        if inst.version() != version {
            let e = FmuError::WrongVersion(inst.version());
            inst.logger().status(e.status(), &format!("{func}: {e}"));
            return e.status();
        }
        if inst.poisoned() {
            inst.logger().status(
                Status::Fatal,
                &format!("{func}: the instance failed fatally before; only free is allowed"),
            );
            return Status::Fatal;
        }
        if inst.logger().logs(category::CALLS) {
            inst.logger().log(Status::Ok, category::CALLS, func);
        }
        match catch_unwind(AssertUnwindSafe(|| f(&mut *inst))) {
            Ok(Ok(())) => Status::Ok,
            Ok(Err(e)) => {
                inst.logger().status(e.status(), &format!("{func}: {e}"));
                e.status()
            }
            Err(payload) => {
                inst.poison();
                inst.logger().status(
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

/// A slice from an importer's pointer and length; a null pointer with n > 0 is an error.
///
/// # Safety
/// `ptr` must point to `n` valid elements when it is not null.
pub unsafe fn slice<'a, T>(ptr: *const T, n: usize, what: &str) -> FmuResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(FmuError::NullArray {
            what: what.to_string(),
            n,
        });
    }
    // SAFETY: the caller (the importer, per the FMI standard) provides n elements.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// A mutable slice from an importer's pointer and length; a null pointer with n > 0 is an error.
///
/// # Safety
/// `ptr` must point to `n` writable elements when it is not null.
pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize, what: &str) -> FmuResult<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if ptr.is_null() {
        return Err(FmuError::NullArray {
            what: what.to_string(),
            n,
        });
    }
    // SAFETY: the caller (the importer, per the FMI standard) provides n elements.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// A C string from the importer; null is an error naming the argument.
///
/// # Safety
/// `ptr` must be null or a NUL-terminated string.
pub unsafe fn c_string(ptr: *const c_char, what: &str) -> FmuResult<String> {
    if ptr.is_null() {
        return Err(FmuError::null(what));
    }
    // SAFETY: non-null, NUL-terminated per the FMI standard.
    let s = unsafe { CStr::from_ptr(ptr) };
    Ok(s.to_string_lossy().into_owned())
}

/// C strings from the importer (an array of `n`); null entries are errors naming `what[k]`.
///
/// # Safety
/// As for [`slice()`] and [`c_string`].
pub unsafe fn c_strings(ptr: *const *const c_char, n: usize, what: &str) -> FmuResult<Vec<String>> {
    // SAFETY: per the contract above.
    let ptrs = unsafe { slice(ptr, n, what) }?;
    ptrs.iter()
        .enumerate()
        // SAFETY: per the contract above.
        .map(|(k, &p)| unsafe { c_string(p, &format!("{what}[{k}]")) })
        .collect()
}

/// Write through an importer's output pointer; null is an error naming the argument.
///
/// # Safety
/// `ptr` must be null or valid for writes.
pub unsafe fn write_out<T>(ptr: *mut T, value: T, what: &str) -> FmuResult {
    if ptr.is_null() {
        return Err(FmuError::null(what));
    }
    // SAFETY: non-null output argument per the FMI standard.
    unsafe { ptr.write(value) };
    Ok(())
}

/// The FMU-state functions shared by both versions.
pub mod fmu_state {
    use super::{slice, slice_mut, write_out};
    use crate::error::{FmuError, FmuResult};
    use crate::instance::Fmu;
    use crate::state_format::{FreeRefused, SavedState};
    use std::ffi::c_void;

    /// get(FMU)State: into `*state` (reused when this instance handed it out, newly allocated when
    /// it is null; a state of another instance is refused and left as it is).
    ///
    /// # Safety
    /// `state` must be null or valid for reads and writes.
    pub unsafe fn get(inst: &mut dyn Fmu, state: *mut *mut c_void) -> FmuResult {
        inst.require_fmu_state()?;
        if state.is_null() {
            return Err(FmuError::null("FMUstate"));
        }
        let bytes = inst.snapshot_bytes()?;
        // SAFETY: non-null, and per the standard *state is null or a state we handed out.
        let existing = unsafe { *state };
        // SAFETY: as above.
        match unsafe { SavedState::from_ptr(existing) } {
            Some(s) if inst.saved_states().owns(s) => s.bytes = bytes,
            Some(_) => return Err(FmuError::StateOfAnotherInstance),
            None if existing.is_null() => {
                // SAFETY: non-null output pointer.
                unsafe { *state = inst.saved_states().hand_out(bytes) }
            }
            None => return Err(FmuError::ForeignStateOut),
        }
        Ok(())
    }

    /// set(FMU)State.
    ///
    /// # Safety
    /// `state` must be null or a state handed out by this library.
    pub unsafe fn set(inst: &mut dyn Fmu, state: *mut c_void) -> FmuResult {
        inst.require_fmu_state()?;
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }.ok_or(FmuError::NotAState)?;
        let bytes = s.bytes.clone();
        inst.restore_bytes(&bytes)
    }

    /// free(FMU)State: frees `*state` and sets it to null; a null `*state` is a no-op. Only the
    /// instance that handed a state out frees it (freeInstance frees those left).
    ///
    /// # Safety
    /// `state` must be null or valid for reads and writes.
    pub unsafe fn free(inst: &mut dyn Fmu, state: *mut *mut c_void) -> FmuResult {
        if state.is_null() {
            return Err(FmuError::null("FMUstate"));
        }
        // SAFETY: non-null.
        let p = unsafe { *state };
        if p.is_null() {
            return Ok(());
        }
        // SAFETY: per the standard a state we handed out.
        match unsafe { inst.saved_states().free(p) } {
            Ok(()) => {
                // SAFETY: non-null.
                unsafe { *state = std::ptr::null_mut() };
                Ok(())
            }
            Err(FreeRefused::NotAState) => Err(FmuError::ForeignStateFreed),
            Err(FreeRefused::OtherInstance) => Err(FmuError::StateOfAnotherInstance),
        }
    }

    /// serializedFMUstateSize.
    ///
    /// # Safety
    /// As for [`set`]; `size` null or writable.
    pub unsafe fn size(state: *mut c_void, size: *mut usize) -> FmuResult {
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }.ok_or(FmuError::NotAState)?;
        // SAFETY: checked for null inside.
        unsafe { write_out(size, s.bytes.len(), "size") }
    }

    /// serializeFMUstate: the buffer must have exactly the size from [`size`] (or more).
    ///
    /// # Safety
    /// As for [`set`]; `out` must be null or valid for `size` bytes.
    pub unsafe fn serialize(state: *mut c_void, out: *mut u8, size: usize) -> FmuResult {
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(state) }.ok_or(FmuError::NotAState)?;
        if size < s.bytes.len() {
            return Err(FmuError::BufferTooSmall {
                size,
                needed: s.bytes.len(),
            });
        }
        // SAFETY: checked for null, size >= len.
        let dst = unsafe { slice_mut(out, s.bytes.len(), "serializedState") }?;
        dst.copy_from_slice(&s.bytes);
        Ok(())
    }

    /// deSerializeFMUstate: the buffer is checked completely (magic, version, length, checksum,
    /// model, fields, and that this instance could restore it: its FMI version, interface,
    /// values within their ranges) before a state object is made from it.
    ///
    /// # Safety
    /// `bytes` must be null or valid for `size` bytes; `state` null or valid for reads and writes.
    pub unsafe fn deserialize(
        inst: &mut dyn Fmu,
        bytes: *const u8,
        size: usize,
        state: *mut *mut c_void,
    ) -> FmuResult {
        inst.require_fmu_state()?;
        if state.is_null() {
            return Err(FmuError::null("FMUstate"));
        }
        if bytes.is_null() {
            return Err(FmuError::null("serializedState"));
        }
        // SAFETY: non-null, size bytes per the standard.
        let b = unsafe { slice(bytes, size, "serializedState") }?;
        inst.check_serialized(b)?;
        // SAFETY: non-null.
        let existing = unsafe { *state };
        // SAFETY: per the standard null or a state we handed out.
        match unsafe { SavedState::from_ptr(existing) } {
            Some(s) if inst.saved_states().owns(s) => s.bytes = b.to_vec(),
            Some(_) => return Err(FmuError::StateOfAnotherInstance),
            // SAFETY: non-null output pointer.
            None => unsafe { *state = inst.saved_states().hand_out(b.to_vec()) },
        }
        Ok(())
    }
}
