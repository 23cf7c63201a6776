//! `cargo xtask dist`: build the release cdylib, generate modelDescription.xml (FMI 2.0 and 3.0)
//! and documentation/index.html from the variable table, and zip
//! `dist/2.0/TendonJoint.fmu` and `dist/3.0/TendonJoint.fmu`.
//!
//! It also writes `dist/paper_sine_inputs.csv`: the actuator positions h1..h4 of the library's
//! open-loop command (inverse kinematics, eqs. 1-2, plus the minimum pretension of eqs. 9-10) for the
//! paper's sine on theta1, sampled at the default experiment's step; the Python tests feed it to the
//! FMUs as input signals.

mod docs;
mod error;

use error::XtaskError;
use modeldescription::{xml, ModelKind, MODEL_IDENTIFIER};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace root")
        .to_path_buf()
}

fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() {
                d
            } else {
                root.join(d)
            }
        }
        None => root.join("target"),
    }
}

fn build_cdylib(root: &Path) -> Result<PathBuf, XtaskError> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The `tendon-joint` binary (the virtual rig and the twin the bridge tests run) is built in
    // the same invocation, so both share one feature resolution and one build of zenoh.
    let mut build = Command::new(&cargo);
    // `cargo xtask` runs this program under `cargo run`, which sets CARGO_MANIFEST_DIR, CARGO_PKG_*
    // and the like for it. Build scripts that watch one of them (ring's, under zenoh's TLS, does)
    // would see them change between this build and a direct `cargo build` or `cargo test`, and
    // rebuild, and zenoh with them: give the nested build the environment a direct call has.
    for (key, _) in std::env::vars_os() {
        let k = key.to_string_lossy();
        if k.starts_with("CARGO_PKG_")
            || k.starts_with("CARGO_MANIFEST_")
            || matches!(
                k.as_ref(),
                "CARGO_CRATE_NAME" | "CARGO_BIN_NAME" | "CARGO_PRIMARY_PACKAGE"
            )
        {
            build.env_remove(&key);
        }
    }
    let status = build
        .current_dir(root)
        .args([
            "build",
            "--release",
            "-p",
            "tendon_joint_fmu",
            "--lib",
            "-p",
            "tendon_joint_cli",
            "--bin",
            "tendon-joint",
        ])
        .status()
        .map_err(|source| XtaskError::Spawn {
            cargo: cargo.clone(),
            source,
        })?;
    if !status.success() {
        return Err(XtaskError::Build(status));
    }
    let so = target_dir(root)
        .join("release")
        .join(format!("lib{MODEL_IDENTIFIER}.so"));
    if !so.is_file() {
        return Err(XtaskError::MissingLibrary(so));
    }
    Ok(so)
}

fn write_fmu(path: &Path, files: &[(&str, &[u8], u32)]) -> Result<(), XtaskError> {
    use zip::write::SimpleFileOptions;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(XtaskError::io(dir))?;
    }
    let tmp = path.with_extension("fmu.tmp");
    let file = std::fs::File::create(&tmp).map_err(XtaskError::io(&tmp))?;
    let mut z = zip::ZipWriter::new(file);
    for (name, bytes, mode) in files {
        let opts = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(*mode);
        z.start_file(*name, opts)
            .map_err(|source| XtaskError::ZipEntry {
                entry: name.to_string(),
                source,
            })?;
        z.write_all(bytes).map_err(|source| XtaskError::Entry {
            entry: name.to_string(),
            source,
        })?;
    }
    z.finish().map_err(|source| XtaskError::Zip {
        path: tmp.clone(),
        source,
    })?;
    std::fs::rename(&tmp, path).map_err(XtaskError::io(path))?;
    Ok(())
}

fn paper_sine_csv() -> Result<String, XtaskError> {
    use tendon_joint::scenario::{commands, Scenario};
    let model = tendon_joint::Model::prototype();
    let sc = Scenario::paper_sine();
    let cmds = commands(&model, &sc).map_err(XtaskError::PaperSineCommands)?;
    let mut s = String::from("time,h1,h2,h3,h4\n");
    for (k, h) in cmds.iter().enumerate() {
        let t = k as f64 * sc.dt;
        s.push_str(&format!("{t:?}"));
        for x in h {
            s.push_str(&format!(",{x:?}"));
        }
        s.push('\n');
    }
    Ok(s)
}

