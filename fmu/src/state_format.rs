//! The portable, versioned FMU-state format (get/set and serialize/deserialize FMU state).
//!
//! Layout, all integers and floats little-endian, every field written explicitly (never a memory
//! image):
//!
//! ```text
//! offset  size  field
//! 0       8     magic "TJFMUST\0"
//! 8       4     format version (u32) = 3 (1 and 2 are still read)
//! 12      8     payload length P (u64)
//! 20      P     payload (below)
//! 20+P    8     FNV-1a 64 checksum (u64) of bytes 0 .. 20+P
//! ```
//!
//! Payload: model token hash (u64, FNV-1a 64 of the instantiationToken: a state of another model
//! version is foreign), FMI version (u8: 2 or 3), interface (u8: 0 CS, 1 ME), mode (u8), flags (u8:
//! bit 0 event mode used, bit 1 stop time defined, bit 2 tolerance defined), number of values V
//! (u32), V values (f64: every parameter and input in modelDescription order, Booleans 0/1), the
//! model's own fields ([`Fields`]; the plant's: co-simulation state q (w, x, y, z), omega (x, y,
//! z), time, step hint (9 f64), model-exchange states (7 f64), model-exchange time, and since
//! version 2 the exponential integrator's linearisation: a flag 0/1 and its 7x7 Jacobian by rows
//! (1 + 49 f64, zeros without one)), start time, stop time, tolerance (3 f64), and since version
//! 3 the String parameters (`zenoh_mode`, `rig_id`, ...): their number S (u32), then S times a
//! length (u32) and that many bytes of UTF-8, in modelDescription order.
//!
//! Version 2 changed only the models' fields (the header and the rest are those of version 1): a
//! model names its fields of each version ([`Layouts`]), and a state of version 1 is read with
//! the fields it was written with. Version 3 added the String parameters at the end (a state of
//! version 1 or 2 restores none: the instance keeps its own).

use crate::error::StateError;
use crate::status::{FmiVersion, Interface, Mode};
use modeldescription::{fnv1a64, FNV64_BASIS};

/// A model's own part of the payload: (name, number of f64), in order. The names appear in the
/// errors of [`decode`].
pub type Fields = &'static [(&'static str, usize)];

/// Magic at the start of every buffer.
pub const MAGIC: &[u8; 8] = b"TJFMUST\0";
/// The format version written.
pub const FORMAT_VERSION: u32 = 3;
/// The oldest format version read.
pub const OLDEST_READ: u32 = 1;

/// A model's fields in each format version read: `[version 1, versions 2 and 3]`.
pub type Layouts = [Fields; 2];
const HEADER: usize = 8 + 4 + 8;
const TRAILER: usize = 8;

/// The content of an FMU state.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The format version it was written in (encoding always writes [`FORMAT_VERSION`]).
    pub format: u32,
    pub version: FmiVersion,
    pub interface: Interface,
    pub mode: Mode,
    pub event_mode_used: bool,
    pub values: Vec<f64>,
    /// The model's fields, flattened.
    pub model: Vec<f64>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
    /// The String parameters (`None` in a state of format version 1 or 2, which has none).
    pub strings: Option<Vec<String>>,
}

/// The most String parameters a state holds (a larger count is a corrupt buffer).
const MAX_STRINGS: usize = 4096;

