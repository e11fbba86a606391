//! `maglev-ctl`: the firmware's `Controller` as a Linux process, on iceoryx2 or SocketCAN.
//!
//! ```text
//! maglev-ctl --link iceoryx2 --service NAME --scenario FILE [--set key=value]...
//! maglev-ctl --link can:vcan0 --scenario FILE [--set key=value]...
//! ```
//! The scenario (and the same `--set` overrides) must be the runner's, so both sides derive the
//! same controller parameters (Eqs. 5, 14).
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use maglev_host_sim::ctl;

#[derive(Parser, Debug)]
#[command(
    name = "maglev-ctl",
    version,
    about = "maglev levitation controller process"
)]
struct Cli {
    /// `iceoryx2` or `can:<iface>`.
    #[arg(long)]
    link: String,
    /// iceoryx2 service name of the run (the runner's `--service`).
    #[arg(long)]
    service: Option<String>,
    /// Scenario TOML (the same the runner loaded).
    #[arg(long)]
    scenario: PathBuf,
    /// Override a scenario field by its TOML path, e.g. `--set controller.lqr.chi=100`.
    #[arg(long = "set")]
    sets: Vec<String>,
    /// A runner silent for longer than this (after the first sample) is dead [ms].
    #[arg(long, default_value_t = 100)]
    peer_timeout_ms: u64,
    /// How long to wait for the first sample [s].
    #[arg(long, default_value_t = 30.0)]
    connect_timeout_s: f64,
    /// Busy-poll this long after a sample before napping in 50 µs steps [µs].
    #[arg(long, default_value_t = 2000)]
    spin_us: u64,
    /// Wake-up strategy: `event` (block on an iceoryx2 listener, notify the runner) or `poll`
    /// (spin/yield/nap). Match the runner's (`host-sim run` passes its own when it spawns us);
    /// a mismatch still works, with up to 1 ms extra latency.
    #[arg(long, default_value = "event")]
    wakeup: String,
    /// Nap length once idle past the spin window [µs].
    #[arg(long, default_value_t = 50)]
    nap_us: u64,
    /// Run under SCHED_FIFO at this priority (1–99; needs privileges; use with short naps).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Pin this process to one CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Exit when the parent process exits (set by `host-sim run` when it spawns us).
    #[arg(long)]
    exit_with_parent: bool,
}

fn exit_with_parent() {
    // SAFETY: prctl(PR_SET_PDEATHSIG) takes plain integer arguments and affects only this process.
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
    // SAFETY: getppid has no preconditions.
    if unsafe { libc::getppid() } == 1 {
        eprintln!("maglev-ctl: parent already gone; exiting");
        std::process::exit(3);
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    if cli.exit_with_parent {
        exit_with_parent();
    }
    // SAFETY: PR_SET_TIMERSLACK takes an integer; 1 ns slack so short naps stay short.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
    }
    if let Some(prio) = cli.rt_priority {
        if !(1..=99).contains(&prio) {
            anyhow::bail!("--rt-priority {prio}: expected 1..=99");
        }
        let p = libc::sched_param {
            sched_priority: prio,
        };
        // SAFETY: sets the policy of this process from a valid param struct.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) } != 0 {
            eprintln!(
                "maglev-ctl: cannot set SCHED_FIFO {prio} ({}); running with normal scheduling",
                std::io::Error::last_os_error()
            );
        }
    }
    if let Some(cpu) = cli.cpu
        && maglev_host_sim::runner::pin_thread_to_cpu(cpu).is_none()
    {
        anyhow::bail!("--cpu {cpu}: cannot pin to that CPU");
    }
    let scenario = maglev_host_sim::scenario::load(&cli.scenario, &cli.sets)?;
    if !cli.connect_timeout_s.is_finite() || cli.connect_timeout_s <= 0.0 {
        anyhow::bail!("--connect-timeout-s must be a positive number of seconds");
    }
    if cli.link == "iceoryx2" {
        let service = cli.service.ok_or_else(|| {
            anyhow::anyhow!("--link iceoryx2 needs --service NAME (the runner prints it)")
        })?;
        let opts = ctl::iceoryx::CtlOptions {
            service,
            peer_timeout: Duration::from_millis(cli.peer_timeout_ms),
            connect_timeout: Duration::from_secs_f64(cli.connect_timeout_s),
            spin_window: Duration::from_micros(cli.spin_us),
            nap: Duration::from_micros(cli.nap_us.max(1)),
            wakeup: cli
                .wakeup
                .parse()
                .map_err(|e: String| anyhow::anyhow!("--wakeup: {e}"))?,
        };
        let report = ctl::iceoryx::run(&scenario, &opts)?;
        eprintln!(
            "maglev-ctl: served {} samples ({} tick jumps, {} dead nodes cleaned)",
            report.samples, report.tick_jumps, report.dead_nodes_cleaned
        );
        Ok(())
    } else if let Some(iface) = cli.link.strip_prefix("can:") {
        ctl::can::run(iface, &scenario)
    } else {
        anyhow::bail!(
            "--link `{}`: expected `iceoryx2` or `can:<iface>`",
            cli.link
        )
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("maglev-ctl: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