/// The library's own run of the paper sine (the reference the Python tests compare the FMUs with).
fn paper_sine_library_csv() -> Result<String, XtaskError> {
    use tendon_joint::scenario::{run, Scenario};
    let model = tendon_joint::Model::prototype();
    let samples = run(&model, &Scenario::paper_sine(), |_| {}).map_err(XtaskError::PaperSine)?;
    let mut s = String::from("time,theta1,theta2,theta3,t1,t2,t3,t4\n");
    for x in samples {
        s.push_str(&format!("{:?}", x.t));
        for v in x.theta.iter().chain(&x.tensions) {
            s.push_str(&format!(",{v:?}"));
        }
        s.push('\n');
    }
    Ok(s)
}

/// The servo loop of the Python co-simulation test (tests/python/test_controllers.py), run by
/// the library itself (`control::run_visual_servo`): paper sine reference, 2 s at 1 ms, the
/// library's default servo gains, t_min = 5 N, the paper's tracker with seed 0.
fn servo_loop_library_csv(latency: f64) -> Result<String, XtaskError> {
    use tendon_joint::control::{
        run_visual_servo, Distribution, OpenLoop, OpticalTracker, ServoGains, TrackerSpec,
        VisualServo,
    };
    use tendon_joint::scenario::Scenario;
    let model = tendon_joint::Model::prototype();
    let sc = Scenario::paper_sine();
    let ol = OpenLoop::new(5.0, Distribution::MinPretension)?;
    let mut servo = VisualServo::new(ServoGains::paper(), ol, model.n_tendons())?;
    let spec = TrackerSpec {
        latency,
        ..TrackerSpec::paper()
    };
    let mut tracker = OpticalTracker::new(spec, 0)?;
    let reference = |t: f64| sc.reference.theta(t);
    let samples = run_visual_servo(
        &model,
        &model,
        &reference,
        &mut servo,
        &mut tracker,
        true,
        1e-3,
        2.0,
    )
    .map_err(XtaskError::ServoLoop)?;
    let mut s = String::from("time,theta1,theta2,theta3,h1,h2,h3,h4\n");
    for x in samples {
        s.push_str(&format!("{:?}", x.t));
        for v in x.theta.iter().chain(&x.h) {
            s.push_str(&format!(",{v:?}"));
        }
        s.push('\n');
    }
    Ok(s)
}

