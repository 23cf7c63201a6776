//! The portable, versioned FMU-state format (get/set and serialize/deserialize FMU state).
//!
//! Layout, all integers and floats little-endian, every field written explicitly (never a memory
//! image):
//!
//! ```text
//! offset  size  field
//! 0       8     magic "TJFMUST\0"
//! 8       4     format version (u32) = 1
//! 12      8     payload length P (u64)
//! 20      P     payload (below)
//! 20+P    8     FNV-1a 64 checksum (u64) of bytes 0 .. 20+P
//! ```
//!
//! Payload: model token hash (u64, FNV-1a 64 of the instantiationToken: a state of another model
//! version is foreign), FMI version (u8: 2 or 3), interface (u8: 0 CS, 1 ME), mode (u8), flags (u8:
//! bit 0 event mode used, bit 1 stop time defined, bit 2 tolerance defined), number of values V
//! (u32), V values (f64: every parameter and input in modelDescription order, Booleans 0/1),
//! co-simulation state q (w, x, y, z), omega (x, y, z), time, step hint (9 f64), model-exchange
//! states (7 f64), model-exchange time, start time, stop time, tolerance (4 f64).

use crate::instance::{FmiVersion, Interface, Mode};
use modeldescription::{fnv1a64, FNV64_BASIS, N_STATES};

/// Magic at the start of every buffer.
pub const MAGIC: &[u8; 8] = b"TJFMUST\0";
/// The format version written (and the only one read).
pub const FORMAT_VERSION: u32 = 1;
const HEADER: usize = 8 + 4 + 8;
const TRAILER: usize = 8;

/// The content of an FMU state.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub version: FmiVersion,
    pub interface: Interface,
    pub mode: Mode,
    pub event_mode_used: bool,
    pub values: Vec<f64>,
    pub q: [f64; 4],
    pub omega: [f64; 3],
    pub time: f64,
    pub step_hint: f64,
    pub y: [f64; N_STATES],
    pub me_time: f64,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub tolerance: Option<f64>,
}

/// Write a snapshot.
pub fn encode(s: &Snapshot, token: &str) -> Vec<u8> {
    let mut p = Vec::with_capacity(64 + 8 * (s.values.len() + 24));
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
    for &x in &s.values {
        f(x);
    }
    for &x in &s.q {
        f(x);
    }
    for &x in &s.omega {
        f(x);
    }
    f(s.time);
    f(s.step_hint);
    for &x in &s.y {
        f(x);
    }
    f(s.me_time);
    f(s.start_time);
    f(s.stop_time.unwrap_or(0.0));
    f(s.tolerance.unwrap_or(0.0));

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
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.b.len())
            .ok_or_else(|| format!("truncated payload (need {n} bytes at offset {})", self.at))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn finite(&mut self, what: &str) -> Result<f64, String> {
        let x = self.f64()?;
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("{what} = {x} is not finite"))
        }
    }
}

/// Read and check a buffer: magic, version, length, checksum, model token, then every field.
pub fn decode(bytes: &[u8], token: &str) -> Result<Snapshot, String> {
    if bytes.len() < HEADER + TRAILER {
        return Err(format!(
            "{} bytes is too short for a TendonJoint FMU state (at least {})",
            bytes.len(),
            HEADER + TRAILER
        ));
    }
    if &bytes[..8] != MAGIC {
        return Err("not a TendonJoint FMU state (wrong magic)".into());
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version} is not supported (this FMU reads version {FORMAT_VERSION})"
        ));
    }
    let len = u64::from_le_bytes(bytes[12..20].try_into().expect("8 bytes"));
    let expected = (HEADER as u64)
        .checked_add(len)
        .and_then(|x| x.checked_add(TRAILER as u64));
    if expected != Some(bytes.len() as u64) {
        return Err(format!(
            "length mismatch: the header announces a {len}-byte payload, the buffer has {} bytes",
            bytes.len()
        ));
    }
    let body = bytes.len() - TRAILER;
    let sum = u64::from_le_bytes(bytes[body..].try_into().expect("8 bytes"));
    if fnv1a64(FNV64_BASIS, &bytes[..body]) != sum {
        return Err("checksum mismatch: the buffer is corrupted".into());
    }
    let mut r = Reader {
        b: &bytes[HEADER..body],
        at: 0,
    };
    if r.u64()? != fnv1a64(FNV64_BASIS, token.as_bytes()) {
        return Err(
            "the state was written by a different TendonJoint model (token mismatch)".into(),
        );
    }
    let version = match r.u8()? {
        2 => FmiVersion::V2,
        3 => FmiVersion::V3,
        v => return Err(format!("unknown FMI version tag {v}")),
    };
    let interface = match r.u8()? {
        0 => Interface::CoSimulation,
        1 => Interface::ModelExchange,
        v => return Err(format!("unknown interface tag {v}")),
    };
    let mode = r.u8()?;
    let mode = Mode::from_u8(mode).ok_or_else(|| format!("unknown mode tag {mode}"))?;
    let flags = r.u8()?;
    if flags & !0b111 != 0 {
        return Err(format!("unknown flags {flags:#x}"));
    }
    let n = r.u32()? as usize;
    if n > 4096 {
        return Err(format!("{n} values is implausible"));
    }
    let mut values = Vec::with_capacity(n);
    for _ in 0..n {
        values.push(r.finite("a parameter or input value")?);
    }
    let mut q = [0.0; 4];
    for x in &mut q {
        *x = r.finite("q")?;
    }
    let mut omega = [0.0; 3];
    for x in &mut omega {
        *x = r.finite("omega")?;
    }
    let time = r.finite("time")?;
    let step_hint = r.finite("step hint")?;
    let mut y = [0.0; N_STATES];
    for x in &mut y {
        *x = r.finite("a continuous state")?;
    }
    let me_time = r.finite("time (model exchange)")?;
    let start_time = r.finite("start time")?;
    let stop = r.finite("stop time")?;
    let tol = r.finite("tolerance")?;
    if r.at != r.b.len() {
        return Err(format!(
            "{} unexpected bytes after the payload",
            r.b.len() - r.at
        ));
    }
    Ok(Snapshot {
        version,
        interface,
        mode,
        event_mode_used: flags & 1 != 0,
        values,
        q,
        omega,
        time,
        step_hint,
        y,
        me_time,
        start_time,
        stop_time: (flags & 2 != 0).then_some(stop),
        tolerance: (flags & 4 != 0).then_some(tol),
    })
}

