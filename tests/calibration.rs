//! Calibration (feature `calibration`): recordings and their CSV layout, params files, the
//! excitation, and the fit against virtual rigs whose truth it is not told.

use nalgebra::UnitQuaternion;
use tendon_joint::calibration::fit::UNDETERMINED;
use tendon_joint::calibration::*;
use tendon_joint::control::tracker::TrackerSpec;
use tendon_joint::geometry::rotation::angles_from_quaternion;
use tendon_joint::{Friction, Method};

fn short(duration: f64) -> ExciteOptions {
    ExciteOptions {
        duration,
        ..Default::default()
    }
}

/// Asserts that `fitted`'s whitened residual on `rec` is within 1.05x of `truth`'s on every
/// angle (`what` names the case); returns it.
fn at_the_floor(
    rec: &Recording,
    truth: &RigParams,
    fitted: &RigParams,
    sigma: [f64; 3],
    what: &str,
) -> [f64; 3] {
    let floor = whitened_rms(rec, truth, sigma).unwrap();
    let after = whitened_rms(rec, fitted, sigma).unwrap();
    for i in 0..3 {
        assert!(
            after[i] <= 1.05 * floor[i],
            "{what}, angle {i}: {after:?} vs {floor:?}"
        );
    }
    after
}

/// The largest angle (rad) between two runs' orientations, frame by frame.
fn largest_angle(a: &[UnitQuaternion<f64>], b: &[UnitQuaternion<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x.angle_to(y))
        .fold(0.0, f64::max)
}

/// The geometry and the offsets: the unknowns of the known-stiffness fits.
fn points_and_offsets(u: &Unknown) -> bool {
    matches!(u, Unknown::Point { .. } | Unknown::Offset { .. })
}

#[test]
fn csv_round_trip() {
    let model = RigParams::prototype().model().unwrap();
    let cmds = excite(&model, &short(5.0)).unwrap();
    let truth = RigParams::prototype()
        .perturbed(&Departure::default(), 1)
        .unwrap();
    let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), 2).unwrap();
    assert_eq!(rec.frames.len(), 101); // 0 .. 5 s at 20 Hz
    let text = rec.to_csv_string();
    let back = Recording::from_csv_str(&text, "x.csv").unwrap();
    assert_eq!(back, rec);
}

#[test]
fn csv_errors_name_the_line_and_skip_non_finite_samples() {
    let head = "t,h1,h2,h3,h4,theta1,theta2,theta3\n";
    let ok =
        format!("{head}0,0,0,0,0,,,\n0.05,,,,,0.1,0,0\n0.1,nan,0,0,0,0.2,0,0\n0.15,,,,,inf,0,0\n");
    let rec = Recording::from_csv_str(&ok, "a.csv").unwrap();
    assert_eq!(rec.commands.len(), 1);
    assert_eq!(rec.frames.len(), 2);
    assert_eq!(rec.skipped, 2);
    let cases = [
        (
            format!("{head}0,0,0,0,0,,,\n0.1,0,0,,0,,,\n"),
            "b.csv:3:",
            "filled in part",
        ),
        (
            format!("{head}0.2,0,0,0,0,,,\n0.1,0,0,0,0,,,\n"),
            "b.csv:3:",
            "backwards",
        ),
        (
            format!("{head}0,0,0,0,0,,,\n0.1,0,0\n"),
            "b.csv:3:",
            "cells",
        ),
        (format!("{head}0,0,x,0,0,,,\n"), "b.csv:2:", "`h2` = `x`"),
        (
            "t,h1,h2,h3,h4,speed\n".to_string(),
            "b.csv:1:",
            "unknown column `speed`",
        ),
        ("t,h1,h2,h3\n".to_string(), "b.csv:1:", "N >= 4"),
        (String::new(), "b.csv:0:", "no header"),
    ];
    for (text, at, what) in cases {
        let e = Recording::from_csv_str(&text, "b.csv")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(at) && e.contains(what), "{e}");
    }
}

