//! `host-sim`: run, sweep, tune and reproduce maglev HIL scenarios.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use maglev_host_sim::commands;

#[derive(Parser)]
#[command(name = "host-sim", version, about = "maglev HIL host simulator")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run one scenario closed-loop through a link; writes summary.json, timeseries.csv, plots.
    Run(commands::run::Args),
    /// Run a scenario over a range of speeds in parallel.
    Sweep(commands::sweep::Args),
    /// Ziegler–Nichols (Section 6.1) and relay auto-tuning of the PID gains.
    Tune(commands::tune::Args),
    /// Reproduce the paper's studies into a report with figures.
    Reproduce(commands::reproduce::Args),
    /// Natural frequencies of one guideway span, mode by mode, beside the closed form.
    Modal(commands::modal::Args),
    /// Generate the turbulent wind field; writes wind.csv and a PSD/coherence plot.
    Wind(commands::wind::Args),
    /// The best gap half-band vs a_v,max any rigid-car law could reach on the run's track.
    Bound(commands::bound::Args),
    /// The issue 10 grid: every vehicle, speed, wind and seed, plus the robustness list.
    Levitation(commands::levitation::Args),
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
        Cmd::Run(a) => commands::run::execute(a),
        Cmd::Sweep(a) => commands::sweep::execute(a),
        Cmd::Tune(a) => commands::tune::execute(a),
        Cmd::Reproduce(a) => commands::reproduce::execute(a),
        Cmd::Modal(a) => commands::modal::execute(a),
        Cmd::Wind(a) => commands::wind::execute(a),
        Cmd::Bound(a) => commands::bound::execute(a),
        Cmd::Levitation(a) => commands::levitation::execute(a),
        Cmd::Check { scenario, sets } => {
            maglev_host_sim::scenario::load(&scenario, &sets).map(|s| {
                println!("{s:#?}");
            })
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("host-sim: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
