//! The calibration subcommands: `excite` (a command trajectory that makes the rig's unknowns
//! observable) and `calibrate` (the rig's parameters from a recording).

use crate::args::{CalibrateArgs, ExciteArgs, FmuParamFiles, TruthArgs};
use crate::output::{print_value, CliResult};
use modeldescription::Start;
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use tendon_joint::calibration::{
    calibrate as fit, excite as make_excitation, in_gauge, predict_seen, Departure, ExciteOptions,
    FitOptions, Recording, RigParams, Unknown,
};
use tendon_joint::Params;

/// Plots the recording's angles (the usable frames) against those the nominal and the calibrated
/// model predict for its commands, as their trackers see them ([`predict_seen`]): the residual before and after. Returns the file.
fn plot_residuals(
    path: &std::path::Path,
    rec: &Recording,
    nominal: &RigParams,
    report: &tendon_joint::calibration::CalibrationReport,
) -> CliResult<String> {
    use tendon_joint::geometry::rotation::angles_from_quaternion;
    let frames = rec.usable_frames();
    let t: Vec<f64> = frames.iter().map(|f| f.t).collect();
    let measured: Vec<[f64; 3]> = frames.iter().map(|f| f.theta).collect();
    let angles = |rig: &RigParams| -> CliResult<Vec<[f64; 3]>> {
        Ok(predict_seen(rig, &rec.commands, &t)?
            .iter()
            .map(angles_from_quaternion)
            .collect())
    };
    let (before, after) = (angles(nominal)?, angles(&report.rig)?);
    let label = |what: &str, r: [f64; 3]| {
        format!(
            "{what}: residual {:.3} / {:.3} / {:.3} deg RMS",
            r[0], r[1], r[2]
        )
    };
    let (nominal_label, calibrated_label) = (
        label("nominal", report.residual_before_deg),
        label("calibrated", report.residual_after_deg),
    );
    let title = format!("{} frames: measured and predicted", t.len());
    tendon_joint_cli::plot::plot_angle_runs(
        path,
        "tendon-joint calibrate",
        &[tendon_joint_cli::plot::AngleRun {
            title: &title,
            t: &t,
            reference: &measured,
            reference_label: "measured",
            series: vec![(&nominal_label, &before), (&calibrated_label, &after)],
            driven: None,
        }],
    )
    .map_err(|e| format!("--plot {}: {e}", path.display()))?;
    Ok(path.display().to_string())
}

/// Writes `params` as the TendonJoint FMU's start values: `start_values` a JSON object {name:
/// value} (fmpy's `start_values`), `ssv` an SSP parameter set; both from the FMU's variable table
/// ([`modeldescription::plant::physical_parameters`]), so that they name what the FMU has.
/// Returns the files written.
fn write_fmu_parameters(
    params: &Params,
    name: &str,
    files: &FmuParamFiles,
) -> CliResult<Vec<String>> {
    let FmuParamFiles { start_values, ssv } = files;
    if start_values.is_none() && ssv.is_none() {
        return Ok(Vec::new());
    }
    let vars = modeldescription::plant::physical_parameters(params)
        .map_err(|e| format!("--start-values / --ssv: {e}"))?;
    let write = |path: &PathBuf, text: String| -> CliResult<String> {
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
        Ok(path.display().to_string())
    };
    let mut written = Vec::new();
    if let Some(path) = start_values {
        let mut map = serde_json::Map::new();
        for v in &vars {
            let value = match &v.start {
                Some(Start::Real(x)) => json!(x),
                Some(Start::Boolean(b)) => json!(b),
                Some(Start::String(s)) => json!(s),
                None => continue,
            };
            map.insert(v.name.clone(), value);
        }
        let text = serde_json::to_string_pretty(&serde_json::Value::Object(map))? + "\n";
        written.push(write(path, text)?);
    }
    if let Some(path) = ssv {
        written.push(write(path, modeldescription::xml::ssv(name, &vars))?);
    }
    Ok(written)
}

/// `excite`: the excitation's commands as CSV (t,h1..hN).
pub fn excite(params: Params, args: &ExciteArgs, json: bool) -> CliResult {
    let rig = RigParams::nominal(params);
    let model = rig.model()?;
    let opts = ExciteOptions {
        duration: args.duration,
        dt: args.dt,
        tilt: args.tilt.to_radians(),
        roll: args.roll.to_radians(),
        pretension: [args.pretension[0], args.pretension[1]],
        ramp: args.ramp,
        pos_limit: args.pos_limit,
        rate_limit: args.rate_limit,
        seed: args.seed,
    };
    let commands = make_excitation(&model, &opts)?;
    let rec = Recording {
        commands,
        ..Default::default()
    };
    rec.save_csv(&args.out)?;
    let max_h = rec
        .commands
        .iter()
        .flat_map(|c| c.h.iter())
        .fold(0.0f64, |m, h| m.max(h.abs()));
    let max_rate = rec
        .commands
        .windows(2)
        .flat_map(|w| {
            w[0].h
                .iter()
                .zip(&w[1].h)
                .map(|(a, b)| (b - a).abs() / (w[1].t - w[0].t))
        })
        .fold(0.0f64, f64::max);
    print_value(
        &json!({
            "out": args.out.display().to_string(),
            "commands": rec.commands.len(),
            "duration_s": args.duration,
            "max_abs_h_m": max_h,
            "max_rate_m_per_s": max_rate,
        }),
        json,
    );
    Ok(())
}