#[test]
fn params_files_round_trip_and_name_the_file() {
    let dir = std::env::temp_dir().join(format!("tj-cal-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let registered = Departure {
        registration: 0.05,
        ..Default::default()
    };
    let truth = RigParams::prototype().perturbed(&registered, 4).unwrap();
    assert!(!truth.params.registration.is_identity());
    for name in ["rig.toml", "rig.json"] {
        let p = dir.join(name);
        truth.save(&p).unwrap();
        assert_eq!(RigParams::load(&p).unwrap(), truth, "{name}");
    }
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "ea = -1\n").unwrap();
    let e = RigParams::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.toml"), "{e}");
    let mut short_offsets = truth.clone();
    short_offsets.params.actuator_offsets.pop();
    let e = short_offsets.model().unwrap_err().to_string();
    assert!(e.contains("h0_1") && e.contains("one per tendon"), "{e}");
    let mut turned = truth.clone();
    turned.params.registration.marker[1] = f64::NAN;
    let e = turned.model().unwrap_err().to_string();
    assert!(e.contains("registration.marker[1]"), "{e}");
    turned.params.registration.marker = [4.0, 0.0, 0.0];
    let e = turned.model().unwrap_err().to_string();
    assert!(e.contains("registration.marker") && e.contains("pi"), "{e}");
    // a misspelt key is refused by name, not dropped (the offsets would have read as zero)
    let text = std::fs::read_to_string(dir.join("rig.toml")).unwrap();
    assert!(text.contains("actuator_offsets"));
    let misspelt = dir.join("misspelt.toml");
    std::fs::write(
        &misspelt,
        text.replace("actuator_offsets", "actuator_offset"),
    )
    .unwrap();
    let e = RigParams::load(&misspelt).unwrap_err().to_string();
    assert!(
        e.contains("misspelt.toml") && e.contains("actuator_offset"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_truth_of_another_rig_and_a_zero_nominal_damping_are_refused_by_name() {
    let nominal = RigParams::prototype();
    let mut six = nominal.clone();
    let l = &nominal.params.layout;
    let (mut o, mut i) = (l.origins().to_vec(), l.insertions().to_vec());
    o.extend_from_slice(&l.origins()[..2]);
    i.extend_from_slice(&l.insertions()[..2]);
    six.params.layout = tendon_joint::Layout::new(l.radius(), o, i).unwrap();
    let unknowns = FitOptions::for_rig(&nominal).unknowns;
    let e = in_gauge(&six, &nominal, &unknowns).unwrap_err().to_string();
    assert!(e.contains("6 tendons") && e.contains("4"), "{e}");

    let cmds = excite(&nominal.model().unwrap(), &short(5.0)).unwrap();
    let rec = record_virtual(&nominal, &cmds, &TrackerSpec::paper(), 2).unwrap();
    let mut undamped = nominal.clone();
    undamped.params.damping = tendon_joint::Vec3::zeros();
    let opts = FitOptions::for_rig(&undamped);
    // the fit scales B by a factor: from 0 it was NaN ("B_x = NaN is invalid")
    let e = calibrate(&rec, &undamped, &opts).unwrap_err().to_string();
    assert!(e.contains("B_x") && e.contains("--fix B"), "{e}");
    let e = whitened_rms(&rec, &nominal, [0.0, 1e-3, 1e-3])
        .unwrap_err()
        .to_string();
    assert!(e.contains("sigma[1]"), "{e}");
}

#[test]
fn excitation_keeps_the_limits_and_starts_and_ends_at_home() {
    let model = RigParams::prototype().model().unwrap();
    let opts = short(20.0);
    let cmds = excite(&model, &opts).unwrap();
    assert_eq!(cmds.len(), 20_001);
    for w in cmds.windows(2) {
        for (a, b) in w[0].h.iter().zip(&w[1].h) {
            assert!(b.abs() <= opts.pos_limit);
            assert!((b - a).abs() / opts.dt <= opts.rate_limit);
        }
    }
    let (start, _) = tendon_joint::calibration::excite::reference(&opts, 0.0);
    let (end, _) = tendon_joint::calibration::excite::reference(&opts, opts.duration);
    assert_eq!(start, [0.0; 3]);
    assert_eq!(end, [0.0; 3]);
    // every axis moves: at least half its amplitude somewhere
    let mut peak = [0.0f64; 3];
    for k in 0..=2000 {
        let (th, _) = tendon_joint::calibration::excite::reference(&opts, k as f64 * 0.01);
        for i in 0..3 {
            peak[i] = peak[i].max(th[i].abs());
        }
    }
    assert!(
        peak[0] > 0.5 * opts.tilt && peak[1] > 0.5 * opts.tilt && peak[2] > 0.5 * opts.roll,
        "{peak:?}"
    );
    // a limit the trajectory would break is refused and named, never clamped
    let tight = ExciteOptions {
        pos_limit: 1e-3,
        ..opts
    };
    let e = excite(&model, &tight).unwrap_err().to_string();
    assert!(e.starts_with("--pos-limit"), "{e}");
    let fast = ExciteOptions {
        rate_limit: 1e-3,
        ..opts
    };
    let e = excite(&model, &fast).unwrap_err().to_string();
    assert!(e.starts_with("--rate-limit"), "{e}");
}

/// With EA, B and the gravity moment known, the geometry and the offsets are recovered: every
/// determined estimate within 3 standard errors of the truth, the residual down to the truth's.
#[test]
fn recovers_points_and_offsets_when_the_stiffness_is_known() {
    let nominal = RigParams::prototype();
    let cmds = excite(&nominal.model().unwrap(), &short(20.0)).unwrap();
    for seed in [3, 5] {
        let truth = frictionless(&nominal, 0.0, Departure::default().point, seed);
        let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), seed + 100).unwrap();
        let (start, opts) = known_stiffness(&nominal, &truth, points_and_offsets, false);
        let rep = calibrate(&rec, &start, &opts).unwrap();
        let determined = within_3_se_or_undetermined(&opts.unknowns, &rep, &truth, &start);
        // 20 s determine every offset and some of the 16 point coordinates (the rest are reported
        // undetermined, and checked above to be beyond the bound)
        assert!(
            rep.estimates[16..].iter().all(|e| e.value.is_some()),
            "seed {seed}: an offset undetermined"
        );
        assert!(determined > 4, "seed {seed}: {determined} of 20 determined");
        let after = at_the_floor(&rec, &truth, &rep.rig, opts.sigma, &format!("seed {seed}"));
        let before = whitened_rms(&rec, &start, opts.sigma).unwrap();
        // over the three angles: with a pretension of 12 N or more, the start's roll alone is
        // already near the floor for seed 5 (1.16 against 1.02, whitened, at 12-20 N)
        let total = |x: [f64; 3]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(
            total(before) > 1.5 * total(after),
            "seed {seed}: {before:?} -> {after:?}"
        );
    }
}

/// Orientation alone at the tracker's 20 Hz cannot tell the tendons' stiffness from the link's
/// gravity moment (statics scale with their ratio, and the tendon modes are far above the frame
/// rate): the report says so instead of printing values.
#[test]
fn stiffness_and_gravity_moment_are_reported_undetermined() {
    let nominal = RigParams::prototype();
    let cmds = excite(&nominal.model().unwrap(), &short(10.0)).unwrap();
    let truth = frictionless(&nominal, 0.0, Departure::default().point, 3);
    let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), 9).unwrap();
    let rep = calibrate(&rec, &nominal, &FitOptions::for_rig(&nominal)).unwrap();
    let ea = rep.estimates.iter().find(|e| e.name == "EA").unwrap();
    assert_eq!(ea.value, None);
    assert_eq!(ea.standard_error, None);
    assert!(rep
        .undetermined
        .iter()
        .any(|c| c.terms.iter().any(|t| t.0 == "EA")
            && c.terms.iter().any(|t| t.0.starts_with("mc_"))));
    // the determined part still fits: the residual falls to the truth's floor
    let sigma = FitOptions::for_rig(&nominal).sigma;
    at_the_floor(&rec, &truth, &rep.rig, sigma, "all free");
}

