//! The analysis subcommands (`layout`, `workspace`, `layout optimize`): their JSON, a layout
//! written by `layout optimize` that loads and validates, and clear errors for bad input.

use std::process::Command;

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tendon-joint"))
        .args(args)
        .output()
        .expect("the CLI runs")
}

#[test]
fn cli_layout_without_optimize_is_unchanged() {
    let out = cli(&["layout", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["radius"].is_number());
    assert_eq!(v["origins"].as_array().unwrap().len(), 4);
    assert_eq!(v["insertions"].as_array().unwrap().len(), 4);
    assert!(v["workspace"]["closure_margin_home"].is_number());
}

#[test]
fn cli_workspace_json_and_bad_input() {
    let out = cli(&["workspace", "--grid", "31", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = v["feasible_fraction_so3"].as_f64().unwrap();
    let c = v["connected_fraction_so3"].as_f64().unwrap();
    assert!(c > 0.0 && c <= f && f < 1.0);
    assert!(
        out.stderr.is_empty(),
        "no progress bar with --json or off a terminal"
    );
    for (args, name) in [
        (&["workspace", "--grid", "30"][..], "--grid"),
        (&["workspace", "--max-tilt", "0"][..], "--max-tilt"),
        (&["workspace", "--tension", "5", "1"][..], "t_max"),
        (&["sensitivity", "--error", "-0.001"][..], "--error"),
        (&["sensitivity", "--error", "NaN"][..], "--error"),
        (
            &["layout", "optimize", "--generations", "0"][..],
            "--generations",
        ),
        (
            &["layout", "optimize", "--origin-polar", "80", "120"][..],
            "--origin-polar",
        ),
        (&["layout", "optimize", "--tendons", "3"][..], "--tendons"),
    ] {
        let out = cli(args);
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(name), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn cli_layout_optimize_writes_a_usable_layout() {
    let dir = std::env::temp_dir().join(format!("tj-analysis-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("best.toml");
    let f = file.to_str().unwrap();
    let out = cli(&[
        "layout",
        "optimize",
        "--generations",
        "4",
        "--population",
        "4",
        "--grid",
        "15",
        "--compare-grid",
        "21",
        "--out",
        f,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["best"]["objective"].as_f64().unwrap() >= v["start"]["objective"].as_f64().unwrap());
    let out = cli(&["--layout", f, "layout", "--json"]);
    assert!(out.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}