/// `calibrate`: fits the rig's unknowns to a recording, writes the params file and reports.
pub fn calibrate(params: Params, args: &CalibrateArgs, json: bool) -> CliResult {
    let rig = RigParams::nominal(params);
    let mut rec = load_recording(&args.recording, &args.rig_id)?;
    let idle = rec.trim_idle_start();
    let mut opts = FitOptions::for_rig(&rig);
    if !(args.rtol.is_finite() && args.rtol > 0.0 && args.rtol <= 0.1) {
        return Err(format!("--rtol = {}: must be in (0, 0.1]", args.rtol).into());
    }
    opts.rtol = args.rtol;
    if args.registration {
        opts.unknowns.extend(Unknown::registration());
    }
    opts.fix(&args.fix)?;
    // the truth in the fit's gauge (the same rig, with the points' rotation moved into the
    // registration when the fit holds it on the points)
    let truth = args
        .truth
        .as_deref()
        .map(|p| -> Result<RigParams, String> {
            let t = RigParams::load(p).map_err(|e| e.to_string())?;
            in_gauge(&t, &rig, &opts.unknowns).map_err(|e| format!("--truth {}: {e}", p.display()))
        })
        .transpose()?;
    let start = Instant::now();
    let report = fit(&rec, &rig, &opts)?;
    let wall = start.elapsed().as_secs_f64();
    let undetermined: Vec<&str> = report
        .estimates
        .iter()
        .filter(|e| e.value.is_none())
        .map(|e| e.name.as_str())
        .collect();
    let text = report
        .rig
        .to_text(args.out.extension().is_some_and(|e| e == "json"));
    let text = if args.out.extension().is_some_and(|e| e == "json") {
        text
    } else {
        format!(
            "# calibrated by `tendon-joint calibrate {}` ({} frames)\n# not determined by the recording, left where the fit's weak prior held them: {}\n{text}",
            args.recording.display(),
            report.frames,
            if undetermined.is_empty() { "none".to_string() } else { undetermined.join(", ") }
        )
    };
    std::fs::write(&args.out, text).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mut also = write_fmu_parameters(
        &report.rig.params,
        &format!("calibrated from {}", args.recording.display()),
        &args.fmu_files,
    )?;
    // (true value, (estimate - truth) / standard error) of each unknown, with --truth
    let against: Vec<Option<(f64, Option<f64>)>> = opts
        .unknowns
        .iter()
        .zip(&report.estimates)
        .map(|(u, e)| {
            truth.as_ref().map(|t| {
                let v = u.value(t, &rig);
                (v, e.value.zip(e.standard_error).map(|(x, se)| (x - v) / se))
            })
        })
        .collect();
    if let Some(path) = &args.plot {
        also.push(plot_residuals(path, &rec, &rig, &report)?);
    }
    if let Some(path) = &args.plot_estimates {
        let rows: Vec<tendon_joint_cli::plot::EstimateError> = report
            .estimates
            .iter()
            .zip(&against)
            .filter_map(|(e, a)| {
                let (t, _) = (*a)?;
                Some(tendon_joint_cli::plot::EstimateError {
                    name: &e.name,
                    unit: e.unit,
                    error: e.value? - t,
                    standard_error: e.standard_error?,
                })
            })
            .collect();
        tendon_joint_cli::plot::plot_estimates(
            path,
            &format!(
                "{}: determined estimates against the truth ({} of {})",
                args.recording.display(),
                rows.len(),
                report.estimates.len()
            ),
            &rows,
        )
        .map_err(|e| format!("--plot-estimates {}: {e}", path.display()))?;
        also.push(path.display().to_string());
    }
    if json {
        let mut v = serde_json::to_value(&report)?;
        if truth.is_some() {
            for (e, a) in v["estimates"]
                .as_array_mut()
                .expect("estimates are a list")
                .iter_mut()
                .zip(&against)
            {
                let (t, dev) = a.expect("a truth for every unknown");
                e["truth"] = json!(t);
                e["deviation_in_standard_errors"] = json!(dev);
            }
        }
        v["wall_s"] = json!(wall);
        v["idle_commands_dropped"] = json!(idle);
        v["out"] = json!(args.out.display().to_string());
        v["also_written"] = json!(also);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} frames ({} skipped; {idle} idle commands before the first move dropped), {} evaluations in {wall:.1} s: {}",
            report.frames, report.skipped, report.evaluations, report.termination
        );
        println!(
            "residual RMS (deg)  before {:.3} {:.3} {:.3}  after {:.3} {:.3} {:.3}",
            report.residual_before_deg[0],
            report.residual_before_deg[1],
            report.residual_before_deg[2],
            report.residual_after_deg[0],
            report.residual_after_deg[1],
            report.residual_after_deg[2]
        );
        for (e, a) in report.estimates.iter().zip(&against) {
            let vs_truth = match a {
                Some((t, Some(dev))) => format!("; truth {t:+.6e}, {dev:+.2} standard errors off"),
                Some((t, None)) => format!("; truth {t:+.6e}"),
                None => String::new(),
            };
            match (e.value, e.standard_error) {
                (Some(v), Some(se)) => println!(
                    "{:8} {v:+.6e} +/- {se:.2e} {} (nominal {:+.6e}{vs_truth})",
                    e.name, e.unit, e.nominal
                ),
                _ => println!(
                    "{:8} not determined by this recording (standard error {:.2} prior ranges; nominal {:+.6e} {}{vs_truth})",
                    e.name, e.relative_error, e.nominal, e.unit
                ),
            }
        }
        for c in &report.undetermined {
            println!("{}", c.words);
        }
        println!("gauge: {}", report.gauge);
        println!("wrote {}", args.out.display());
        for f in &also {
            println!("wrote {f}");
        }
    }
    Ok(())
}