/// The gauge's symmetry, checked on the dynamics: a rig and the same rig in the registration's
/// gauge ([`in_gauge`]: the points' best-fit rotation moved into the registration, with c, the
/// inertia and gravity) show the tracker the same orientations, although every point moved.
#[test]
fn a_rig_in_the_registration_gauge_shows_the_tracker_the_same_motion() {
    let (nominal, cmds, mut truth) = registered_rig(6.0, Departure::default().point, 3);
    // tight, so that the integrator's error (1.4e-6 rad at its default rtol 1e-4 on the
    // excitation's 30 deg; 2e-15 rad at 1e-9) does not hide a broken symmetry
    truth.params.tolerance.rtol = 1e-9;
    let mut unknowns = Unknown::all(4, false);
    unknowns.extend(Unknown::registration());
    let gauged = in_gauge(&truth, &nominal, &unknowns).unwrap();
    let times: Vec<f64> = (0..120).map(|k| 0.05 * k as f64).collect();
    let a = predict_seen(&truth, &cmds, &times).unwrap();
    let b = predict_seen(&gauged, &cmds, &times).unwrap();
    let worst = largest_angle(&a, &b);
    assert!(
        worst < 1e-9,
        "the gauge moved what the tracker sees by {worst} rad"
    );
    // and the points did move: the gauge is not the identity here
    let moved = truth
        .params
        .layout
        .insertions()
        .iter()
        .zip(gauged.params.layout.insertions())
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max);
    assert!(moved > 1e-4, "{moved}");
    // in the gauge, the points' best-fit rotation from the nominal is the identity
    for frame in [Tracked::Base, Tracked::Marker] {
        let w = tendon_joint::calibration::unknowns::points_rotation(&gauged, &nominal, frame);
        assert!(w.norm() < 1e-9, "{frame:?}: {w:?}");
    }
}

