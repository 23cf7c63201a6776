//! The FMI API as an importer gone wrong would drive it: random sequences of the exported fmi2* and
//! fmi3* functions on every model (the plant, the controller, the servo, the tracker), in any
//! order, with wrong states, bad value references, wrong counts, NaN, infinities, negative and
//! zero step sizes, null pointers where the standard allows the FMU to refuse them, and corrupted
//! or foreign FMU states. The FMU may refuse any call; it must not crash (the sanitizer and the
//! fuzzer catch that), hang (the fuzzer's timeout) or leak (LeakSanitizer, after every input frees
//! its instances, which must free the FMU states still outstanding). Now and then a state is first
//! freed through an instance that did not make it, which must refuse.
//!
//! Huge finite step sizes without a stopTime are drawn: they are valid requests, and the plant's
//! integrator refuses them once a call has used its work budget (the parameter `max_steps`,
//! default `modeldescription::DEFAULT_MAX_STEPS`, a fraction of a second of work). The harness
//! never sets `max_steps` above that default: a larger budget is the importer's own request for
//! longer calls, which the fuzzer's timeout would call a hang.
#![no_main]

use arbitrary::{Arbitrary, Unstructured};
use fmi_sys::fmi2::{
    fmi2CallbackFunctions, fmi2FMUstate, fmi2Status, fmi2Type_fmi2CoSimulation,
    fmi2Type_fmi2ModelExchange,
};
use fmi_sys::fmi3::{fmi3FMUState, fmi3InstanceEnvironment, fmi3Status, fmi3String};
use libfuzzer_sys::fuzz_target;
use modeldescription::{table_of, ModelKind, DEFAULT_MAX_STEPS};
use std::ffi::{c_char, CString};
use TendonJoint::fmi2::*;
use TendonJoint::fmi3::*;

/// A float as a careless importer passes one.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum F {
    Value(f64),
    Small(u16),
    NaN,
    Inf,
    NegInf,
    Zero,
    NegZero,
    Huge,
}

impl F {
    fn get(self) -> f64 {
        match self {
            F::Value(x) => x,
            F::Small(k) => k as f64 * 1e-4,
            F::NaN => f64::NAN,
            F::Inf => f64::INFINITY,
            F::NegInf => f64::NEG_INFINITY,
            F::Zero => 0.0,
            F::NegZero => -0.0,
            F::Huge => 1e300,
        }
    }
}

/// A value reference: mostly the model's own, sometimes anything.
#[derive(Debug, Clone, Copy, Arbitrary)]
enum Vr {
    Known(u8),
    Any(u32),
}

#[derive(Debug, Arbitrary)]
enum Call {
    Instantiate {
        v3: bool,
        model: u8,
        me: bool,
        logging: bool,
        event_mode: bool,
        bad_token: bool,
    },
    Free(u8),
    SetupExperiment(u8, Option<F>, F, Option<F>),
    EnterInit(u8, Option<F>, F, Option<F>),
    ExitInit(u8),
    EnterStepMode(u8),
    EnterEventMode(u8),
    EnterContinuousTime(u8),
    UpdateDiscrete(u8),
    CompletedStep(u8),
    Terminate(u8),
    Reset(u8),
    SetReal(u8, Vec<(Vr, F)>),
    GetReal(u8, Vec<Vr>, u8),
    SetBool(u8, Vec<(Vr, bool)>),
    GetBool(u8, Vec<Vr>),
    SetString(u8, Vec<(Vr, String)>),
    GetString(u8, Vec<Vr>),
    DoStep(u8, F, F, bool),
    SetTime(u8, F),
    SetStates(u8, Vec<F>),
    GetStates(u8, u8),
    GetDerivatives(u8, u8),
    GetEventIndicators(u8, u8),
    GetState(u8),
    SetState(u8, u8),
    FreeState(u8),
    Serialize(u8),
    Deserialize(u8, Vec<(u16, u8)>, bool),
    DebugLogging(u8, bool, Vec<String>),
}

/// An exported function whose only argument is the instance.
type Plain<S> = unsafe extern "C" fn(*mut std::ffi::c_void) -> S;

struct Instance {
    v3: bool,
    kind: ModelKind,
    ptr: *mut std::ffi::c_void,
}

