//! `host-sim run <scenario.toml> --link … [--mode lockstep|realtime] --out DIR`: one scenario
//! closed-loop through a link; streams `timeseries.csv` and `samples.mcap` into DIR as it runs,
//! then writes the PNG plots and `summary.json` (last) and prints a one-line result.
//!
//! DIR must be new or empty (`--force` removes the files host-sim writes there); it is created
//! and tested for writing before the first tick. A run that fails mid-way still writes
//! everything recorded, with `"status": "failed"`, and exits 1; SIGINT/SIGTERM end it after the
//! current tick with `"status": "interrupted"` (exit 130; a second signal exits at once);
//! `--fail-on` turns named outcomes into `"status": "failed"` and exit 3.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Result, bail};
use maglev_plant::Retention;

use crate::output::outdir::{OutDir, check_output_file};
use crate::output::stream::Streamer;
use crate::output::{Failure, Outcome, RUN_FILES, RunExit, Status, Summary};
use crate::runner::interrupt::Interrupt;
use crate::runner::{self, LinkSpec, Mode, RealtimeOptions, RunOptions, RunResult};

/// Arguments of `host-sim run`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
    /// `inproc`, `iceoryx2`, `can:<iface>` or `can-loopback`. With `controller.loop = paper`
    /// only `inproc` is accepted (the plant closes the loop itself; no controller runs).
    #[arg(long, default_value = "inproc")]
    pub link: String,
    /// `lockstep` (deterministic, as fast as possible) or `realtime` (paced at 1 kHz).
    #[arg(long, default_value = "lockstep")]
    pub mode: String,
    /// Output directory (created; must be new or empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Remove the files host-sim writes (summary.json, timeseries.csv, samples.mcap, plots)
    /// from a non-empty --out first; other files are left alone.
    #[arg(long)]
    pub force: bool,
    /// Fail (exit 3, `"status": "failed"`) when the run ends with any of these outcomes; the
    /// summary records every outcome either way.
    #[arg(long, value_enum, value_delimiter = ',')]
    pub fail_on: Vec<Outcome>,
    /// A controller process is already running (iceoryx2 / CAN): do not start one.
    #[arg(long)]
    pub external_controller: bool,
    /// iceoryx2 service name (default: unique per run).
    #[arg(long)]
    pub service: Option<String>,
    /// Write every CAN frame in candump -L format to this file (CAN links).
    #[arg(long)]
    pub can_log: Option<PathBuf>,
    /// A controller silent for longer than this is dead [ms].
    #[arg(long, default_value_t = 100)]
    pub peer_timeout_ms: u64,
    /// Realtime: run the tick loop under SCHED_FIFO at this priority (1–99; needs privileges).
    #[arg(long)]
    pub rt_priority: Option<i32>,
    /// Realtime: sleep to this long before each deadline, then spin [µs] (0 = sleep only).
    #[arg(long, default_value_t = 200)]
    pub spin_us: u64,
    /// Realtime: a command not in within this time after its tick started is late [µs].
    #[arg(long, default_value_t = 500)]
    pub command_budget_us: u64,
    /// iceoryx2 wake-up: `auto` (poll in lockstep, event in realtime), `event` (spin 20 µs,
    /// then block on an iceoryx2 listener; robust on a loaded machine) or `poll` (spin/yield;
    /// fastest while both sides are busy).
    #[arg(long, default_value = "auto")]
    pub wakeup: String,
    /// Pin the tick loop and a spawned controller to these CPUs, e.g. `--pin-cpus 0,1`.
    #[arg(long)]
    pub pin_cpus: Option<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Stream the run live over the Foxglove WebSocket protocol on HOST:PORT (default
    /// 127.0.0.1:8765; port 0 picks a free one): the same channels as samples.mcap.
    #[arg(long, num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR)]
    pub live: Option<String>,
    /// --live: publish every N-th tick (1 = every tick).
    #[arg(long, default_value_t = 10)]
    pub live_decimation: u32,
    /// --live: before the first tick, wait up to this long for a client to subscribe [s].
    #[arg(long)]
    pub live_wait_client_s: Option<f64>,
    /// --live: let clients set the controller's gains and limits (Parameters capability),
    /// validated like --set and applied at a tick boundary (every link carries it).
    #[arg(long, requires = "live")]
    pub live_params: bool,
    /// A scripted live parameter change, TICK:PATH=VALUE (repeatable): validated like a
    /// client's set before the run starts, handed to the link at tick TICK's boundary and
    /// recorded on /parameter_changes with the tick it takes effect at.
    #[arg(
        long = "param-at",
        value_name = "TICK:PATH=VALUE",
        conflicts_with = "live_params"
    )]
    pub param_at: Vec<String>,
}

