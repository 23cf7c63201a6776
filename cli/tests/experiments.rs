//! Tests of the experiment code shared by the examples `fig4`, `fig5`, `fig6` (the
//! paper's Figs. 4-6): the CSV's shape, the measures against independent computations, and the
//! tables against the CSV they are printed beside.

#[path = "../../examples/paper/mod.rs"]
mod paper;

use paper::{Cli, Experiment, Run, Series};
use tendon_joint::geometry::rotation::angles_from_quaternion;
use tendon_joint::scenario::{commands, replay, Scenario};

/// A short run: 2 s (one cycle of the 0.5 Hz sine) at 1 ms.
fn short() -> Cli {
    Cli {
        duration: 2.0,
        ..Cli::default()
    }
}

/// Parses an experiment's CSV back into an [`Experiment`] named `name` (deg to rad).
fn parse_csv(name: &'static str, text: &str) -> (Vec<String>, Experiment) {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|c| c.parse::<f64>().unwrap_or_else(|_| panic!("cell {c}")))
                .collect()
        })
        .collect();
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert!(r.iter().all(|v| v.is_finite()));
    }
    let col = |name: &str| -> Vec<f64> {
        let j = header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column {name}"));
        rows.iter().map(|r| r[j]).collect()
    };
    let angles = |prefix: &str| -> Vec<[f64; 3]> {
        let c: Vec<Vec<f64>> = (1..=3)
            .map(|i| col(&format!("{prefix}_theta{i}_deg")))
            .collect();
        (0..rows.len())
            .map(|k| [0, 1, 2].map(|i| c[i][k].to_radians()))
            .collect()
    };
    let mut runs = Vec::new();
    for run_prefix in ["th1", "th2", "th3"] {
        if !header
            .iter()
            .any(|h| h.starts_with(&format!("{run_prefix}_ref")))
        {
            continue;
        }
        let mut keys: Vec<String> = Vec::new();
        for h in &header {
            if let Some(rest) = h.strip_prefix(&format!("{run_prefix}_")) {
                if let Some(key) = rest.strip_suffix("_theta1_deg") {
                    if key != "ref" {
                        keys.push(key.to_string());
                    }
                }
            }
        }
        let series = keys
            .into_iter()
            .map(|key| {
                let stuck_col = format!("{run_prefix}_{key}_stuck");
                let stuck = if header.contains(&stuck_col) {
                    col(&stuck_col).iter().map(|v| *v == 1.0).collect()
                } else {
                    Vec::new()
                };
                Series {
                    theta: angles(&format!("{run_prefix}_{key}")),
                    key: Box::leak(key.into_boxed_str()),
                    label: String::new(),
                    stuck,
                }
            })
            .collect();
        runs.push(Run {
            axis: run_prefix[2..].parse::<usize>().unwrap() - 1,
            reference: angles(&format!("{run_prefix}_ref")),
            series,
        });
    }
    let e = Experiment {
        name,
        title: String::new(),
        t: col("t"),
        runs,
    };
    (header, e)
}

fn csv_of(e: &Experiment) -> String {
    let mut buf = Vec::new();
    e.write_csv(&mut buf).unwrap();
    String::from_utf8(buf).unwrap()
}

#[test]
fn fig4_csv_has_the_columns_and_one_row_per_step() {
    let cli = short();
    let e = paper::open_loop_experiment("fig4", "t", 0, &cli).unwrap();
    let text = csv_of(&e);
    let (header, parsed) = parse_csv("fig4", &text);
    let mut want = vec!["t".to_string()];
    for key in ["ref", "ideal", "proto"] {
        for i in 1..=3 {
            want.push(format!("th1_{key}_theta{i}_deg"));
        }
        if key == "proto" || key == "ideal" {
            want.push(format!("th1_{key}_stuck"));
        }
    }
    assert_eq!(header, want);
    assert_eq!(text.lines().count(), 1 + 2000);
    for (k, t) in parsed.t.iter().enumerate() {
        assert!((t - k as f64 * 1e-3).abs() < 1e-9, "row {k}: t = {t}");
    }
    // the reference column is the sine
    let r = &parsed.runs[0];
    for (t, th) in parsed.t.iter().zip(&r.reference) {
        let want = 20f64.to_radians() * (std::f64::consts::PI * t).sin();
        assert!((th[0] - want).abs() < 1e-8 && th[1] == 0.0 && th[2] == 0.0);
    }
    // the two conditions really differ (friction and gravity change the trajectory)
    let d = r
        .series("ideal")
        .theta
        .iter()
        .zip(&r.series("proto").theta)
        .map(|(a, b)| (a[0] - b[0]).abs())
        .fold(0.0, f64::max);
    assert!(d > 1e-4, "ideal and prototype runs are the same: {d} rad");
}