/// Write a snapshot (its strings as none when it has none).
pub fn encode(s: &Snapshot, token: &str) -> Vec<u8> {
    let mut p = Vec::with_capacity(64 + 8 * (s.values.len() + s.model.len() + 3));
    p.extend_from_slice(&fnv1a64(FNV64_BASIS, token.as_bytes()).to_le_bytes());
    p.push(match s.version {
        FmiVersion::V2 => 2,
        FmiVersion::V3 => 3,
    });
    p.push(match s.interface {
        Interface::CoSimulation => 0,
        Interface::ModelExchange => 1,
    });
    p.push(s.mode.to_u8());
    let flags = (s.event_mode_used as u8)
        | ((s.stop_time.is_some() as u8) << 1)
        | ((s.tolerance.is_some() as u8) << 2);
    p.push(flags);
    p.extend_from_slice(&(s.values.len() as u32).to_le_bytes());
    let mut f = |x: f64| p.extend_from_slice(&x.to_le_bytes());
    for &x in s.values.iter().chain(&s.model) {
        f(x);
    }
    f(s.start_time);
    f(s.stop_time.unwrap_or(0.0));
    f(s.tolerance.unwrap_or(0.0));
    let strings = s.strings.as_deref().unwrap_or_default();
    p.extend_from_slice(&(strings.len() as u32).to_le_bytes());
    for text in strings {
        p.extend_from_slice(&(text.len() as u32).to_le_bytes());
        p.extend_from_slice(text.as_bytes());
    }

    let mut out = Vec::with_capacity(HEADER + p.len() + TRAILER);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(p.len() as u64).to_le_bytes());
    out.extend_from_slice(&p);
    let sum = fnv1a64(FNV64_BASIS, &out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], StateError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or(StateError::Truncated {
                need: n,
                at: self.at,
            })?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, StateError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, StateError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, StateError> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn finite(&mut self, what: &'static str) -> Result<f64, StateError> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(StateError::NotFinite { what, value: x })
        }
    }
}

/// Read and check a buffer: magic, version, length, checksum, model token, then every field
/// (the model's: `layouts`, those of the buffer's format version).
pub fn decode(bytes: &[u8], token: &str, layouts: Layouts) -> Result<Snapshot, StateError> {
    if bytes.len() < HEADER + TRAILER {
        return Err(StateError::TooShort {
            len: bytes.len(),
            min: HEADER + TRAILER,
        });
    }
    if &bytes[..8] != MAGIC {
        return Err(StateError::Magic);
    }
    let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if !(OLDEST_READ..=FORMAT_VERSION).contains(&format) {
        return Err(StateError::FormatVersion {
            found: format,
            oldest: OLDEST_READ,
            reads: FORMAT_VERSION,
        });
    }
    let fields = layouts[(format.min(2) - OLDEST_READ) as usize];
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let expected = (HEADER as u64)
        .checked_add(len)
        .and_then(|x| x.checked_add(TRAILER as u64));
    if expected != Some(bytes.len() as u64) {
        return Err(StateError::Length {
            announced: len,
            len: bytes.len(),
        });
    }
    let body = bytes.len() - TRAILER;
    let sum = u64::from_le_bytes(bytes[body..].try_into().expect("8 bytes"));
    if fnv1a64(FNV64_BASIS, &bytes[..body]) != sum {
        return Err(StateError::Checksum);
    }
    let mut r = Reader {
        b: &bytes[HEADER..body],
        at: 0,
    };
    if r.u64()? != fnv1a64(FNV64_BASIS, token.as_bytes()) {
        return Err(StateError::Token);
    }
    let version = match r.u8()? {
        2 => FmiVersion::V2,
        3 => FmiVersion::V3,
        v => return Err(StateError::VersionTag(v)),
    };
    let interface = match r.u8()? {
        0 => Interface::CoSimulation,
        1 => Interface::ModelExchange,
        v => return Err(StateError::InterfaceTag(v)),
    };
    let mode = r.u8()?;
    let mode = Mode::from_u8(mode).ok_or(StateError::ModeTag(mode))?;
    let flags = r.u8()?;
    if flags & !0b111 != 0 {
        return Err(StateError::Flags(flags));
    }
    let n = r.u32()? as usize;
    if n > 4096 {
        return Err(StateError::Implausible(n));
    }
    let mut values = Vec::with_capacity(n);
    for _ in 0..n {
        values.push(r.finite("a parameter or input value")?);
    }
    let mut model = Vec::with_capacity(fields.iter().map(|f| f.1).sum());
    for &(name, count) in fields {
        for _ in 0..count {
            model.push(r.finite(name)?);
        }
    }
    let start_time = r.finite("start time")?;
    let stop = r.finite("stop time")?;
    let tol = r.finite("tolerance")?;
    // an unused slot is written as +0.0, and only that is read back: one state, one buffer
    for (what, flag, value) in [("stop time", 2, stop), ("tolerance", 4, tol)] {
        if flags & flag == 0 && value.to_bits() != 0 {
            return Err(StateError::UnusedSlot { what, value });
        }
    }
    let strings = if format >= 3 {
        let n = r.u32()? as usize;
        if n > MAX_STRINGS {
            return Err(StateError::Implausible(n));
        }
        let mut out = Vec::with_capacity(n);
        for index in 0..n {
            let len = r.u32()? as usize;
            let text =
                std::str::from_utf8(r.take(len)?).map_err(|_| StateError::NotUtf8 { index })?;
            out.push(text.to_string());
        }
        Some(out)
    } else {
        None
    };
    if r.at != r.b.len() {
        return Err(StateError::Trailing(r.b.len() - r.at));
    }
    Ok(Snapshot {
        format,
        version,
        interface,
        mode,
        event_mode_used: flags & 1 != 0,
        values,
        model,
        start_time,
        stop_time: (flags & 2 != 0).then_some(stop),
        tolerance: (flags & 4 != 0).then_some(tol),
        strings,
    })
}