/// The registration fitted with the points and offsets (`calibrate --registration`), on a rig
/// whose tracker is turned by up to 4 deg at both ends: the fit fixes the gauge on the points'
/// best-fit rotation, every estimate it calls determined is within 3 standard errors of the truth
/// in that gauge, what it cannot determine from 20 s is reported so, and the residual falls to
/// the truth's floor.
#[test]
fn the_registration_with_every_point_free_is_fitted_in_the_points_gauge() {
    let (nominal, cmds, truth) = registered_rig(20.0, Departure::default().point, 5);
    let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), 105).unwrap();
    let (start, opts) = known_stiffness(&nominal, &truth, points_and_offsets, true);
    let rep = calibrate(&rec, &start, &opts).unwrap();
    assert!(rep.gauge.contains("best-fit rotation"), "{}", rep.gauge);
    let seen_truth = in_gauge(&truth, &start, &opts.unknowns).unwrap();
    within_3_se_or_undetermined(&opts.unknowns, &rep, &seen_truth, &start);
    at_the_floor(&rec, &truth, &rep.rig, opts.sigma, "registration");
}

/// The registration fitted where the layout is known (from CAD, say) and only the tracker and
/// the offsets are not: the points set the gauge, and the six registration angles of a tracker
/// turned by up to 4 deg at both ends are determined from 20 s, each within 3 standard errors
/// (seeds 3 and 5).
#[test]
fn the_registration_of_a_known_layout_is_determined() {
    for seed in [3, 5] {
        let (nominal, cmds, truth) = registered_rig(20.0, 0.0, seed);
        let rec = record_virtual(&truth, &cmds, &TrackerSpec::paper(), seed + 100).unwrap();
        let (start, opts) = known_stiffness(
            &nominal,
            &truth,
            |u| matches!(u, Unknown::Offset { .. }),
            true,
        );
        let rep = calibrate(&rec, &start, &opts).unwrap();
        assert!(!rep.gauge.contains("best-fit rotation"), "{}", rep.gauge);
        within_3_se_or_undetermined(&opts.unknowns, &rep, &truth, &start);
        for (u, e) in opts.unknowns.iter().zip(&rep.estimates) {
            if matches!(u, Unknown::Registration { .. }) {
                assert!(e.value.is_some(), "seed {seed}: {} undetermined", e.name);
            }
        }
    }
}