/// `truth`: a virtual rig's hidden truth, written as a params file.
pub fn truth(params: Params, args: &TruthArgs, json: bool) -> CliResult {
    let rig = RigParams::nominal(params);
    for (name, v) in [
        ("--point", args.point),
        ("--offset", args.offset),
        ("--ea-factor", args.ea_factor),
        ("--damping-factor", args.damping_factor),
        ("--registration", args.registration),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(format!("{name} = {v}: must be finite and >= 0").into());
        }
    }
    let departure = Departure {
        point: args.point,
        offset: args.offset,
        ea_factor: args.ea_factor,
        damping_factor: args.damping_factor,
        friction: tendon_joint::Friction {
            mu_static: args.friction[0],
            mu_kinetic: args.friction[1],
        },
        registration: args.registration.to_radians(),
    };
    let truth = rig.perturbed(&departure, args.seed)?;
    truth.save(&args.out)?;
    let also = write_fmu_parameters(
        &truth.params,
        &format!("hidden truth, seed {}", args.seed),
        &args.fmu_files,
    )?;
    print_value(
        &json!({
            "out": args.out.display().to_string(),
            "seed": args.seed,
            "offsets": truth.offsets(),
            "also_written": also,
            "EA": truth.params.ea,
            "registration": truth.params.registration,
        }),
        json,
    );
    Ok(())
}

/// A recording from an MCAP file (by extension) or a CSV file.
///
/// From MCAP, the rig's own streams on its own clock: `measured/tendon` (the positions its
/// actuators hold) are the commands and `measured/joint` (its tracker's angles) the frames, each
/// at its payload's `t`. A sample that is not a valid payload (the protocol refuses non-finite
/// numbers) is skipped and counted, and so is a sample whose t does not advance.
fn load_recording(path: &std::path::Path, rig: &str) -> CliResult<Recording> {
    if path.extension().is_none_or(|e| e != "mcap") {
        return Ok(Recording::load_csv(path)?);
    }
    use tendon_joint_bridge::protocol::decode;
    use tendon_joint_bridge::{JointSample, Keys, TendonSample};
    let name = path.display();
    let keys = Keys::new(rig).map_err(|e| format!("--rig-id: {e}"))?;
    let bytes = std::fs::read(path).map_err(|e| format!("{name}: {e}"))?;
    let messages =
        tendon_joint_bridge::recording::read_mcap(&bytes).map_err(|e| format!("{name}: {e}"))?;
    let mut rec = Recording::default();
    for m in &messages {
        if *m.topic == *keys.measured_tendon {
            match decode::<TendonSample>(&m.topic, &m.data) {
                Ok(p) => {
                    rec.push_command(p.t, &p.h);
                }
                Err(_) => rec.skipped += 1,
            }
        } else if *m.topic == *keys.measured_joint {
            match decode::<JointSample>(&m.topic, &m.data) {
                Ok(p) => {
                    rec.push_frame(p.t, p.theta);
                }
                Err(_) => rec.skipped += 1,
            }
        }
    }
    for (key, n) in [
        (&keys.measured_tendon, rec.commands.len()),
        (&keys.measured_joint, rec.frames.len()),
    ] {
        if n == 0 {
            return Err(format!("{name}: no channel {key} with samples (--rig-id {rig})").into());
        }
    }
    Ok(rec)
}
