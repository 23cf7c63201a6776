//! Zenoh keeps a process-wide runtime whose threads outlive every session, so with the bridge
//! compiled in, the shared library must never be unmapped while they run: link it with
//! `-z nodelete`, which turns an importer's dlclose into a no-op (the next dlopen gets the same,
//! still-initialized copy). Tested by loading, running and unloading the FMU 20 times in one
//! Python process (tests/python/test_zenoh.py).
fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_ZENOH").is_some()
        && std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux")
    {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
    }
}
