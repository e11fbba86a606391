//! `host-sim`: run, sweep, tune and reproduce maglev HIL scenarios.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "host-sim", version, about = "maglev HIL host simulator")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Validate a scenario and print it back.
    Check {
        /// Scenario TOML.
        scenario: PathBuf,
        /// Override a field by its TOML path, e.g. `--set speed_kmh=450`.
        #[arg(long = "set")]
        sets: Vec<String>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.cmd {
        Cmd::Check { scenario, sets } => maglev_host_sim::scenario::load(&scenario, &sets).map(|s| {
            println!("{s:#?}");
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("host-sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
