//! One function per subcommand, and [`run`], which picks it.

mod analysis;
mod calibration;
mod export;
mod geometry;
mod simulate;

use crate::args::{load_params, Cli, Command, ExportAction, LayoutAction};
use crate::output::CliResult;

/// Runs the subcommand of `cli`.
pub fn run(cli: Cli) -> CliResult {
    let params = load_params(&cli.layout, &cli.params)?;
    let layout = params.layout.clone();
    let json = cli.json;
    match cli.command {
        Command::Layout {
            action: Some(LayoutAction::Optimize(args)),
            plot,
            save,
        } => {
            if plot.is_some() || save.is_some() {
                return Err(
                    "--plot/--save belong to `layout` alone; `layout optimize` writes --out".into(),
                );
            }
            analysis::layout_optimize(&layout, &args, json)
        }
        Command::Layout {
            action: None,
            plot,
            save,
        } => geometry::layout(&layout, &plot, &save, json),
        Command::Ik(pose) => geometry::ik(&layout, &pose, json),
        Command::Closure {
            pose,
            t_min,
            torque,
        } => geometry::closure(&layout, &pose, t_min, &torque, json),
        Command::Fk { h, torque } => geometry::fk(params, &h, &torque, json),
        Command::Simulate(args) => simulate::simulate(params, &args, json),
        Command::Bench {
            repeat,
            rtol,
            atol,
            method,
            only,
            no_reference,
        } => simulate::bench(
            params,
            simulate::BenchOptions {
                repeat,
                rtol,
                atol,
                method,
                only,
                reference: !no_reference,
            },
            json,
        ),
        Command::Workspace(args) => analysis::workspace(&layout, &args, json),
        Command::Sensitivity(args) => analysis::sensitivity(params, &args, json),
        Command::Excite(args) => calibration::excite(params, &args, json),
        Command::Calibrate(args) => calibration::calibrate(params, &args, json),
        Command::Truth(args) => calibration::truth(params, &args, json),
        Command::Export {
            what: ExportAction::Mjcf(args),
        } => export::mjcf(params, &args, json),
        #[cfg(feature = "zenoh")]
        Command::Rig(args) => Ok(crate::services::rig::main(&args, params)?),
        #[cfg(feature = "zenoh")]
        Command::Twin(args) => Ok(crate::services::twin::main(
            &args,
            (cli.params.is_some() || cli.layout.is_some()).then_some(&params),
            json,
        )?),
        #[cfg(feature = "zenoh")]
        Command::BenchZenoh(args) => Ok(crate::services::bench::main(&args)?),
        #[cfg(feature = "zenoh")]
        Command::Router(args) => Ok(crate::services::router::main(&args, json)?),
        #[cfg(feature = "zenoh")]
        Command::Record(args) => Ok(crate::services::record::main(&args)?),
        #[cfg(feature = "zenoh")]
        Command::Drive(args) => Ok(crate::services::drive::main(&args)?),
        #[cfg(feature = "zenoh")]
        Command::Replay(args) => Ok(crate::services::replay::main(&args)?),
    }
}
