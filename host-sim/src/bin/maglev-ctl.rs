//! `maglev-ctl`: the firmware's `Controller` as a Linux process, on iceoryx2 or SocketCAN.
//!
//! ```text
//! maglev-ctl --link iceoryx2 --service NAME --scenario FILE [--set key=value]...
//! maglev-ctl --link can:vcan0 --scenario FILE [--set key=value]...
//! ```
//! The scenario (and the same `--set` overrides) must be the runner's, so both sides derive the
//! same controller parameters (Eqs. 5, 14).
use std::process::ExitCode;
use std::time::Duration;

use clap::Parser;
use maglev_host_sim::ctl;
use maglev_host_sim::ctl::process::{CtlArgs, CtlLink};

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

fn run(cli: CtlArgs) -> anyhow::Result<()> {
    if cli.exit_with_parent {
        exit_with_parent();
    }
    // SAFETY: PR_SET_TIMERSLACK takes an integer; 1 ns slack so short naps stay short.
    unsafe {
        libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
    }
    if let Some(prio) = cli.rt_priority {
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
    let config = maglev_host_sim::amplifier::config_set(&scenario)?;
    match &cli.link {
        CtlLink::Iceoryx2 => {
            let service = cli.service.clone().ok_or_else(|| {
                anyhow::anyhow!("--link iceoryx2 needs --service NAME (the runner prints it)")
            })?;
            let opts = ctl::iceoryx::CtlOptions {
                service,
                peer_timeout: cli.peer_timeout(),
                connect_timeout: cli.connect_timeout(),
                spin_window: Duration::from_micros(cli.spin_us),
                nap: Duration::from_micros(cli.nap_us.max(1)),
                wakeup: cli.wakeup,
            };
            let report = ctl::iceoryx::run(&scenario, &config, &opts)?;
            eprintln!(
                "maglev-ctl: served {} samples ({} tick jumps, {} dead nodes cleaned)",
                report.samples, report.tick_jumps, report.dead_nodes_cleaned
            );
            Ok(())
        }
        CtlLink::Can(iface) => Ok(ctl::can::run(iface, &scenario, cli.connect_timeout())?),
    }
}

fn main() -> ExitCode {
    let cli = CtlArgs::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("maglev-ctl: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