/// Tag in front of every FMU-state object handed to an importer.
const SAVED_TAG: u64 = 0x544a_5354_4154_4531; // "TJSTATE1"

/// The object behind an fmi2FMUstate / fmi3FMUState pointer: a tag, the instance that made it
/// (its [`SavedStates`] id) and an encoded buffer.
pub struct SavedState {
    tag: u64,
    owner: u64,
    pub(crate) bytes: Vec<u8>,
}

impl SavedState {
    /// The state object behind a pointer from the importer, if it looks like one of ours.
    ///
    /// # Safety
    /// `ptr` must be null or a pointer handed out by a [`SavedStates`] and not yet freed.
    pub unsafe fn from_ptr<'a>(ptr: *mut std::ffi::c_void) -> Option<&'a mut SavedState> {
        if ptr.is_null() {
            return None;
        }
        // SAFETY: per the contract above.
        let s = unsafe { &mut *(ptr as *mut SavedState) };
        (s.tag == SAVED_TAG).then_some(s)
    }
}

/// The FMU states one instance has handed out and the importer has not freed yet. freeInstance
/// frees what is left (FMI 2.0 and 3.0: freeInstance frees all memory the instance allocated), by
/// dropping this with the instance.
#[derive(Debug)]
pub struct SavedStates {
    id: u64,
    live: std::collections::HashSet<usize>,
}

impl Default for SavedStates {
    fn default() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        SavedStates {
            id: NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            live: Default::default(),
        }
    }
}

impl SavedStates {
    /// A new state object holding `bytes`, as a raw pointer for the importer.
    pub fn hand_out(&mut self, bytes: Vec<u8>) -> *mut std::ffi::c_void {
        let ptr = Box::into_raw(Box::new(SavedState {
            tag: SAVED_TAG,
            owner: self.id,
            bytes,
        })) as *mut std::ffi::c_void;
        self.live.insert(ptr as usize);
        ptr
    }

    /// Whether `s` was handed out by this instance (only it may write into or free it).
    pub fn owns(&self, s: &SavedState) -> bool {
        s.owner == self.id
    }

    /// How many states are outstanding.
    pub fn len(&self) -> usize {
        self.live.len()
    }

    /// Whether none is outstanding.
    pub fn is_empty(&self) -> bool {
        self.live.is_empty()
    }

    /// Free a state this instance handed out; refuses (and leaves alone) anything else.
    ///
    /// # Safety
    /// As for [`SavedState::from_ptr`]; the pointer must not be used afterwards.
    pub unsafe fn free(&mut self, ptr: *mut std::ffi::c_void) -> Result<(), FreeRefused> {
        // SAFETY: per the contract above.
        let s = unsafe { SavedState::from_ptr(ptr) }.ok_or(FreeRefused::NotAState)?;
        if !self.owns(s) || !self.live.remove(&(ptr as usize)) {
            return Err(FreeRefused::OtherInstance);
        }
        s.tag = 0;
        // SAFETY: allocated by hand_out as a Box<SavedState>, and no longer listed.
        drop(unsafe { Box::from_raw(ptr as *mut SavedState) });
        Ok(())
    }
}