/// An FMU state and the instance (by pool index) it came from.
struct Saved {
    v3: bool,
    of: usize,
    ptr: *mut std::ffi::c_void,
}

struct World {
    instances: Vec<Instance>,
    states: Vec<Saved>,
    /// The last serialized state, for mutation.
    serialized: Vec<u8>,
}

unsafe extern "C" fn log3(_: fmi3InstanceEnvironment, _: fmi3Status, _: fmi3String, _: fmi3String) {
}

fn cstrings(v: &[String]) -> Vec<CString> {
    v.iter()
        .map(|s| CString::new(s.replace('\0', "")).expect("no NUL"))
        .collect()
}

impl World {
    fn inst(&self, i: u8) -> Option<&Instance> {
        if self.instances.is_empty() {
            None
        } else {
            Some(&self.instances[i as usize % self.instances.len()])
        }
    }

    /// A call whose only argument is the instance, in its FMI version (`v2`: None where FMI 2.0
    /// has no such function).
    ///
    /// # Safety
    /// The functions are the FMU's own, given one of its instances.
    unsafe fn plain(&self, i: u8, v3: Plain<fmi3Status>, v2: Option<Plain<fmi2Status>>) {
        let Some(inst) = self.inst(i) else { return };
        // SAFETY: per the contract above.
        unsafe {
            match (inst.v3, v2) {
                (true, _) => {
                    v3(inst.ptr);
                }
                (false, Some(v2)) => {
                    v2(inst.ptr);
                }
                (false, None) => {}
            }
        }
    }

    fn vr(&self, inst: &Instance, v: Vr) -> u32 {
        match v {
            Vr::Any(x) => x,
            Vr::Known(k) => {
                let vars = table_of(inst.kind).variables();
                vars[k as usize % vars.len()].value_reference
            }
        }
    }

    /// Frees state `k` through the instance that made it; `wrong_first`: first through another
    /// instance, which must refuse (a double free follows otherwise, and the sanitizer sees it).
    fn free_state(&mut self, k: usize, wrong_first: bool) {
        let s = self.states.remove(k);
        let n = self.instances.len();
        let wrong = (wrong_first && n > 1).then(|| &self.instances[(s.of + 1) % n]);
        for inst in wrong.into_iter().chain(self.instances.get(s.of)) {
            let mut p = s.ptr;
            // SAFETY: the state came from an instance's get function and is freed once (the
            // wrong instance refuses it).
            unsafe {
                if inst.v3 {
                    fmi3FreeFMUState(inst.ptr, &mut p as *mut _ as *mut fmi3FMUState);
                } else {
                    fmi2FreeFMUstate(inst.ptr, &mut p as *mut _ as *mut fmi2FMUstate);
                }
            }
        }
    }

    /// Frees instance `k`; its states are freed first, or with `leave_states` left for
    /// freeInstance to free (FMI: freeInstance frees all the instance allocated; LeakSanitizer
    /// sees it if it does not).
    fn free_instance(&mut self, k: usize, leave_states: bool) {
        if leave_states {
            self.states.retain(|s| s.of != k);
        }
        while let Some(j) = self.states.iter().position(|s| s.of == k) {
            self.free_state(j, false);
        }
        let inst = self.instances.remove(k);
        for s in &mut self.states {
            if s.of > k {
                s.of -= 1;
            }
        }
        // SAFETY: an instance of ours, freed once.
        unsafe {
            if inst.v3 {
                fmi3FreeInstance(inst.ptr);
            } else {
                fmi2FreeInstance(inst.ptr);
            }
        }
    }