/// `nominal` departed as `excite`'s acceptance case has it (the defaults of [`Departure`], the
/// points by up to `point` m), friction off, the tracker turned by up to `registration` rad.
fn frictionless(nominal: &RigParams, registration: f64, point: f64, seed: u64) -> RigParams {
    let departure = Departure {
        point,
        friction: Friction::OFF,
        registration,
        ..Default::default()
    };
    nominal.perturbed(&departure, seed).unwrap()
}

/// A rig whose tracker is turned by up to 4 deg at both ends (points displaced by up to `point`
/// m), and `seconds` of `excite` for it.
fn registered_rig(
    seconds: f64,
    point: f64,
    seed: u64,
) -> (RigParams, Vec<CommandSample>, RigParams) {
    let nominal = RigParams::prototype();
    let cmds = excite(&nominal.model().unwrap(), &short(seconds)).unwrap();
    let truth = frictionless(&nominal, 4f64.to_radians(), point, seed);
    (nominal, cmds, truth)
}

/// Fit options for the unknowns `keep` keeps (and the registration's, with `registration`), from
/// the nominal rig with the truth's EA and B.
fn known_stiffness(
    nominal: &RigParams,
    truth: &RigParams,
    keep: fn(&Unknown) -> bool,
    registration: bool,
) -> (RigParams, FitOptions) {
    let mut start = nominal.clone();
    start.params.ea = truth.params.ea;
    start.params.damping = truth.params.damping;
    let mut opts = FitOptions::for_rig(&start);
    opts.unknowns.retain(keep);
    if registration {
        opts.unknowns.extend(Unknown::registration());
    }
    (start, opts)
}

/// Asserts that each estimate is within 3 standard errors of `truth`, or reported undetermined
/// beyond the bound; prints the report. Returns how many were determined.
fn within_3_se_or_undetermined(
    unknowns: &[Unknown],
    rep: &CalibrationReport,
    truth: &RigParams,
    start: &RigParams,
) -> usize {
    let mut determined = 0;
    for c in &rep.undetermined {
        println!(
            "undetermined ({:.3} prior ranges): {:?}",
            c.relative_error, c.terms
        );
    }
    for (u, e) in unknowns.iter().zip(&rep.estimates) {
        let t = u.value(truth, start);
        println!(
            "{:12} {:?} +/- {:?}, truth {t:.4e}",
            e.name, e.value, e.standard_error
        );
        if let (Some(v), Some(se)) = (e.value, e.standard_error) {
            assert!((v - t).abs() <= 3.0 * se, "{}: {v} vs {t} +/- {se}", e.name);
            determined += 1;
        } else {
            assert!(e.relative_error > UNDETERMINED, "{}", e.name);
        }
    }
    determined
}

#[test]
fn an_idle_start_is_dropped() {
    let c = |t: f64, h: f64| CommandSample { t, h: vec![h; 4] };
    let mut rec = Recording {
        commands: vec![
            c(0.0, 0.0),
            c(0.1, 0.0),
            c(0.2, 0.0),
            c(0.3, 1e-4),
            c(0.4, 2e-4),
        ],
        ..Default::default()
    };
    assert_eq!(rec.trim_idle_start(), 3);
    assert_eq!(rec.commands[0], c(0.3, 1e-4));
    assert_eq!(rec.trim_idle_start(), 0); // moving from the first command on: nothing to drop
    let mut moving = Recording {
        commands: vec![c(0.0, 1e-4), c(0.1, 2e-4)],
        ..Default::default()
    };
    assert_eq!(moving.trim_idle_start(), 0);
}

