//! The design-time analyses: `workspace`, `layout optimize`, `sensitivity`.

use crate::args::{finite, model_for, vec3, OptimizeArgs, SensitivityArgs, WorkspaceArgs};
use crate::output::{print_value, CliResult};
use serde_json::{json, Value};
use std::time::Instant;
use tendon_joint::scenario::Scenario;
use tendon_joint::statics::require_closure_at_home;
use tendon_joint::{Layout, Params, Vec3};
use tendon_joint_cli::{plot, progress};

/// `workspace`: the force-closure workspace over SO(3), its tilt cones and tilt maps.
pub fn workspace(layout: &Layout, args: &WorkspaceArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::workspace::{
        monte_carlo_fraction, tilt_cone, tilt_maps, ConeOptions, TensionBounds, WorkspaceGrid,
    };
    if args.grid < 3 || args.grid % 2 == 0 || args.grid > 1001 {
        return Err(format!("--grid = {}: must be odd and in 3..=1001", args.grid).into());
    }
    let roll = finite(args.roll, "--roll")?;
    if !(0.0..=180.0).contains(&roll) {
        return Err(format!("--roll = {roll} deg: must be in 0..=180").into());
    }
    let max_tilt = finite(args.max_tilt, "--max-tilt")?;
    if !(max_tilt > 0.0 && max_tilt <= 180.0) {
        return Err(format!("--max-tilt = {max_tilt} deg: must be in (0, 180]").into());
    }
    let extent = finite(args.extent, "--extent")?;
    if !(extent > 0.0 && extent <= 180.0) {
        return Err(format!("--extent = {extent} deg: must be in (0, 180]").into());
    }
    for v in &args.roll_bands {
        finite(*v, "--roll-bands")?;
    }
    if args.roll_bands.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!("--roll-bands = {:?}: edges must increase", args.roll_bands).into());
    }
    if args.load.is_some() && args.tension.is_none() {
        return Err("--load needs --tension T_MIN T_MAX".into());
    }
    if args.gravity && args.tension.is_none() {
        return Err("--gravity needs --tension T_MIN T_MAX".into());
    }
    if args.monte_carlo > 100_000_000 {
        return Err(format!("--monte-carlo = {}: at most 1e8", args.monte_carlo).into());
    }
    let bounds = match &args.tension {
        None => None,
        Some(t) => {
            let proto = Params::prototype();
            let (m, c, g) = if args.gravity {
                (proto.link_mass, proto.com, proto.gravity)
            } else {
                (0.0, Vec3::zeros(), Vec3::zeros())
            };
            let b = TensionBounds {
                t_min: t[0],
                t_max: t[1],
                load: vec3(&args.load, "--load")?,
                link_mass: m,
                com: c,
                gravity: g,
            };
            b.validate().map_err(|e| format!("--tension/--load: {e}"))?;
            Some(b)
        }
    };
    let n = args.grid;
    let pb = progress::bar((n * n) as u64, "workspace grid", json_out);
    let t0 = Instant::now();
    let grid = WorkspaceGrid::sample(layout, n, max_tilt.to_radians(), bounds.as_ref(), &|k| {
        pb.inc(k)
    })?;
    let grid_wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let vol = grid.volumes();
    let cone_opts = ConeOptions {
        roll: roll.to_radians(),
        max_tilt: max_tilt.to_radians(),
        ..ConeOptions::default()
    };
    let cone = tilt_cone(layout, &cone_opts, bounds.as_ref())?;
    let cone0 = tilt_cone(
        layout,
        &ConeOptions {
            roll: 0.0,
            roll_samples: 1,
            max_tilt: max_tilt.to_radians(),
            ..ConeOptions::default()
        },
        bounds.as_ref(),
    )?;
    let mc = if args.monte_carlo > 0 {
        Some(monte_carlo_fraction(
            layout,
            args.monte_carlo,
            args.seed,
            bounds.as_ref(),
        ))
    } else {
        None
    };
    if let Some(p) = &args.plot {
        let bands: Vec<(f64, f64)> = args
            .roll_bands
            .windows(2)
            .map(|w| (w[0].to_radians(), w[1].to_radians()))
            .collect();
        let cells = 120;
        let pb = progress::bar((cells * bands.len()) as u64, "tilt maps", json_out);
        let maps = tilt_maps(
            layout,
            &bands,
            extent.to_radians(),
            cells,
            7,
            bounds.as_ref(),
            &|k| pb.inc(k / cells as u64),
        )?;
        pb.finish_and_clear();
        let title = if bounds.is_some() {
            "wrench-feasible workspace: fraction of each roll band's samples"
        } else {
            "force-closure workspace: fraction of each roll band's samples"
        };
        plot::plot_tilt_maps(p, &maps, title)?;
    }
    let deg = |v: Option<f64>| v.map(f64::to_degrees);
    let out = json!({
        "grid": vol.grid,
        "samples": vol.samples,
        "grid_wall_s": grid_wall,
        "feasible_samples": vol.feasible_samples,
        "connected_samples": vol.connected_samples,
        "feasible_fraction_so3": vol.feasible_fraction,
        "connected_fraction_so3": vol.connected_fraction,
        "home_feasible": vol.home_feasible,
        "max_tilt_deg": max_tilt,
        "available_fraction_so3": vol.available_fraction,
        "tilt_cone_deg": {"roll_range_deg": roll, "cone_deg": deg(cone), "cone_at_zero_roll_deg": deg(cone0)},
        "tension_bounds": bounds.map(|b| json!({
            "t_min": b.t_min, "t_max": b.t_max, "load": [b.load.x, b.load.y, b.load.z],
            "gravity": args.gravity,
        })),
        "monte_carlo": mc.map(|(p, se)| json!({"samples": args.monte_carlo, "seed": args.seed, "feasible_fraction_so3": p, "standard_error": se})),
        "plot": args.plot.as_ref().map(|p| p.display().to_string()),
    });
    if json_out {
        print_value(&out, true);
    } else {
        println!(
            "workspace of {} orientations (rotation-vector grid {n}^3 within |v| <= pi), sampled in {grid_wall:.3} s",
            vol.samples
        );
        println!(
            "  in the workspace (force closure{}{}): {} samples, {:.4} % of SO(3)",
            if max_tilt < 180.0 {
                format!(", tilt <= {max_tilt} deg")
            } else {
                String::new()
            },
            if bounds.is_some() {
                " and tension bounds"
            } else {
                ""
            },
            vol.feasible_samples,
            100.0 * vol.feasible_fraction
        );
        println!(
            "  connected to home (section II.C):        {} samples, {:.4} % of SO(3)",
            vol.connected_samples,
            100.0 * vol.connected_fraction
        );
        match cone {
            Some(c) => println!(
                "  largest tilt cone for roll within +/-{roll} deg: {:.2} deg{}",
                c.to_degrees(),
                if c >= max_tilt.to_radians() - 1e-9 {
                    " (the tilt limit)"
                } else {
                    ""
                }
            ),
            None => println!("  no tilt cone: some roll within +/-{roll} deg fails at zero tilt"),
        }
        if let Some(c) = cone0 {
            println!(
                "  largest tilt cone at zero roll: {:.2} deg",
                c.to_degrees()
            );
        }
        if let Some((p, se)) = mc {
            println!(
                "  Monte Carlo ({} samples, seed {}): {:.4} +/- {:.4} % of SO(3)",
                args.monte_carlo,
                args.seed,
                100.0 * p,
                100.0 * se
            );
        }
        if let Some(p) = &args.plot {
            println!("  tilt maps written to {}", p.display());
        }
    }
    Ok(())
}