/// Tag in front of every FMU-state object handed to an importer.
const SAVED_TAG: u64 = 0x544a_5354_4154_4531; // "TJSTATE1"

/// The object behind an fmi2FMUstate / fmi3FMUState pointer: a tag and an encoded buffer.
pub struct SavedState {
    tag: u64,
    pub(crate) bytes: Vec<u8>,
}

impl SavedState {
    /// A boxed state object, as a raw pointer for the importer.
    pub fn into_raw(bytes: Vec<u8>) -> *mut std::ffi::c_void {
        Box::into_raw(Box::new(SavedState {
            tag: SAVED_TAG,
            bytes,
        })) as *mut std::ffi::c_void
    }

    /// The state object behind a pointer from the importer, if it looks like one of ours.
    ///
    /// # Safety
    /// `ptr` must be null or a pointer returned by [`SavedState::into_raw`] and not yet freed.
    pub unsafe fn from_ptr<'a>(ptr: *mut std::ffi::c_void) -> Option<&'a mut SavedState> {
        if ptr.is_null() {
            return None;
        }
        // SAFETY: per the contract above.
        let s = unsafe { &mut *(ptr as *mut SavedState) };
        (s.tag == SAVED_TAG).then_some(s)
    }

    /// Free a state object.
    ///
    /// # Safety
    /// As for [`SavedState::from_ptr`]; the pointer must not be used afterwards.
    pub unsafe fn free(ptr: *mut std::ffi::c_void) -> bool {
        // SAFETY: per the contract above.
        match unsafe { SavedState::from_ptr(ptr) } {
            Some(s) => {
                s.tag = 0;
                // SAFETY: allocated by into_raw as a Box<SavedState>.
                drop(unsafe { Box::from_raw(ptr as *mut SavedState) });
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshot {
        Snapshot {
            version: FmiVersion::V3,
            interface: Interface::ModelExchange,
            mode: Mode::ContinuousTime,
            event_mode_used: false,
            values: vec![1.0, -2.5, 1e-300, 0.0],
            q: [1.0, 0.0, 0.0, 0.0],
            omega: [0.1, 0.2, -0.3],
            time: 1.25,
            step_hint: 3e-4,
            y: [0.9, 0.1, 0.2, 0.3, 1.0, 2.0, 3.0],
            me_time: 1.5,
            start_time: 0.0,
            stop_time: Some(10.0),
            tolerance: None,
        }
    }

    #[test]
    fn round_trip() {
        let s = sample();
        let b = encode(&s, "tok");
        assert_eq!(decode(&b, "tok").unwrap(), s);
    }

    #[test]
    fn every_single_bit_flip_is_detected() {
        let b = encode(&sample(), "tok");
        for i in 0..b.len() {
            for bit in 0..8 {
                let mut c = b.clone();
                c[i] ^= 1 << bit;
                assert!(
                    decode(&c, "tok").is_err(),
                    "flip at byte {i} bit {bit} accepted"
                );
            }
        }
    }

    #[test]
    fn truncated_extended_and_foreign_buffers_are_refused() {
        let b = encode(&sample(), "tok");
        for n in 0..b.len() {
            assert!(decode(&b[..n], "tok").is_err(), "truncated to {n} accepted");
        }
        let mut longer = b.clone();
        longer.push(0);
        assert!(decode(&longer, "tok").is_err());
        let e = decode(&b, "other").unwrap_err();
        assert!(e.contains("token"), "{e}");
        assert!(decode(&[0u8; 100], "tok").unwrap_err().contains("magic"));
    }
}