/// The whitened norm (over frames and angles, in tracker sigmas) of how far `rig`'s predicted
/// orientations for `commands` move from `base`'s, at the paper's 20 Hz frame times, with both
/// integrated at rtol 1e-8 so that the integrator's own error does not count.
fn seen_change(
    rig: &RigParams,
    base: &RigParams,
    commands: &[CommandSample],
    sigma: [f64; 3],
) -> f64 {
    let tight = |r: &RigParams| {
        let mut r = r.clone();
        r.params = r.params.with_tolerance(Method::Dopri5, 1e-8, 1e-10);
        r
    };
    let (rig, base) = (&tight(rig), &tight(base));
    let (t0, t1) = (commands[0].t, commands.last().unwrap().t);
    let times: Vec<f64> = (0..)
        .map(|k| t0 + 0.05 * k as f64)
        .take_while(|&t| t <= t1)
        .collect();
    let (a, b) = (
        predict_seen(rig, commands, &times).unwrap(),
        predict_seen(base, commands, &times).unwrap(),
    );
    let mut s = 0.0;
    for (a, b) in a.iter().zip(&b) {
        let (a, b) = (angles_from_quaternion(a), angles_from_quaternion(b));
        s += (0..3)
            .map(|i| ((a[i] - b[i]) / sigma[i]).powi(2))
            .sum::<f64>();
    }
    s.sqrt()
}