/// `--param-at TICK:PATH=VALUE`, parsed.
fn parse_param_at(s: &str) -> Result<(u64, &str, f64)> {
    let bad =
        || anyhow::anyhow!("--param-at {s}: expected TICK:PATH=VALUE, e.g. 500:controller.kp=1.5");
    let (tick, set) = s.split_once(':').ok_or_else(bad)?;
    let (name, value) = set.split_once('=').ok_or_else(bad)?;
    Ok((
        tick.trim().parse().map_err(|_| bad())?,
        name.trim(),
        value.trim().parse().map_err(|_| bad())?,
    ))
}

/// `--param-at`: every change validated now (a bad one fails before the first tick, naming the
/// field) and scheduled in the run's inbox, in tick order.
fn scripted_changes(
    args: &Args,
    scenario: &maglev_scenario::ValidScenario,
    opts: &mut RunOptions,
) -> Result<()> {
    use crate::live::params::{ParamInbox, Tuner};
    if args.param_at.is_empty() {
        return Ok(());
    }
    let mut changes = args
        .param_at
        .iter()
        .map(|s| parse_param_at(s))
        .collect::<Result<Vec<_>>>()?;
    changes.sort_by_key(|(t, _, _)| *t);
    let inbox = std::sync::Arc::new(ParamInbox::default());
    let tuner = Tuner::new(
        args.input.scenario.clone(),
        args.input.sets.clone(),
        scenario,
        inbox.clone(),
    )?;
    for (tick, name, value) in changes {
        tuner
            .schedule(tick, name, value)
            .map_err(|e| anyhow::anyhow!("--param-at {tick}:{name}={value}: {e}"))?;
    }
    opts.live_params = Some(inbox);
    Ok(())
}

/// The `--live*` options, checked (None without `--live`).
fn live_options(args: &Args) -> Result<Option<crate::live::LiveOptions>> {
    let Some(addr) = &args.live else {
        return Ok(None);
    };
    let wait = match args.live_wait_client_s {
        None => None,
        Some(s) if s.is_finite() && s > 0.0 && s <= 3600.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => bail!("--live-wait-client-s {s}: expected 0 < s <= 3600"),
    };
    Ok(Some(crate::live::LiveOptions::new(
        addr,
        args.live_decimation,
        wait,
    )?))
}

/// `--live-params`: the tuner the server answers parameter requests with; its inbox goes to
/// the tick loop.
fn live_tuner(
    args: &Args,
    scenario: &maglev_scenario::ValidScenario,
    opts: &mut RunOptions,
) -> Result<std::sync::Arc<crate::live::params::Tuner>> {
    use crate::live::params::{ParamInbox, Tuner};
    // Every link carries a change (inproc and iceoryx2 from the tick it is taken at, the CAN
    // links from the tick their transfer announces).
    let inbox = std::sync::Arc::new(ParamInbox::default());
    opts.live_params = Some(inbox.clone());
    let tuner = Tuner::new(
        args.input.scenario.clone(),
        args.input.sets.clone(),
        scenario,
        inbox,
    )?;
    Ok(std::sync::Arc::new(tuner))
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let mut opts = run_options(&args)?;
    let scenario = args.input.load()?;
    scripted_changes(&args, &scenario, &mut opts)?;
    let inputs = [args.input.scenario.as_path()];
    if let Some(log) = &args.can_log {
        check_output_file("--can-log", log, &inputs)?;
    }
    let out = OutDir::prepare(&args.out, RUN_FILES, args.force, &inputs)?;
    let interrupt = Interrupt::install()?;
    opts.stop = Some(interrupt.flag());
    let scenario_toml = crate::scenario::to_toml(&scenario)?;
    let mut streamer = Streamer::new(
        &out,
        scenario.sim.control_period_s,
        opts.mode == Mode::Realtime,
    )
    .with_scenario(scenario_toml);
    let (result, live_stats) = match live_options(&args)? {
        None => (
            runner::run_scenario_into(&scenario, &opts, Retention::LastRow, &mut streamer)?,
            None,
        ),
        Some(o) => {
            let (r, stats) = run_live(&args, &scenario, &mut opts, &o, &mut streamer)?;
            (r, Some(stats))
        }
    };
    let streamed = streamer.finish()?;
    let (summary, written) = crate::output::commit_run(
        &out,
        &scenario,
        &result,
        streamed,
        &args.fail_on,
        live_stats,
    )?;
    println!("{}", summary.one_line());
    eprintln!(
        "host-sim: wrote {}, {}, {} and {} plots in {}",
        written.summary.display(),
        written.timeseries.display(),
        written.mcap.display(),
        written.plots.len(),
        args.out.display()
    );
    exit_status(&summary, &result, args.out.display().to_string())
}