/// The layout as the FMU's parameters (contract section 4: `r`, `O1_x` .. `IN_z`, m).
fn fmu_parameters(l: &Layout) -> Value {
    let mut m = serde_json::Map::new();
    m.insert("r".into(), json!(l.radius()));
    for (n, (o, i)) in l.origins().iter().zip(l.insertions()).enumerate() {
        for (a, k) in ["x", "y", "z"].iter().enumerate() {
            m.insert(format!("O{}_{k}", n + 1), json!(o[a]));
            m.insert(format!("I{}_{k}", n + 1), json!(i[a]));
        }
    }
    Value::Object(m)
}

/// `layout optimize`: the layout search, its result written to --out and compared with the start.
pub fn layout_optimize(start: &Layout, args: &OptimizeArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::optimize::{evaluate, optimize, OptimizeOptions};
    use tendon_joint::geometry::layout::{
        PROTOTYPE_INSERTION_POLAR_DEG, PROTOTYPE_ORIGIN_POLAR_DEG, PROTOTYPE_TWIST_DEG,
    };
    let opts = OptimizeOptions {
        generations: args.generations,
        population: args.population,
        grid: args.grid,
        seed: args.seed,
        min_singularity_margin: args.min_singularity_margin,
        max_tension_ratio: args.max_tension_ratio,
        origin_polar: (
            finite(args.origin_polar[0], "--origin-polar")?.to_radians(),
            finite(args.origin_polar[1], "--origin-polar")?.to_radians(),
        ),
        insertion_polar: (
            finite(args.insertion_polar[0], "--insertion-polar")?.to_radians(),
            finite(args.insertion_polar[1], "--insertion-polar")?.to_radians(),
        ),
        max_tilt: finite(args.max_tilt, "--max-tilt")?.to_radians(),
        workspace_singularity_margin: args.workspace_singularity_margin,
        workspace_closure_margin: args.workspace_closure_margin,
        ..OptimizeOptions::default()
    };
    opts.validate()?;
    if args.compare_grid < 9 || args.compare_grid % 2 == 0 || args.compare_grid > 301 {
        return Err(format!(
            "--compare-grid = {}: must be odd and in 9..=301",
            args.compare_grid
        )
        .into());
    }
    let n = args.tendons.unwrap_or(start.len());
    if !(4..=32).contains(&n) {
        return Err(format!("--tendons = {n}: must be in 4..=32").into());
    }
    let start = if n == start.len() {
        start.clone()
    } else {
        Layout::symmetric(
            start.radius(),
            n,
            PROTOTYPE_ORIGIN_POLAR_DEG.to_radians(),
            PROTOTYPE_INSERTION_POLAR_DEG.to_radians(),
            PROTOTYPE_TWIST_DEG.to_radians(),
        )
        .and_then(|l| require_closure_at_home(&l).map(|()| l))
        .map_err(|e| format!("--tendons = {n}: no symmetric starting layout: {e}"))?
    };
    let pb = progress::bar(opts.generations as u64, "layout optimize", json_out);
    let t0 = Instant::now();
    let res = optimize(&start, &opts, &|k| pb.inc(k))?;
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    res.best
        .save(&args.out)
        .map_err(|e| format!("--out: {e}"))?;
    let fine = OptimizeOptions {
        grid: args.compare_grid,
        ..opts.clone()
    };
    let start_fine = evaluate(&start, &fine);
    let best_fine = evaluate(&res.best, &fine);
    let out = json!({
        "out": args.out.display().to_string(),
        "tendons": n,
        "seed": args.seed,
        "generations": opts.generations,
        "population": opts.population,
        "evaluations": res.evaluations,
        "invalid_candidates": res.invalid,
        "wall_s": wall,
        "objective": "fraction of the orientations with tilt <= max_tilt (Haar measure) that have force closure, singularity margin >= workspace_singularity_margin and closure margin >= workspace_closure_margin, connected to home",
        "workspace_singularity_margin": opts.workspace_singularity_margin,
        "workspace_closure_margin": opts.workspace_closure_margin,
        "max_tilt_deg": opts.max_tilt.to_degrees(),
        "grid": opts.grid,
        "start": res.start_eval,
        "best": res.best_eval,
        "compare_grid": args.compare_grid,
        "start_on_compare_grid": start_fine,
        "best_on_compare_grid": best_fine,
        "improvement_factor": best_fine.objective / start_fine.objective,
        "layout": serde_json::from_str::<Value>(&res.best.to_json_string()).map_err(|e| e.to_string())?,
        "fmu_parameters": fmu_parameters(&res.best),
    });
    if json_out {
        print_value(&out, true);
    } else {
        println!(
            "layout optimize: N = {n}, seed {}, {} generations x {} candidates ({} evaluations, {} invalid) in {wall:.1} s",
            args.seed, opts.generations, opts.population, res.evaluations, res.invalid
        );
        for (name, e) in [("start", &start_fine), ("best ", &best_fine)] {
            println!(
                "  {name}: {:.4} % of the orientations with tilt <= {} deg connected to home (grid {}), closure margin {:.4}, singularity margin {:.4}, tension ratio {:.3}{}",
                100.0 * e.objective,
                args.max_tilt,
                args.compare_grid,
                e.closure_margin_home,
                e.singularity_margin_home,
                e.tension_ratio_home,
                if e.feasible { String::new() } else { format!(" INFEASIBLE: {}", e.violations.join("; ")) }
            );
        }
        println!(
            "  improvement: x{:.3}; best layout written to {} (use --layout FILE; --json also lists it as FMU parameters r, O1_x .. I{n}_z)",
            best_fine.objective / start_fine.objective,
            args.out.display()
        );
    }
    Ok(())
}

