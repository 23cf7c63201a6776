//! Shared by the importer and closed-loop tests and the doStep bench: the FMUs assembled in memory from
//! the cdylib cargo built next to the running executable (`target/<profile>/deps/libTendonJoint.so`)
//! and the generated modelDescription.xml, so they always exercise the current code.

use modeldescription::{xml, ModelKind};
use std::io::{Cursor, Write};
use std::path::PathBuf;

pub fn cdylib() -> PathBuf {
    // cargo compiles the library (crate types cdylib + rlib) into the directory of the test or
    // bench executable: target/<profile>/deps/libTendonJoint.so
    let exe = std::env::current_exe().expect("test executable path");
    let deps = exe.parent().expect("target/<profile>/deps");
    let so = deps.join("libTendonJoint.so");
    assert!(
        so.is_file(),
        "{} missing: cargo builds it with the library",
        so.display()
    );
    so
}

/// The FMI 2.0 (`major = 2`) or 3.0 FMU archive of the plant, `TendonJoint`, in memory.
#[allow(dead_code)] // not every includer uses the plant-only shorthand
pub fn fmu_bytes(major: u8) -> Vec<u8> {
    fmu_bytes_of(ModelKind::Plant, major)
}

/// The FMI 2.0 (`major = 2`) or 3.0 FMU archive of any model of the library (the plant or a
/// controller or sensor), in memory, as `cargo xtask dist` packs it: that model's
/// modelDescription.xml and the one shared library under the model's identifier
/// (`binaries/<platform>/<modelIdentifier>.so`); the guid / instantiationToken selects the model.
pub fn fmu_bytes_of(kind: ModelKind, major: u8) -> Vec<u8> {
    let so = std::fs::read(cdylib()).expect("read the cdylib");
    let (xml, platform) = match major {
        2 => (xml::fmi2_of(kind), "linux64"),
        _ => (xml::fmi3_of(kind), "x86_64-linux"),
    };
    let mut z = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let opts =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    z.start_file("modelDescription.xml", opts).unwrap();
    z.write_all(xml.as_bytes()).unwrap();
    z.start_file(
        format!("binaries/{platform}/{}.so", kind.identifier()),
        opts,
    )
    .unwrap();
    z.write_all(&so).unwrap();
    z.finish().unwrap().into_inner()
}
