//! `export`: the joint described for other tools.

use crate::args::MjcfArgs;
use crate::output::{print_value, CliResult};
use modeldescription::mjcf::{mjcf as write_mjcf, MjcfOptions};
use serde_json::json;
use tendon_joint::{Model, Params};

/// `export mjcf`: the MJCF model of the joint, written to `--out`.
pub fn mjcf(params: Params, args: &MjcfArgs, json: bool) -> CliResult {
    let model = Model::new(params)?;
    let doc = write_mjcf(
        &model,
        &MjcfOptions {
            name: args.name.clone(),
            timestep: args.timestep,
        },
    )?;
    std::fs::write(&args.out, &doc.xml)
        .map_err(|e| format!("--out {}: {e}", args.out.display()))?;
    print_value(
        &json!({
            "out": args.out.display().to_string(),
            "timestep": args.timestep,
            "stiffness": doc.tendons.iter().map(|t| t.stiffness).collect::<Vec<_>>(),
            "rest_lengths": doc.tendons.iter().map(|t| t.rest_length).collect::<Vec<_>>(),
            "differences": doc.differences,
        }),
        json,
    );
    Ok(())
}
