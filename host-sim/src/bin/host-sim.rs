//! `host-sim`: run, sweep, tune and reproduce maglev HIL scenarios.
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
    /// Monte Carlo campaigns: plan, run a shard (Slurm/Kubernetes arrays), merge with percentiles.
    Campaign(commands::campaign::Args),
    /// The gap-holding law's gains (discrete LQR), poles and margins for a scenario.
    Design(commands::design::Args),
    /// The DBC of one bus (K magnets, FD or classic), generated from the protocol layout.
    Dbc(commands::dbc::Args),
    /// Feed a recorded run's sensor samples to the controller; its commands must match bit for bit.
    Replay(commands::replay::Args),
    /// The fault matrix: every fault case on every link, verdicts as Markdown + JUnit XML.
    Faults(commands::faults::Args),
    /// Validate a scenario and print it back.
    Check {
        #[command(flatten)]
        input: maglev_host_sim::commands::scenario_args::ScenarioArgs,
    },
}

/// A closed stdout (`host-sim modal … | head -1`) ends the process quietly, as for any Unix
/// filter, instead of a panic in `println!`: the default action of SIGPIPE is restored (Rust
/// ignores it, turning every later write into an EPIPE error that `println!` panics on).
fn exit_quietly_on_broken_pipe() {
    // SAFETY: resets the disposition of one signal to its default before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn main() -> ExitCode {
    exit_quietly_on_broken_pipe();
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
        Cmd::Campaign(a) => commands::campaign::execute(a),
        Cmd::Design(a) => commands::design::execute(a),
        Cmd::Dbc(a) => commands::dbc::execute(a),
        Cmd::Replay(a) => commands::replay::execute(a),
        Cmd::Faults(a) => commands::faults::execute(a),
        Cmd::Check { input } => input.load().map(|s| {
            println!("{:#?}", s.scenario());
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("host-sim: error: {e:#}");
            // Interrupted (130) and --fail-on (3) runs wrote complete outputs; CI tells them
            // apart from errors (1) by the code.
            match e.downcast_ref::<maglev_host_sim::output::RunExit>() {
                Some(x) => ExitCode::from(x.exit_code()),
                None => ExitCode::FAILURE,
            }
        }
    }
}