/// Why a state was not freed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FreeRefused {
    /// Not an FMU state of this FMU at all.
    NotAState,
    /// A state another instance handed out (it is freed with that instance).
    OtherInstance,
}

impl Drop for SavedStates {
    fn drop(&mut self) {
        for ptr in self.live.drain() {
            let ptr = ptr as *mut SavedState;
            // SAFETY: every listed pointer came from hand_out and was not freed since (free
            // removes it from the list first).
            unsafe {
                (*ptr).tag = 0;
                drop(Box::from_raw(ptr));
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn a_registry_frees_only_its_own_states_and_the_rest_when_dropped() {
        let mut a = SavedStates::default();
        let mut b = SavedStates::default();
        let s: Vec<_> = (0..3u8).map(|k| a.hand_out(vec![k])).collect();
        assert_eq!(a.len(), 3);
        // SAFETY: live states of `a`.
        unsafe {
            assert_eq!(b.free(s[0]), Err(FreeRefused::OtherInstance));
            assert_eq!(a.free(s[0]), Ok(()));
            assert_eq!(
                SavedState::from_ptr(s[1]).map(|x| x.bytes.clone()),
                Some(vec![1])
            );
        }
        let mut foreign = [0u64; 8];
        // SAFETY: readable memory that is not a state.
        let r = unsafe { a.free(foreign.as_mut_ptr() as *mut std::ffi::c_void) };
        assert_eq!(r, Err(FreeRefused::NotAState));
        assert_eq!((a.len(), b.len()), (2, 0));
        drop(a); // frees s[1] and s[2] (LeakSanitizer / Miri would see a leak otherwise)
    }

    /// The plant's fields of format version 1 (models::plant), as a model's part of the payload.
    const FIELDS: Fields = crate::models::plant::SAVED_V1;
    /// Version 2's plant layout is version 1's and one more field; these tests' sample has
    /// The bytes of a hex dump (the golden files of tests/data).
    pub(crate) fn unhex(text: &str) -> Vec<u8> {
        let text = text.trim();
        (0..text.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap())
            .collect()
    }

    /// version 1's fields in both versions, except where a test says otherwise.
    const LAYOUTS: Layouts = [FIELDS, FIELDS];

    fn sample() -> Snapshot {
        let q = [1.0, 0.0, 0.0, 0.0];
        let omega = [0.1, 0.2, -0.3];
        let (time, step_hint) = (1.25, 3e-4);
        let y = [0.9, 0.1, 0.2, 0.3, 1.0, 2.0, 3.0];
        let me_time = 1.5;
        let mut model: Vec<f64> = q.iter().chain(&omega).copied().collect();
        model.extend([time, step_hint]);
        model.extend(y);
        model.push(me_time);
        Snapshot {
            format: FORMAT_VERSION,
            version: FmiVersion::V3,
            interface: Interface::ModelExchange,
            mode: Mode::ContinuousTime,
            event_mode_used: false,
            values: vec![1.0, -2.5, 1e-300, 0.0],
            model,
            start_time: 0.0,
            stop_time: Some(10.0),
            tolerance: None,
            strings: Some(vec![
                "drive".into(),
                String::new(),
                "tcp/127.0.0.1:7447".into(),
            ]),
        }
    }

    #[test]
    fn round_trip() {
        let s = sample();
        let b = encode(&s, "tok");
        assert_eq!(decode(&b, "tok", LAYOUTS).unwrap(), s);
    }

    #[test]
    fn the_bytes_are_those_of_format_version_3() {
        // written by the FMUs of format version 3 for this snapshot
        let hex: String = encode(&sample(), "tok")
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(
            hex,
            include_str!("../tests/data/state_format_v3_sample.hex").trim()
        );
    }

    #[test]
    fn a_buffer_of_format_version_2_is_read_without_strings() {
        // written by the FMUs of format version 2 for the same snapshot, which had no strings
        let v2 = unhex(include_str!("../tests/data/state_format_v2_sample.hex"));
        let got = decode(&v2, "tok", LAYOUTS).unwrap();
        assert_eq!(
            got,
            Snapshot {
                format: 2,
                strings: None,
                ..sample()
            }
        );
        // and a string that is not UTF-8 is refused, naming it
        let mut bad = encode(&sample(), "tok");
        let at = bad.windows(5).position(|w| w == b"drive").unwrap();
        bad[at] = 0xff;
        let e = decode(&resealed(bad), "tok", LAYOUTS)
            .unwrap_err()
            .to_string();
        assert!(e.contains("String parameter 0"), "{e}");
    }

    #[test]
    fn a_buffer_of_format_version_1_is_read_with_the_fields_of_version_1() {
        // written by the FMUs of format version 1 for the same snapshot; read with a layout whose
        // version 2 has one more field, as the plant's has
        const MORE: Fields = crate::models::plant::SAVED;
        let bytes = unhex(include_str!("../tests/data/state_format_v1_sample.hex"));
        let got = decode(&bytes, "tok", [FIELDS, MORE]).unwrap();
        assert_eq!(
            got,
            Snapshot {
                format: 1,
                strings: None,
                ..sample()
            }
        );
        // and a version this FMU does not know is refused, naming what it reads
        let mut v4 = bytes.clone();
        v4[8] = 4;
        let e = decode(&resealed(v4), "tok", LAYOUTS)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("format version 4") && e.contains("1 to 3"),
            "{e}"
        );
    }

    #[test]
    fn every_single_bit_flip_is_detected() {
        let b = encode(&sample(), "tok");
        for i in 0..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                assert!(
                    decode(&c, "tok", LAYOUTS).is_err(),
                    "flip at byte {i} bit {bit} accepted"
                );
            }
        }
    }