/// A recording that does not move roll (20 s of `excite --roll 0`, seed 3, EA and B known, the
/// points and offsets fitted): the report names as undetermined the combinations that only roll
/// motion shows, instead of inventing values for them. Checked on the dynamics, independently of
/// the fit's finite differences: a step along each named combination, from the optimum in the
/// fit's coordinates,
/// - moves the roll-less commands' predicted orientations by `s / SE` per prior range (whitened),
///   as the report's standard error says, within 0.7-1.4x (s, the residual per degree of freedom,
///   is about 1 at the noise floor);
/// - moves those of 20 s of `excite` with its 10 deg of roll at least 10 times as much, summed
///   over the named combinations: roll motion is what would determine them.
#[test]
fn a_recording_without_roll_reports_what_only_roll_shows() {
    let nominal = RigParams::prototype();
    let model = nominal.model().unwrap();
    let no_roll = excite(
        &model,
        &ExciteOptions {
            duration: 20.0,
            roll: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    let rolling = excite(&model, &short(20.0)).unwrap();
    let truth = frictionless(&nominal, 0.0, Departure::default().point, 3);
    let rec = record_virtual(&truth, &no_roll, &TrackerSpec::paper(), 103).unwrap();
    let (start, opts) = known_stiffness(&nominal, &truth, points_and_offsets, false);
    let rep = calibrate(&rec, &start, &opts).unwrap();
    within_3_se_or_undetermined(&opts.unknowns, &rep, &truth, &start);
    // at the optimum, in the fit's own coordinates
    use tendon_joint::calibration::unknowns::apply;
    let z: Vec<f64> = opts
        .unknowns
        .iter()
        .map(|u| u.z_of(&rep.rig, &start))
        .collect();
    let at = apply(&start, &opts.unknowns, &z).unwrap();
    let (mut without, mut with) = (0.0, 0.0);
    assert!(!rep.undetermined.is_empty());
    for c in &rep.undetermined {
        let step: Vec<f64> = z.iter().zip(&c.vector).map(|(z, v)| z + 0.1 * v).collect();
        let moved = apply(&start, &opts.unknowns, &step).unwrap();
        let (d0, d1) = (
            10.0 * seen_change(&moved, &at, &no_roll, opts.sigma),
            10.0 * seen_change(&moved, &at, &rolling, opts.sigma),
        );
        println!(
            "{:.2} prior ranges: without roll {d0:.3} sigma per prior range, with {d1:.3}: {}",
            c.relative_error, c.words
        );
        let consistent = d0 * c.relative_error;
        assert!(
            (0.7..=1.4).contains(&consistent),
            "{consistent}: {}",
            c.words
        );
        without += d0 * d0;
        with += d1 * d1;
    }
    assert!(with >= 10.0 * without, "{with} vs {without}");
}

/// The change of `rig`'s predictions over `cmds` at `times` when EA grows by the factor
/// `exp(step)` (a forward difference, per unit of log EA; rad, 3 per frame), integrated as `how`
/// says (the model's own integrator at `rtol`, atol 1e-6, DOPRI5 or as `method`).
fn ea_difference(
    rig: &RigParams,
    cmds: &[CommandSample],
    times: &[f64],
    how: Integration,
    method: Method,
    rtol: f64,
) -> Vec<f64> {
    let sim = |r: &RigParams| {
        let mut r = r.clone();
        r.params.tolerance.method = method;
        r.params.tolerance.rtol = rtol;
        r.params.tolerance.atol = 1e-6;
        predict_seen_with(&r, cmds, times, how).unwrap()
    };
    let step = 5e-4; // FitOptions' forward step, 1e-3 prior ranges of log EA
    let mut plus = rig.clone();
    plus.params.ea *= f64::exp(step);
    sim(rig)
        .iter()
        .zip(&sim(&plus))
        .flat_map(|(a, b)| {
            let d = (a.inverse() * b).scaled_axis() / step;
            [d.x, d.y, d.z]
        })
        .collect()
}

#[test]
fn the_fits_integration_is_accurate_and_smooth_in_the_parameters() {
    // seed 3's truth over 20 s of excite, at the paper's tracker's frames
    let truth = frictionless(&RigParams::prototype(), 0.0, 1e-3, 3);
    let cmds = excite(&truth.model().unwrap(), &short(20.0)).unwrap();
    let times: Vec<f64> = (0..=400).map(|k| k as f64 / 20.0).collect();
    let tight = |r: &RigParams| {
        let mut r = r.clone();
        r.params.tolerance.method = Method::Dopri5;
        r.params.tolerance.rtol = 1e-10;
        r.params.tolerance.atol = 1e-12;
        predict_seen(&r, &cmds, &times).unwrap()
    };
    let reference = tight(&truth);
    let fixed = predict_seen_with(&truth, &cmds, &times, fit::FIT_INTEGRATION).unwrap();
    let err = largest_angle(&fixed, &reference);
    assert!(
        err < 1e-7,
        "the fit's integration is {err:.2e} rad from DOPRI5 at 1e-10"
    );
    // a finite difference in EA (the weakest direction, 1e-2 rad per unit of log EA) against
    // DOPRI5's at rtol 1e-10: the fit's is within 1e-3 of it, the error-controlled exponential
    // method's (Auto at the default rtol 1e-5) is not
    let want = ea_difference(
        &truth,
        &cmds,
        &times,
        Integration::Model,
        Method::Dopri5,
        1e-10,
    );
    let off = |d: &[f64]| {
        let e: f64 = d.iter().zip(&want).map(|(a, b)| (a - b).powi(2)).sum();
        (e / want.iter().map(|b| b * b).sum::<f64>()).sqrt()
    };
    let fit = off(&ea_difference(
        &truth,
        &cmds,
        &times,
        fit::FIT_INTEGRATION,
        Method::Auto,
        1e-5,
    ));
    let adaptive = off(&ea_difference(
        &truth,
        &cmds,
        &times,
        Integration::Model,
        Method::Auto,
        1e-5,
    ));
    eprintln!(
        "the fit's integration: {err:.2e} rad from DOPRI5 at 1e-10; its EA difference {fit:.2e} off, the adaptive exponential method's {adaptive:.2e}"
    );
    assert!(fit < 1e-3, "the fit's difference is {fit:.2e} off");
    assert!(adaptive > 10.0 * fit, "{adaptive:.2e} against {fit:.2e}");
}