    #[allow(clippy::too_many_lines)]
    fn call(&mut self, c: Call) {
        // SAFETY (every block below): the pointers passed are the FMU's own instances and states,
        // or buffers of the lengths passed; the FMU must refuse the rest, which is what is tested.
        unsafe {
            match c {
                Call::Instantiate {
                    v3,
                    model,
                    me,
                    logging,
                    event_mode,
                    bad_token,
                } => {
                    if self.instances.len() >= 4 {
                        return;
                    }
                    let kind = ModelKind::ALL[model as usize % ModelKind::ALL.len()];
                    let token = if bad_token {
                        CString::new("{not-a-token}").unwrap()
                    } else {
                        CString::new(table_of(kind).token()).unwrap()
                    };
                    let name = CString::new("fuzz").unwrap();
                    let ptr = if v3 {
                        if me {
                            fmi3InstantiateModelExchange(
                                name.as_ptr(),
                                token.as_ptr(),
                                std::ptr::null(),
                                false,
                                logging,
                                std::ptr::null_mut(),
                                Some(log3),
                            )
                        } else {
                            fmi3InstantiateCoSimulation(
                                name.as_ptr(),
                                token.as_ptr(),
                                std::ptr::null(),
                                false,
                                logging,
                                event_mode,
                                false,
                                std::ptr::null(),
                                0,
                                std::ptr::null_mut(),
                                Some(log3),
                                None,
                            )
                        }
                    } else {
                        let functions = fmi2CallbackFunctions {
                            logger: None,
                            allocateMemory: None,
                            freeMemory: None,
                            stepFinished: None,
                            componentEnvironment: std::ptr::null_mut(),
                        };
                        fmi2Instantiate(
                            name.as_ptr(),
                            if me {
                                fmi2Type_fmi2ModelExchange
                            } else {
                                fmi2Type_fmi2CoSimulation
                            },
                            token.as_ptr(),
                            std::ptr::null(),
                            &functions,
                            0,
                            logging as i32,
                        )
                    };
                    if !ptr.is_null() {
                        self.instances.push(Instance { v3, kind, ptr });
                    }
                }
                Call::Free(i) => {
                    if !self.instances.is_empty() {
                        let k = (i & 0x7f) as usize % self.instances.len();
                        self.free_instance(k, i & 0x80 != 0);
                    }
                }
                Call::SetupExperiment(i, tol, start, stop) => {
                    let Some(inst) = self.inst(i) else { return };
                    if !inst.v3 {
                        fmi2SetupExperiment(
                            inst.ptr,
                            tol.is_some() as i32,
                            tol.map_or(0.0, F::get),
                            start.get(),
                            stop.is_some() as i32,
                            stop.map_or(0.0, F::get),
                        );
                    }
                }
                Call::EnterInit(i, tol, start, stop) => {
                    let Some(inst) = self.inst(i) else { return };
                    if inst.v3 {
                        fmi3EnterInitializationMode(
                            inst.ptr,
                            tol.is_some(),
                            tol.map_or(0.0, F::get),
                            start.get(),
                            stop.is_some(),
                            stop.map_or(0.0, F::get),
                        );
                    } else {
                        fmi2EnterInitializationMode(inst.ptr);
                    }
                }
                Call::ExitInit(i) => self.plain(
                    i,
                    fmi3ExitInitializationMode,
                    Some(fmi2ExitInitializationMode),
                ),
                Call::EnterStepMode(i) => {
                    self.plain(i, fmi3EnterStepMode, None::<Plain<fmi2Status>>)
                }
                Call::EnterEventMode(i) => {
                    self.plain(i, fmi3EnterEventMode, Some(fmi2EnterEventMode))
                }
                Call::EnterContinuousTime(i) => self.plain(
                    i,
                    fmi3EnterContinuousTimeMode,
                    Some(fmi2EnterContinuousTimeMode),
                ),
                Call::UpdateDiscrete(i) => {
                    let Some(inst) = self.inst(i) else { return };
                    if inst.v3 {
                        let mut b = [false; 5];
                        let mut next = 0.0;
                        let [a, bb, c, d, e] = &mut b;
                        fmi3UpdateDiscreteStates(inst.ptr, a, bb, c, d, e, &mut next);
                    } else {
                        let mut info = std::mem::zeroed();
                        fmi2NewDiscreteStates(inst.ptr, &mut info);
                    }
                }
                Call::CompletedStep(i) => {
                    let Some(inst) = self.inst(i) else { return };
                    if inst.v3 {
                        let (mut a, mut b) = (false, false);
                        fmi3CompletedIntegratorStep(inst.ptr, true, &mut a, &mut b);
                    } else {
                        let (mut a, mut b) = (0, 0);
                        fmi2CompletedIntegratorStep(inst.ptr, 1, &mut a, &mut b);
                    }
                }
                Call::Terminate(i) => self.plain(i, fmi3Terminate, Some(fmi2Terminate)),
                Call::Reset(i) => self.plain(i, fmi3Reset, Some(fmi2Reset)),
                Call::SetReal(i, pairs) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = pairs.iter().map(|p| self.vr(inst, p.0)).collect();
                    let mut vals: Vec<f64> = pairs.iter().map(|p| p.1.get()).collect();
                    if inst.kind == ModelKind::Plant {
                        // see the module comment: no budget beyond the default
                        for (v, x) in vrs.iter().zip(&mut vals) {
                            if *v == modeldescription::vr::MAX_STEPS && *x > DEFAULT_MAX_STEPS {
                                *x = DEFAULT_MAX_STEPS;
                            }
                        }
                    }
                    if inst.v3 {
                        fmi3SetFloat64(
                            inst.ptr,
                            vrs.as_ptr(),
                            vrs.len(),
                            vals.as_ptr(),
                            vals.len(),
                        );
                    } else {
                        fmi2SetReal(inst.ptr, vrs.as_ptr(), vrs.len(), vals.as_ptr());
                    }
                }
                Call::GetReal(i, vrs, extra) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = vrs.iter().map(|v| self.vr(inst, *v)).collect();
                    if inst.v3 {
                        // the value count may differ from the references' (FMI 3.0 passes both)
                        let mut out = vec![0.0; vrs.len() + (extra % 3) as usize];
                        fmi3GetFloat64(
                            inst.ptr,
                            vrs.as_ptr(),
                            vrs.len(),
                            out.as_mut_ptr(),
                            out.len(),
                        );
                    } else {
                        let mut out = vec![0.0; vrs.len()];
                        fmi2GetReal(inst.ptr, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    }
                }
                Call::SetBool(i, pairs) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = pairs.iter().map(|p| self.vr(inst, p.0)).collect();
                    if inst.v3 {
                        let vals: Vec<bool> = pairs.iter().map(|p| p.1).collect();
                        fmi3SetBoolean(
                            inst.ptr,
                            vrs.as_ptr(),
                            vrs.len(),
                            vals.as_ptr(),
                            vals.len(),
                        );
                    } else {
                        let vals: Vec<i32> = pairs.iter().map(|p| p.1 as i32).collect();
                        fmi2SetBoolean(inst.ptr, vrs.as_ptr(), vrs.len(), vals.as_ptr());
                    }
                }
                Call::GetBool(i, vrs) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = vrs.iter().map(|v| self.vr(inst, *v)).collect();
                    if inst.v3 {
                        let mut out = vec![false; vrs.len()];
                        fmi3GetBoolean(
                            inst.ptr,
                            vrs.as_ptr(),
                            vrs.len(),
                            out.as_mut_ptr(),
                            out.len(),
                        );
                    } else {
                        let mut out = vec![0; vrs.len()];
                        fmi2GetBoolean(inst.ptr, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    }
                }
                Call::SetString(i, pairs) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = pairs.iter().map(|p| self.vr(inst, p.0)).collect();
                    // never a value that would open a socket: the bridge is not compiled in,
                    // and zenoh_mode other than off is refused; still, keep endpoints local
                    let texts: Vec<String> = pairs
                        .iter()
                        .map(|p| p.1.replace("tcp/", "").replace("udp/", ""))
                        .collect();
                    let cs = cstrings(&texts);
                    let ptrs: Vec<*const c_char> = cs.iter().map(|c| c.as_ptr()).collect();
                    if inst.v3 {
                        fmi3SetString(inst.ptr, vrs.as_ptr(), vrs.len(), ptrs.as_ptr(), ptrs.len());
                    } else {
                        fmi2SetString(inst.ptr, vrs.as_ptr(), vrs.len(), ptrs.as_ptr());
                    }
                }
                Call::GetString(i, vrs) => {
                    let Some(inst) = self.inst(i) else { return };
                    let vrs: Vec<u32> = vrs.iter().map(|v| self.vr(inst, *v)).collect();
                    let mut out: Vec<*const c_char> = vec![std::ptr::null(); vrs.len()];
                    if inst.v3 {
                        fmi3GetString(
                            inst.ptr,
                            vrs.as_ptr(),
                            vrs.len(),
                            out.as_mut_ptr(),
                            out.len(),
                        );
                    } else {
                        fmi2GetString(inst.ptr, vrs.as_ptr(), vrs.len(), out.as_mut_ptr());
                    }
                    // what the FMU handed out is readable until its next call
                    for p in out.iter().filter(|p| !p.is_null()) {
                        let _ = std::ffi::CStr::from_ptr(*p).to_bytes().len();
                    }
                }
                Call::DoStep(i, t, dt, at_time) => {
                    let Some(inst) = self.inst(i) else { return };
                    let dt = dt.get();
                    // mostly at the FMU's own time (read back first), sometimes anywhere
                    let mut now = t.get();
                    if at_time {
                        let mut status = 0.0;
                        if inst.v3 {
                            // FMI 3.0 has no time getter: track it as the importer would
                            let time_vr = [0u32];
                            fmi3GetFloat64(inst.ptr, time_vr.as_ptr(), 1, &mut status, 1);
                        } else {
                            fmi2GetRealStatus(
                                inst.ptr,
                                2, /* fmi2LastSuccessfulTime */
                                &mut status,
                            );
                        }
                        now = status;
                    }
                    if inst.v3 {
                        let (mut a, mut b, mut c, mut last) = (false, false, false, 0.0);
                        fmi3DoStep(inst.ptr, now, dt, true, &mut a, &mut b, &mut c, &mut last);
                    } else {
                        fmi2DoStep(inst.ptr, now, dt, 1);
                    }
                }
                Call::SetTime(i, t) => {
                    let Some(inst) = self.inst(i) else { return };
                    if inst.v3 {
                        fmi3SetTime(inst.ptr, t.get());
                    } else {
                        fmi2SetTime(inst.ptr, t.get());
                    }
                }
                Call::SetStates(i, x) => {
                    let Some(inst) = self.inst(i) else { return };
                    let x: Vec<f64> = x.iter().map(|f| f.get()).collect();
                    if inst.v3 {
                        fmi3SetContinuousStates(inst.ptr, x.as_ptr(), x.len());
                    } else {
                        fmi2SetContinuousStates(inst.ptr, x.as_ptr(), x.len());
                    }
                }
                Call::GetStates(i, n)
                | Call::GetDerivatives(i, n)
                | Call::GetEventIndicators(i, n)
                    if self.inst(i).is_none() =>
                {
                    let _ = n;
                }
                Call::GetStates(i, n) => {
                    let inst = self.inst(i).expect("checked");
                    let mut out = vec![0.0; (n % 12) as usize];
                    if inst.v3 {
                        fmi3GetContinuousStates(inst.ptr, out.as_mut_ptr(), out.len());
                    } else {
                        fmi2GetContinuousStates(inst.ptr, out.as_mut_ptr(), out.len());
                    }
                }
                Call::GetDerivatives(i, n) => {
                    let inst = self.inst(i).expect("checked");
                    let mut out = vec![0.0; (n % 12) as usize];
                    if inst.v3 {
                        fmi3GetContinuousStateDerivatives(inst.ptr, out.as_mut_ptr(), out.len());
                    } else {
                        fmi2GetDerivatives(inst.ptr, out.as_mut_ptr(), out.len());
                    }
                }
                Call::GetEventIndicators(i, n) => {
                    let inst = self.inst(i).expect("checked");
                    let mut out = vec![0.0; (n % 8) as usize];
                    if inst.v3 {
                        fmi3GetEventIndicators(inst.ptr, out.as_mut_ptr(), out.len());
                    } else {
                        fmi2GetEventIndicators(inst.ptr, out.as_mut_ptr(), out.len());
                    }
                }
                Call::GetState(i) => {
                    if self.instances.is_empty() || self.states.len() >= 8 {
                        return;
                    }
                    let k = i as usize % self.instances.len();
                    let inst = &self.instances[k];
                    let mut p: *mut std::ffi::c_void = std::ptr::null_mut();
                    let ok = if inst.v3 {
                        fmi3GetFMUState(inst.ptr, &mut p as *mut _ as *mut fmi3FMUState)
                    } else {
                        fmi2GetFMUstate(inst.ptr, &mut p as *mut _ as *mut fmi2FMUstate)
                    };
                    let _ = ok;
                    if !p.is_null() {
                        self.states.push(Saved {
                            v3: inst.v3,
                            of: k,
                            ptr: p,
                        });
                    }
                }
                Call::SetState(i, s) => {
                    let Some(inst) = self.inst(i) else { return };
                    if self.states.is_empty() {
                        return;
                    }
                    // possibly a state of another instance, model or standard: it must be refused
                    let st = self.states[s as usize % self.states.len()].ptr;
                    if inst.v3 {
                        fmi3SetFMUState(inst.ptr, st);
                    } else {
                        fmi2SetFMUstate(inst.ptr, st);
                    }
                }
                Call::FreeState(s) => {
                    if !self.states.is_empty() {
                        let k = (s & 0x7f) as usize % self.states.len();
                        self.free_state(k, s & 0x80 != 0);
                    }
                }
                Call::Serialize(s) => {
                    if self.states.is_empty() {
                        return;
                    }
                    let st = &self.states[s as usize % self.states.len()];
                    let inst = &self.instances[st.of];
                    let mut size = 0usize;
                    let ok = if st.v3 {
                        fmi3SerializedFMUStateSize(inst.ptr, st.ptr, &mut size)
                    } else {
                        fmi2SerializedFMUstateSize(inst.ptr, st.ptr, &mut size)
                    };
                    if ok != 0 || size > 1 << 20 {
                        return;
                    }
                    let mut buf = vec![0u8; size];
                    if st.v3 {
                        fmi3SerializeFMUState(inst.ptr, st.ptr, buf.as_mut_ptr(), buf.len());
                    } else {
                        fmi2SerializeFMUstate(inst.ptr, st.ptr, buf.as_mut_ptr().cast(), buf.len());
                    }
                    self.serialized = buf;
                }
                Call::Deserialize(i, flips, truncate) => {
                    let Some(inst) = self.inst(i) else { return };
                    if self.states.len() >= 8 {
                        return;
                    }
                    let mut bytes = self.serialized.clone();
                    for (at, x) in flips {
                        if !bytes.is_empty() {
                            let k = at as usize % bytes.len();
                            bytes[k] ^= x;
                        }
                    }
                    if truncate && !bytes.is_empty() {
                        bytes.truncate(bytes.len() / 2);
                    }
                    let mut p: *mut std::ffi::c_void = std::ptr::null_mut();
                    if inst.v3 {
                        fmi3DeserializeFMUState(
                            inst.ptr,
                            bytes.as_ptr(),
                            bytes.len(),
                            &mut p as *mut _ as *mut fmi3FMUState,
                        );
                    } else {
                        fmi2DeSerializeFMUstate(
                            inst.ptr,
                            bytes.as_ptr().cast(),
                            bytes.len(),
                            &mut p as *mut _ as *mut fmi2FMUstate,
                        );
                    }
                    if !p.is_null() {
                        let k = i as usize % self.instances.len();
                        self.states.push(Saved {
                            v3: self.instances[k].v3,
                            of: k,
                            ptr: p,
                        });
                    }
                }
                Call::DebugLogging(i, on, cats) => {
                    let Some(inst) = self.inst(i) else { return };
                    let cs = cstrings(&cats);
                    let ptrs: Vec<*const c_char> = cs.iter().map(|c| c.as_ptr()).collect();
                    if inst.v3 {
                        fmi3SetDebugLogging(inst.ptr, on, ptrs.len(), ptrs.as_ptr());
                    } else {
                        fmi2SetDebugLogging(inst.ptr, on as i32, ptrs.len(), ptrs.as_ptr());
                    }
                }
            }
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let mut world = World {
        instances: Vec::new(),
        states: Vec::new(),
        serialized: Vec::new(),
    };
    // TJ_FUZZ_TRACE=1 prints each call and its time, for reading a slow or failing input
    let trace = std::env::var_os("TJ_FUZZ_TRACE").is_some();
    for _ in 0..48 {
        let Ok(call) = Call::arbitrary(&mut u) else {
            break;
        };
        let shown = trace.then(|| format!("{call:?}"));
        let started = std::time::Instant::now();
        world.call(call);
        if let Some(shown) = shown {
            eprintln!(
                "{:>10.3} ms  {shown}",
                started.elapsed().as_secs_f64() * 1e3
            );
        }
    }
    // free every instance, so that LeakSanitizer's report is about the FMU alone; their states
    // are the FMU's to free
    while !world.instances.is_empty() {
        world.free_instance(0, true);
    }
});
