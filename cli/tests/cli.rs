//! The command-line tool: the JSON each subcommand promises, and clear errors with a non-zero exit.

use serde_json::Value;
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tendon-joint"))
        .args(args)
        .output()
        .expect("run tendon-joint");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn json(args: &[&str]) -> Value {
    let (code, out, err) = run(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"))
}

#[test]
fn layout_ik_closure_fk_print_the_promised_keys() {
    let l = json(&["layout", "--json"]);
    assert_eq!(l["radius"], 0.0125);
    assert_eq!(l["origins"].as_array().unwrap().len(), 4);
    assert_eq!(l["insertions"][0].as_array().unwrap().len(), 3);

    let ik = json(&["ik", "--theta", "20", "-5", "3", "--deg", "--json"]);
    for k in [
        "theta",
        "q",
        "L",
        "h",
        "moment_arms",
        "P",
        "singularity_margin",
    ] {
        assert!(!ik[k].is_null(), "ik lacks {k}");
    }
    assert_eq!(ik["P"].as_array().unwrap().len(), 3);
    assert_eq!(ik["P"][0].as_array().unwrap().len(), 4);
    assert!((ik["theta"][0].as_f64().unwrap() - 20f64.to_radians()).abs() < 1e-15);

    let c = json(&[
        "closure", "--theta", "0.2", "0", "0.1", "--t-min", "2", "--json",
    ]);
    assert_eq!(c["force_closure"], true);
    let t: Vec<f64> = c["tensions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((t.iter().cloned().fold(f64::INFINITY, f64::min) - 2.0).abs() < 1e-9);
    let far = json(&["closure", "--theta", "0", "0", "80", "--deg", "--json"]);
    assert_eq!(far["force_closure"], false);
    assert!(far["tensions"].is_null());

    // fk of the ik of a pose (no pretension, gravity on): converges near the pose
    let h: Vec<String> = ik["h"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    let mut args = vec!["fk", "--json", "--h"];
    args.extend(h.iter().map(|s| s.as_str()));
    let fk = json(&args);
    for k in ["theta", "q", "tensions", "converged", "slack"] {
        assert!(fk.get(k).is_some(), "fk lacks {k}");
    }
}

#[test]
fn bad_arguments_exit_non_zero_with_a_message() {
    let (code, _, err) = run(&["ik", "--theta", "1", "2"]);
    assert_ne!(code, 0);
    assert!(err.contains("theta"), "{err}");
    let (code, _, err) = run(&["ik", "--theta", "nan", "0", "0"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("theta1") && err.contains("not finite"),
        "{err}"
    );
    let (code, _, err) = run(&["fk", "--h", "0", "0", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("4 tendons"), "{err}");
    let (code, _, err) = run(&["--layout", "/nonexistent/layout.toml", "layout"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/layout.toml"), "{err}");
    let (code, _, err) = run(&["closure", "--theta", "0", "0", "0", "--t-min=-1"]);
    assert_eq!(code, 2);
    assert!(err.contains("t-min"), "{err}");
    for (_, _, err) in [
        run(&["ik", "--theta", "x", "0", "0"]),
        run(&["simulate", "--axis", "7", "--csv", "/dev/null"]),
    ] {
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn simulate_writes_csv_with_every_column() {
    let dir = std::env::temp_dir().join(format!("tj-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    let out = json(&[
        "simulate",
        "--duration",
        "0.2",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out["samples"], 201);
    let text = std::fs::read_to_string(&csv).unwrap();
    let head = text.lines().next().unwrap();
    for col in ["t", "theta1", "omega_z", "q_w", "t4", "L1", "h4"] {
        assert!(head.split(',').any(|c| c == col), "no column {col}");
    }
    assert_eq!(text.lines().count(), 202);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bench_runs_one_case_with_a_chosen_method_and_without_its_reference() {
    let v = json(&[
        "bench",
        "--json",
        "--repeat",
        "1",
        "--only",
        "held",
        "--method",
        "exponential",
        "--no-reference",
    ]);
    assert_eq!(v["method"], "exponential");
    assert!(v["held_1ms"]["realtime_factor"].as_f64().unwrap() > 0.0);
    assert!(v["held_1ms"]["max_angle_error_rad"].is_null());
    assert!(v["realtime_factor"].is_null(), "{v}");
    // with its reference: the error is there, and small
    let v = json(&["bench", "--json", "--repeat", "1", "--only", "held"]);
    let err = v["held_1ms"]["max_angle_error_rad"].as_f64().unwrap();
    assert!(err < 1e-6, "{err}");
    let (code, _, stderr) = run(&["bench", "--method", "euler"]);
    assert_ne!(code, 0);
    assert!(stderr.contains("euler"), "{stderr}");
}