/// `sensitivity`: the open-loop trajectory error of displaced origins and insertions.
pub fn sensitivity(params: Params, args: &SensitivityArgs, json_out: bool) -> CliResult {
    use tendon_joint::analysis::sensitivity::{analyse, SensitivityOptions};
    let reference = args.sine.reference()?;
    let model = model_for(params)?;
    let opts = SensitivityOptions {
        error: args.error,
        scenario: Scenario {
            reference,
            duration: args.duration,
            dt: args.dt,
            t_min: args.t_min,
        },
        directions: args.directions,
        refine: args.refine,
        t_max: args.t_max,
    };
    opts.validate(model.layout())?;
    let sims = 1 + 2
        * model.n_tendons()
        * (args.directions + args.refine.max(if args.refine > 0 { 2 } else { 0 }));
    let pb = progress::bar(sims as u64, "sensitivity runs", json_out);
    let t0 = Instant::now();
    let rep = analyse(&model, &opts, &|k| pb.inc(k))?;
    let wall = t0.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let worst = &rep.points[rep.worst];
    let worst_deg = worst.max_error_rad.to_degrees();
    let comparison = format!(
        "paper (section III): about 20 deg for about 1 mm; here {worst_deg:.2} deg for {} mm (worst: tendon {} {}), {:.2} x the paper's figure",
        1e3 * rep.error_m,
        worst.tendon,
        worst.point,
        worst_deg / 20.0
    );
    if json_out {
        let mut v = serde_json::to_value(&rep).map_err(|e| e.to_string())?;
        v["wall_s"] = json!(wall);
        v["worst_error_deg"] = json!(worst_deg);
        v["paper_comparison"] = json!(comparison);
        print_value(&v, true);
    } else {
        println!(
            "sensitivity: each point moved {} mm along the sphere in the worst direction found; {} runs in {wall:.1} s",
            1e3 * rep.error_m,
            rep.simulations
        );
        println!(
            "  nominal open-loop tracking error: {:.3} deg",
            rep.nominal_tracking_error_rad.to_degrees()
        );
        if !rep.nominal_slack.is_empty() {
            println!(
                "  tendons slack in the nominal run too: {:?} (raise --t-min)",
                rep.nominal_slack
            );
        }
        println!("  tendon point      max err (deg)  rms (deg)  tracking (deg)  new slack  overloaded  tension range (N)");
        for p in &rep.points {
            let range: Vec<String> = p
                .min_tension
                .iter()
                .zip(&p.max_tension)
                .map(|(a, b)| format!("{a:.1}..{b:.1}"))
                .collect();
            println!(
                "  {:6} {:10} {:13.3} {:10.3} {:15.3}  {:10} {:11} {}",
                p.tendon,
                p.point,
                p.max_error_rad.to_degrees(),
                p.rms_error_rad.to_degrees(),
                p.max_tracking_error_rad.to_degrees(),
                format!("{:?}", p.newly_slack),
                format!("{:?}", p.overloaded),
                range.join(" ")
            );
        }
        println!("  {comparison}");
    }
    Ok(())
}
