//! The geometry and statics subcommands: `layout` (without `optimize`), `ik`, `closure`, `fk`.

use crate::args::{model_for, vec3, PoseArgs};
use crate::output::{print_value, rows, CliResult};
use serde_json::{json, Value};
use std::path::PathBuf;
use tendon_joint::equilibrium::{static_forward_kinematics, FkOptions};
use tendon_joint::geometry::kinematics::{
    actuator_positions, arc_lengths, moment_arms, singularity_margin, tendon_jacobian,
};
use tendon_joint::geometry::rotation::{
    quaternion_from_angles, quaternion_wxyz, rotation_from_angles,
};
use tendon_joint::statics::{closure_margin, force_closure, min_pretension};
use tendon_joint::Layout;
use tendon_joint_cli::plot;

/// `layout`: the layout, its margins at home and its force-closure range about each axis.
pub fn layout(
    layout: &Layout,
    plot: &Option<PathBuf>,
    save: &Option<PathBuf>,
    json: bool,
) -> CliResult {
    let home = nalgebra::Rotation3::identity();
    let names = [
        "theta1 (about y)",
        "theta2 (about z)",
        "theta3 (about x, roll)",
    ];
    let ranges: Vec<(f64, f64)> = (0..3).map(|a| axis_range(layout, a)).collect();
    let margin = closure_margin(layout, &home);
    let sing = singularity_margin(layout, &home);
    if let Some(p) = &save {
        layout.save(p).map_err(|e| e.to_string())?;
    }
    if let Some(p) = &plot {
        plot::plot_closure_map(p, layout, 0.0, 90.0)?;
    }
    if json {
        let v: Value = serde_json::from_str(&layout.to_json_string()).map_err(|e| e.to_string())?;
        let mut v = v;
        v["workspace"] = json!({
            "closure_margin_home": margin,
            "singularity_margin_home": sing,
            "force_closure_range_deg": {
                "theta1": [ranges[0].0, ranges[0].1],
                "theta2": [ranges[1].0, ranges[1].1],
                "theta3": [ranges[2].0, ranges[2].1],
            },
        });
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "radius r = {} m, N = {} tendons",
            layout.radius(),
            layout.len()
        );
        for n in 0..layout.len() {
            let o = layout.origins()[n];
            let i = layout.insertions()[n];
            println!(
                "  tendon {}: O = ({:+.6}, {:+.6}, {:+.6}) m (F)   I = ({:+.6}, {:+.6}, {:+.6}) m (M)",
                n + 1, o.x, o.y, o.z, i.x, i.y, i.z
            );
        }
        println!(
            "force-closure margin at home: {margin:.4} (0 = none; see statics::closure_margin)"
        );
        println!("singularity margin at home:   {sing:.4} (min sin(phi_n))");
        println!("force-closure range, one axis at a time (sampled every 0.25 deg):");
        for (n, r) in names.iter().zip(&ranges) {
            println!("  {n:24} {:+7.2} .. {:+7.2} deg", r.0, r.1);
        }
        if let Some(p) = &plot {
            println!("map written to {}", p.display());
        }
    }
    Ok(())
}

/// `ik`: the inverse kinematics of a pose (eqs. 1-2, 4-5).
pub fn ik(layout: &Layout, pose: &PoseArgs, json: bool) -> CliResult {
    let theta = pose.theta()?;
    let rot = rotation_from_angles(theta);
    let out = json!({
        "theta": theta,
        "q": quaternion_wxyz(&quaternion_from_angles(theta)),
        "L": arc_lengths(layout, &rot),
        "h": actuator_positions(layout, &rot),
        "moment_arms": rows(&moment_arms(layout, &rot)),
        "P": rows(&tendon_jacobian(layout, theta)),
        "singularity_margin": singularity_margin(layout, &rot),
    });
    print_value(&out, json);
    Ok(())
}

/// `closure`: force closure (eq. 8) at a pose and the minimum-pretension tensions (eqs. 9-10).
pub fn closure(
    layout: &Layout,
    pose: &PoseArgs,
    t_min: f64,
    torque: &Option<Vec<f64>>,
    json: bool,
) -> CliResult {
    let theta = pose.theta()?;
    let load = vec3(torque, "--torque")?;
    if !(t_min.is_finite() && t_min >= 0.0) {
        return Err(format!("--t-min = {t_min} N: must be finite and >= 0").into());
    }
    let rot = rotation_from_angles(theta);
    let fc = force_closure(layout, &rot);
    let tensions = if fc {
        Some(min_pretension(layout, &rot, t_min, &load).map_err(|e| e.to_string())?)
    } else {
        None
    };
    let out = json!({
        "force_closure": fc,
        "tensions": tensions,
        "closure_margin": closure_margin(layout, &rot),
    });
    print_value(&out, json);
    Ok(())
}

/// `fk`: static forward kinematics of actuator positions.
pub fn fk(
    params: tendon_joint::Params,
    h: &[f64],
    torque: &Option<Vec<f64>>,
    json: bool,
) -> CliResult {
    let model = model_for(params)?;
    if h.len() != model.n_tendons() {
        return Err(format!(
            "--h: the layout has {} tendons, got {} values",
            model.n_tendons(),
            h.len()
        )
        .into());
    }
    let tau = vec3(torque, "--torque")?;
    let out = match static_forward_kinematics(&model, h, &tau, &FkOptions::default()) {
        Ok(eq) => json!({
            "theta": eq.theta,
            "q": quaternion_wxyz(&eq.q),
            "tensions": eq.tensions,
            "converged": true,
            "slack": eq.slack,
            "residual": eq.residual,
            "iterations": eq.iterations,
        }),
        Err(
            e @ (tendon_joint::statics::StaticsError::NotConverged { .. }
            | tendon_joint::statics::StaticsError::Unstable { .. }),
        ) => json!({
            "theta": null, "q": null, "tensions": null, "converged": false, "slack": null,
            "error": e.to_string(),
        }),
        Err(e) => return Err(e.into()),
    };
    print_value(&out, json);
    Ok(())
}

/// The force-closure range about one axis: the largest symmetric-free interval around 0 (deg),
/// sampled every 0.25 deg up to 180 deg.
fn axis_range(layout: &Layout, axis: usize) -> (f64, f64) {
    let reach = |sign: f64| {
        let mut last = 0.0;
        let mut k = 1;
        while k as f64 * 0.25 <= 180.0 {
            let a = sign * k as f64 * 0.25;
            let mut th = [0.0; 3];
            th[axis] = a.to_radians();
            if !force_closure(layout, &rotation_from_angles(th)) {
                break;
            }
            last = a;
            k += 1;
        }
        last
    };
    (reach(-1.0), reach(1.0))
}
