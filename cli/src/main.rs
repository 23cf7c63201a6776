//! `tendon-joint`: the command-line tool over the model library. [`args`] is the command line,
//! [`commands`] one function per subcommand, [`services`] the long-running Zenoh programs.

mod args;
mod commands;
mod output;
/// `rig`, `twin` and `bench-zenoh`: the rig bridge's programs.
#[cfg(feature = "zenoh")]
mod services;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    match commands::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