fn dist() -> Result<(), XtaskError> {
    let t0 = Instant::now();
    let root = workspace_root();
    let so = build_cdylib(&root)?;
    let binary = std::fs::read(&so).map_err(XtaskError::io(&so))?;
    let html = docs::index_html()?;
    let lib = format!("{MODEL_IDENTIFIER}.so");
    let dist = root.join("dist");
    let fmi2_xml = xml::fmi2();
    let fmi3_xml = xml::fmi3();
    let p2 = dist.join("2.0").join(format!("{MODEL_IDENTIFIER}.fmu"));
    write_fmu(
        &p2,
        &[
            ("modelDescription.xml", fmi2_xml.as_bytes(), 0o644),
            (&format!("binaries/linux64/{lib}"), &binary, 0o755),
            ("documentation/index.html", html.as_bytes(), 0o644),
        ],
    )?;
    let p3 = dist.join("3.0").join(format!("{MODEL_IDENTIFIER}.fmu"));
    write_fmu(
        &p3,
        &[
            ("modelDescription.xml", fmi3_xml.as_bytes(), 0o644),
            (&format!("binaries/x86_64-linux/{lib}"), &binary, 0o755),
            ("documentation/index.html", html.as_bytes(), 0o644),
        ],
    )?;
    let csv = dist.join("paper_sine_inputs.csv");
    std::fs::write(&csv, paper_sine_csv()?).map_err(XtaskError::io(&csv))?;
    let lib_csv = dist.join("paper_sine_library.csv");
    std::fs::write(&lib_csv, paper_sine_library_csv()?).map_err(XtaskError::io(&lib_csv))?;
    for kind in ModelKind::ALL.into_iter().skip(1) {
        let id = kind.identifier();
        let lib = format!("{id}.so");
        // one shared library serves every model: the guid / instantiationToken selects it
        let p2 = dist.join("2.0").join(format!("{id}.fmu"));
        write_fmu(
            &p2,
            &[
                ("modelDescription.xml", xml::fmi2_of(kind).as_bytes(), 0o644),
                (&format!("binaries/linux64/{lib}"), &binary, 0o755),
            ],
        )?;
        let p3 = dist.join("3.0").join(format!("{id}.fmu"));
        write_fmu(
            &p3,
            &[
                ("modelDescription.xml", xml::fmi3_of(kind).as_bytes(), 0o644),
                (&format!("binaries/x86_64-linux/{lib}"), &binary, 0o755),
            ],
        )?;
        println!("wrote {} and {}", p2.display(), p3.display());
    }
    let servo_csv = dist.join("servo_loop_library.csv");
    std::fs::write(&servo_csv, servo_loop_library_csv(0.0)?).map_err(XtaskError::io(&servo_csv))?;
    // the same loop with 20 ms of tracker latency (the servo FMU wired t_capture -> t_meas)
    let latency_csv = dist.join("servo_loop_latency_library.csv");
    std::fs::write(&latency_csv, servo_loop_library_csv(0.02)?)
        .map_err(XtaskError::io(&latency_csv))?;
    println!("wrote {}", p2.display());
    println!("wrote {}", p3.display());
    println!("wrote {}", csv.display());
    println!("xtask dist took {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let r = match args.first().map(String::as_str) {
        Some("dist") => dist(),
        Some("xml2") => {
            print!("{}", xml::fmi2());
            Ok(())
        }
        Some("xml3") => {
            print!("{}", xml::fmi3());
            Ok(())
        }
        Some(v @ ("xml2-of" | "xml3-of")) => {
            match ModelKind::ALL
                .into_iter()
                .find(|k| Some(k.identifier()) == args.get(1).map(String::as_str))
            {
                Some(k) if v == "xml2-of" => {
                    print!("{}", xml::fmi2_of(k));
                    Ok(())
                }
                Some(k) => {
                    print!("{}", xml::fmi3_of(k));
                    Ok(())
                }
                None => Err(XtaskError::Usage(
                    "cargo xtask xml2-of|xml3-of <model identifier>",
                )),
            }
        }
        _ => Err(XtaskError::Usage("cargo xtask dist | xml2 | xml3")),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Read;

    #[test]
    fn an_fmu_archive_reads_back_with_its_entries() {
        let dir = std::env::temp_dir().join(format!("xtask-test-{}", std::process::id()));
        let path = dir.join("T.fmu");
        let xml = xml::fmi3();
        write_fmu(
            &path,
            &[
                ("modelDescription.xml", xml.as_bytes(), 0o644),
                ("binaries/x86_64-linux/TendonJoint.so", b"\x7fELF", 0o755),
            ],
        )
        .unwrap();
        let mut z = zip::ZipArchive::new(std::fs::File::open(&path).unwrap()).unwrap();
        let mut s = String::new();
        z.by_name("modelDescription.xml")
            .unwrap()
            .read_to_string(&mut s)
            .unwrap();
        assert_eq!(s, xml);
        let so = z.by_name("binaries/x86_64-linux/TendonJoint.so").unwrap();
        assert_eq!(so.unix_mode().map(|m| m & 0o777), Some(0o755));
        drop(so);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_documentation_lists_every_variable() {
        let html = docs::variables_table();
        for v in modeldescription::table().variables() {
            assert!(
                html.contains(&format!("<code>{}</code>", v.name)),
                "{}",
                v.name
            );
        }
    }
}