/// The runner's options from the command line (checked; no stop flag yet).
fn run_options(args: &Args) -> Result<RunOptions> {
    let link: LinkSpec = args.link.parse()?;
    let mode: Mode = args.mode.parse()?;
    let wakeup: Option<crate::link::iceoryx::WakeUp> = match args.wakeup.as_str() {
        "auto" => None,
        w => Some(
            w.parse()
                .map_err(|e: crate::link::iceoryx::UnknownWakeUp| {
                    anyhow::anyhow!("--wakeup: {e}")
                })?,
        ),
    };
    if let Some(p) = args.rt_priority
        && !(1..=99).contains(&p)
    {
        bail!("--rt-priority {p}: expected 1..=99");
    }
    if args.command_budget_us == 0 || args.command_budget_us >= 1000 {
        bail!(
            "--command-budget-us {}: expected 1..999 (within the 1 ms tick)",
            args.command_budget_us
        );
    }
    if args.peer_timeout_ms == 0 {
        bail!("--peer-timeout-ms must be positive");
    }
    let pin_cpus = match &args.pin_cpus {
        None => None,
        Some(s) => {
            let parsed = s
                .split_once(',')
                .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
            match parsed {
                Some(p) => Some(p),
                None => bail!("--pin-cpus `{s}`: expected two CPU numbers, e.g. `0,1`"),
            }
        }
    };
    Ok(RunOptions {
        link,
        mode,
        scenario_path: Some(args.input.scenario.clone()),
        sets: args.input.sets.clone(),
        service: args.service.clone(),
        external_controller: args.external_controller,
        controller_exe: None,
        can_log: args.can_log.clone(),
        progress: !args.quiet,
        realtime: RealtimeOptions {
            fifo_priority: args.rt_priority,
            spin_before: Duration::from_micros(args.spin_us),
            command_budget: Duration::from_micros(args.command_budget_us),
        },
        peer_timeout: Duration::from_millis(args.peer_timeout_ms),
        wakeup,
        pin_cpus,
        stop: None,
        live_params: None,
    })
}

/// The run with the Foxglove live server (`--live`): start it (with the tuner if
/// `--live-params`), wait for a client if asked, run through the live sink, stop the server.
fn run_live(
    args: &Args,
    scenario: &maglev_scenario::ValidScenario,
    opts: &mut RunOptions,
    live: &crate::live::LiveOptions,
    streamer: &mut Streamer,
) -> Result<(RunResult, crate::live::LiveStats)> {
    let tuner = match args.live_params {
        false => None,
        true => Some(live_tuner(args, scenario, opts)?),
    };
    let server = crate::live::LiveServer::start(live, tuner)?;
    eprintln!(
        "host-sim: live on ws://{} (Foxglove: open a WebSocket connection)",
        server.addr()
    );
    if let Some(wait) = live.wait_client {
        server.wait_for_subscriber(wait)?;
    }
    let period_s = scenario.sim.control_period_s;
    let mut sink = crate::live::LiveSink::new(streamer, server, live, period_s);
    let r = runner::run_scenario_into(scenario, opts, Retention::LastRow, &mut sink);
    let stats = sink.finish()?;
    Ok((r?, stats))
}

/// The exit of `host-sim run` from its summary: ok, interrupted (130), a `--fail-on` outcome,
/// or a failed run naming its error.
fn exit_status(summary: &Summary, result: &RunResult, dir: String) -> Result<()> {
    match summary.status {
        Status::Ok => Ok(()),
        Status::Interrupted => Err(RunExit::Interrupted {
            done: result.ticks,
            planned: result.ticks_planned,
            unit: "ticks",
            dir,
        }
        .into()),
        Status::Failed if !summary.failed_on.is_empty() && result.error.is_none() => {
            Err(RunExit::FailOn {
                reason: summary
                    .error
                    .clone()
                    .unwrap_or_else(|| Failure::FailOn(summary.failed_on.clone())),
                dir,
            }
            .into())
        }
        Status::Failed => bail!(
            "run failed after {} of {} ticks: {} (everything recorded so far is in {dir})",
            result.ticks,
            result.ticks_planned,
            summary
                .error
                .as_ref()
                .map_or_else(|| "unknown error".to_string(), ToString::to_string),
        ),
    }
}