#[test]
fn fig6_csv_has_both_runs_and_the_four_series() {
    let cli = Cli {
        duration: 0.5,
        ..Cli::default()
    };
    let e = paper::servo_experiment(&cli).unwrap();
    let (header, parsed) = parse_csv("fig6", &csv_of(&e));
    assert_eq!(header.len(), 1 + 2 * (3 + 4 * 3));
    assert_eq!(parsed.t.len(), 500);
    assert_eq!(parsed.runs.len(), 2);
    for (r, axis) in parsed.runs.iter().zip([0, 2]) {
        assert_eq!(r.axis, axis);
        let mut keys: Vec<&str> = r.series.iter().map(|s| s.key).collect();
        keys.sort();
        assert_eq!(
            keys,
            ["ideal", "proto_ol", "proto_servo", "proto_servo_exact"]
        );
    }
}

#[test]
fn ideal_open_loop_error_equals_an_independent_replay() {
    // the experiment's measure of Fig. 4 (ideal model) against the same command stepped by
    // scenario::replay and measured here
    let cli = short();
    let e = paper::open_loop_experiment("fig4", "t", 0, &cli).unwrap();
    let m = paper::metrics_of(&e, &e.runs[0], "ideal");
    let sc = Scenario {
        reference: paper::sine(0),
        duration: cli.duration,
        dt: cli.dt,
        t_min: 0.0,
    };
    let model = paper::ideal_model();
    let cmds = commands(&model, &sc).unwrap();
    let qs = replay(&model, &sc, &cmds).unwrap();
    // qs[k] is the pose at (k + 1) dt; the experiment has t = 0 .. duration - dt
    let mut max_err = 0.0f64;
    for (k, q) in qs.iter().enumerate().take(qs.len() - 1) {
        let t = (k + 1) as f64 * cli.dt;
        let th = angles_from_quaternion(q);
        let reference = sc.reference.theta(t);
        max_err = max_err.max((th[0] - reference[0]).to_degrees().abs());
    }
    assert!(
        max_err > 0.01,
        "the ideal model lags its command: {max_err} deg"
    );
    assert!(
        (m.max_error - max_err).abs() < 1e-9,
        "experiment {} deg, replay {} deg",
        m.max_error,
        max_err
    );
}

#[test]
fn loop_open_loop_equals_the_scenario_open_loop() {
    // the Fig. 6 open-loop series (closed-loop code with the servo off) and Fig. 4's (scenario::run)
    // are two implementations of eqs. 1-2 without pretension on the same plant
    let cli = short();
    let e4 = paper::open_loop_experiment("fig4", "t", 0, &cli).unwrap();
    let lp = paper::servo(
        &paper::prototype_model(),
        0,
        tendon_joint::control::TrackerSpec::paper(),
        &cli,
        false,
    )
    .unwrap();
    let scen = &e4.runs[0].series("proto").theta;
    assert_eq!(lp.len(), scen.len());
    let d = lp
        .iter()
        .zip(scen)
        .flat_map(|(a, b)| (0..3).map(move |i| (a.theta[i] - b[i]).abs()))
        .fold(0.0, f64::max);
    assert!(d < 1e-12, "{d} rad");
}

#[test]
fn sine_metrics_of_a_known_signal() {
    // theta = 0.9 A sin(w (t - 50 ms)) + 1 deg on theta2: lag 50 ms, fundamental 18 deg, undershoot 2
    // deg at every peak, cross-axis 1 deg, max error A |0.9 exp(-i w tau) - 1|
    let f = paper::FREQUENCY;
    let a = paper::AMPLITUDE_DEG;
    let w = 2.0 * std::f64::consts::PI * f;
    let tau = 0.05;
    let t: Vec<f64> = (0..4000).map(|k| k as f64 * 1e-3).collect();
    let reference: Vec<[f64; 3]> = t
        .iter()
        .map(|t| [(a * (w * t).sin()).to_radians(), 0.0, 0.0])
        .collect();
    let theta: Vec<[f64; 3]> = t
        .iter()
        .map(|t| {
            [
                (0.9 * a * (w * (t - tau)).sin()).to_radians(),
                1f64.to_radians(),
                0.0,
            ]
        })
        .collect();
    let m = paper::sine_metrics(&t, &reference, &theta, 0);
    assert!((m.lag_ms - 50.0).abs() < 1e-6, "{}", m.lag_ms);
    assert!((m.lag_deg - 9.0).abs() < 1e-6, "{}", m.lag_deg);
    assert!((m.fundamental - 18.0).abs() < 1e-6, "{}", m.fundamental);
    assert_eq!(
        m.undershoot.len(),
        3,
        "peaks at 0.5, 1.5, 2.5 s (3.5 s has no full window)"
    );
    for u in &m.undershoot {
        assert!((u - 2.0).abs() < 1e-4, "{u}");
    }
    assert!((m.cross_axis(0) - 1.0).abs() < 1e-12);
    let want = a * (0.81 + 1.0 - 1.8 * (w * tau).cos()).sqrt();
    assert!(
        (m.max_error - want).abs() < 1e-3,
        "{} vs {want}",
        m.max_error
    );
    // the first half cycle: |e| grows from 0 to its bound; it is below the whole-run maximum
    assert!(m.first_half_error <= m.max_error + 1e-12 && m.first_half_error > 0.9 * want);
}