    /// The buffer with its length and checksum made to fit, as a forger (or the fuzzer) would.
    fn resealed(mut b: Vec<u8>) -> Vec<u8> {
        let payload = (b.len() - HEADER - TRAILER) as u64;
        b[12..20].copy_from_slice(&payload.to_le_bytes());
        let body = b.len() - TRAILER;
        let sum = fnv1a64(FNV64_BASIS, &b[..body]);
        b[body..].copy_from_slice(&sum.to_le_bytes());
        b
    }

    #[test]
    fn an_unused_slot_must_hold_zero() {
        // found by the state_format fuzz target (fuzz/regressions/state_format): with its flag
        // unset, the tolerance slot was read and ignored, so this buffer decoded and re-encoded
        // to other bytes
        let s = sample();
        assert!(s.tolerance.is_none());
        let b = encode(&s, "tok");
        // the tolerance slot, last before the strings
        let strings: usize = 4 + s
            .strings
            .iter()
            .flatten()
            .map(|t| 4 + t.len())
            .sum::<usize>();
        let at = b.len() - TRAILER - strings - 8;
        let mut forged = b.clone();
        forged[at..at + 8].copy_from_slice(&1e-6f64.to_le_bytes());
        let e = decode(&resealed(forged), "tok", LAYOUTS).unwrap_err();
        assert!(
            matches!(
                e,
                StateError::UnusedSlot {
                    what: "tolerance",
                    ..
                }
            ),
            "{e}"
        );
        // -0.0 is not 0 either: it would come back as +0.0
        let mut forged = b;
        forged[at..at + 8].copy_from_slice(&(-0.0f64).to_le_bytes());
        assert!(decode(&resealed(forged), "tok", LAYOUTS).is_err());
    }

    #[test]
    fn truncated_extended_and_foreign_buffers_are_refused() {
        let b = encode(&sample(), "tok");
        for n in 0..b.len() {
            assert!(
                decode(&b[..n], "tok", LAYOUTS).is_err(),
                "truncated to {n} accepted"
            );
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(decode(&longer, "tok", LAYOUTS).is_err());
        let e = decode(&b, "other", LAYOUTS).unwrap_err().to_string();
        assert!(e.contains("token"), "{e}");
        assert!(decode(&[0u8; 100], "tok", LAYOUTS)
            .unwrap_err()
            .to_string()
            .contains("magic"));
    }
}
