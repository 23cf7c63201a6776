//! The shared library is linked with `-z nodelete` on Linux, which turns an importer's dlclose
//! into a no-op (the next dlopen gets the same, still-initialized copy). Two kinds of global
//! state need it:
//! - zenoh keeps a process-wide runtime whose threads outlive every session, so with the bridge
//!   compiled in, the library must never be unmapped while they run (tested by loading, running
//!   and unloading the FMU 20 times in one Python process, tests/python/test_zenoh.py);
//! - statics built once per load (the variable tables of `modeldescription`, `OnceLock`s) are
//!   never dropped: unloading the library would leak them on every load. LeakSanitizer found
//!   16 KB definitely lost per load / run / free cycle without the flag, none with it
//!   (scripts/memcheck.sh).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
    }
}