#[test]
fn plateaus_are_counted_at_the_peaks_only() {
    let t: Vec<f64> = (0..3000).map(|k| k as f64 * 1e-3).collect();
    // stuck 20 ms right after the peaks at 0.5 s and 1.5 s, and once elsewhere; 2.5 s has no
    // full window in 3 s
    let stuck: Vec<bool> = t
        .iter()
        .map(|t| (0.50..0.52).contains(t) || (1.0..1.03).contains(t) || (1.51..1.52).contains(t))
        .collect();
    assert_eq!(paper::plateaus_after_peaks(&t, &stuck), (2, 2));
    let short: Vec<bool> = t.iter().map(|t| (0.50..0.503).contains(t)).collect();
    assert_eq!(paper::plateaus_after_peaks(&t, &short), (0, 2));
}

/// The table of `e` recomputed from its CSV equals the table printed with it.
fn table_from_csv_matches(e: &Experiment) {
    let rows = paper::rows(e);
    let (_, parsed) = parse_csv(e.name, &csv_of(e));
    let again = paper::rows(&parsed);
    assert_eq!(rows.len(), again.len());
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!(a.quantity, b.quantity);
        // the CSV holds deg to 6 decimals
        let tol = 1e-4 * (1.0 + a.value.abs());
        assert!(
            (a.value - b.value).abs() < tol,
            "{}: table {} vs CSV {}",
            a.quantity,
            a.value,
            b.value
        );
        assert_eq!(a.holds, b.holds, "{}", a.quantity);
    }
}

#[test]
fn open_loop_tables_come_from_the_csv() {
    let cli = Cli {
        duration: 3.0,
        ..Cli::default()
    };
    let e4 = paper::open_loop_experiment("fig4", "t", 0, &cli).unwrap();
    table_from_csv_matches(&e4);
    // and the first row is the largest |theta1 - ref| of the CSV's prototype columns
    let (header, _) = parse_csv("fig4", &csv_of(&e4));
    let text = csv_of(&e4);
    let j_ref = header
        .iter()
        .position(|h| h == "th1_ref_theta1_deg")
        .unwrap();
    let j_pro = header
        .iter()
        .position(|h| h == "th1_proto_theta1_deg")
        .unwrap();
    let max = text
        .lines()
        .skip(1)
        .map(|l| {
            let c: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
            (c[j_pro] - c[j_ref]).abs()
        })
        .fold(0.0, f64::max);
    let rows = paper::rows(&e4);
    assert!(rows[0].quantity.contains("prototype conditions"));
    assert!(
        (rows[0].value - max).abs() < 2e-6,
        "{} vs {max}",
        rows[0].value
    );
    let e5 = paper::open_loop_experiment("fig5", "t", 2, &cli).unwrap();
    table_from_csv_matches(&e5);
}

#[test]
fn servo_table_comes_from_the_csv() {
    let e = paper::servo_experiment(&short()).unwrap();
    table_from_csv_matches(&e);
    // the first-half-cycle row of theta1 is max |theta1 - ref| of the noisy servo for t < 1 s
    let r = &e.runs[0];
    let want =
        e.t.iter()
            .zip(&r.series("proto_servo").theta)
            .zip(&r.reference)
            .filter(|((t, _), _)| **t < 1.0 - 1e-9)
            .map(|((_, th), rf)| (th[0] - rf[0]).to_degrees().abs())
            .fold(0.0, f64::max);
    let row = paper::rows(&e)
        .into_iter()
        .find(|row| {
            row.quantity.starts_with(
                "theta1 driven: driven-angle error in the first half cycle, servo (noise)",
            )
        })
        .unwrap();
    assert!((row.value - want).abs() < 1e-12, "{} vs {want}", row.value);
}
