//! The 1 kHz runner: one tick = `Plant::sense` → link → `Controller::step` → link →
//! `Plant::apply` → `Plant::advance` (ARCHITECTURE.md "One tick, as data").
//!
//! One tick loop ([`run_ticks`]) under one of two pacing policies ([`pacing`]):
//! [`Mode::Lockstep`] (the plant integrates step n only once the command answering tick n has
//! arrived; deterministic, as fast as the machine allows) and [`Mode::Realtime`] (absolute 1 ms
//! deadlines, late commands replaced by the last one and counted; lateness p50/p99/p99.9/max).
//!
//! Each finished tick goes to a [`TickSink`]: [`run_scenario`] keeps everything in memory
//! (tests, short in-process runs); [`run_scenario_into`] hands rows to a sink (e.g. the
//! streaming writer of [`crate::output`]) and keeps only what the plant's [`Retention`] asks
//! for, so memory does not grow with the run. The tick loop neither allocates nor does I/O
//! itself (progress is drawn by a separate thread from an atomic counter). A stop flag (set by
//! SIGINT/SIGTERM) ends the loop after the current tick. A failure mid-run ends the loop and is
//! returned inside [`RunResult::error`] together with everything recorded so far.

pub mod interrupt;
mod open;
mod options;
pub mod pacing;
mod progress;
mod tick_loop;

use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use maglev_plant::{Plant, PlantError, Recording, Retention};
use maglev_scenario::{LoopForm, Scenario, ValidScenario};
use maglev_shared::{CommandSample, SensorSample};

use crate::link::iceoryx;
use crate::link::{ControllerLink, LinkError, LinkStats};
use crate::live::params::ParamChange;
pub use open::open_link;
pub use options::{LinkSpec, Mode, RealtimeOptions, RunOptions};
pub use pacing::pin_thread_to_cpu;
use pacing::{AffinityGuard, Lockstep, Pacing, Realtime};
use progress::Progress;
pub use tick_loop::TickError;
use tick_loop::{RestartState, TickLoop, run_ticks};

/// What one tick left behind.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord {
    /// The plant's sample of this tick.
    pub sample: SensorSample,
    /// The command applied for this tick (the last one if this tick's was late).
    pub command: CommandSample,
    /// How late the tick started past its deadline [ns] (0 in lockstep).
    pub lateness_ns: u64,
    /// This tick's command was late and the previous one was applied instead.
    pub command_late: bool,
}

/// Deadline lateness and missed ticks of a realtime run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Lateness {
    /// Median lateness of the tick starts [µs].
    pub p50_us: f64,
    /// 99th percentile [µs].
    pub p99_us: f64,
    /// 99.9th percentile [µs].
    pub p999_us: f64,
    /// Largest [µs].
    pub max_us: f64,
    /// Ticks that started more than one control period after their deadline.
    pub missed_ticks: u64,
    /// Ticks whose command was late and replaced by the previous one.
    pub late_commands: u64,
    /// SCHED_FIFO priority of the tick loop (None: normal scheduling, or it could not be set).
    pub fifo_priority: Option<i32>,
    /// Sleep-then-spin margin [µs].
    pub spin_before_us: f64,
    /// Command budget after the tick start [µs].
    pub command_budget_us: f64,
}

/// The outcome of a run: everything recorded (in memory or by the sink), even when it failed.
pub struct RunResult {
    /// The plant after the last tick (its recording and metrics).
    pub plant: Plant,
    /// One record per completed tick ([`run_scenario`]; empty when a sink took them).
    pub records: Vec<TickRecord>,
    /// Ticks completed.
    pub ticks: u64,
    /// Ticks the run would have had to the end.
    pub ticks_planned: u64,
    /// Wall time of the tick loop [s].
    pub wall_s: f64,
    /// The link's name (`inproc`, `iceoryx2`, …).
    pub link: String,
    /// The link's counters.
    pub link_stats: LinkStats,
    /// Lockstep or realtime.
    pub mode: Mode,
    /// Realtime only: lateness and missed ticks.
    pub lateness: Option<Lateness>,
    /// The iceoryx2 service name, when that link was used.
    pub service: Option<String>,
    /// Set when the run failed mid-way; the records up to the failure are kept.
    pub error: Option<RunError>,
    /// The run stopped early because the plant reported a stopping event.
    pub stopped_by_event: bool,
    /// The run was stopped by [`RunOptions::stop`] (an interrupt) before its end.
    pub interrupted: bool,
    /// The first tick whose command was a safety trip (`status::command::TRIP`: a data fault
    /// or the safe ramp; a bridged hold over a lost frame is not one), if any.
    pub safety_trip_tick: Option<u64>,
}

/// Number of ticks in a scenario: duration / control period, rounded to the nearest tick.
pub fn planned_ticks(s: &Scenario) -> u64 {
    let n = s.duration_s() / s.sim.control_period_s;
    if n.is_finite() && n > 0.0 {
        (n - 1e-9).ceil() as u64
    } else {
        0
    }
}

/// Why a run could not start (nothing ran; [`run_scenario`] and friends return it).
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The paper's loop form takes no link but `inproc`.
    #[error(
        "controller.loop = paper closes the loop inside the plant (Eqs. 6, 16–17): no \
         controller and no link take part; use --link inproc (got `{0}`)"
    )]
    PaperLoopLink(LinkSpec),
    /// The plant cannot be built from the scenario.
    #[error("{0}")]
    Plant(PlantError),
    /// The scenario's duration gives no tick.
    #[error("the scenario has no ticks to run (duration {0} s)")]
    NoTicks(f64),
    /// `--pin-cpus` named a CPU the tick loop cannot be pinned to.
    #[error("--pin-cpus: cannot pin the tick loop to CPU {0}")]
    Pin(usize),
    /// The link could not be opened.
    #[error(transparent)]
    Link(#[from] LinkError),
}

/// Why a run that started failed ([`RunResult::error`]; `summary.json`'s `error` is its
/// text). Cheap to clone (the sources are shared), so every result that reports the failure
/// (a batch point, a summary) keeps the typed error.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RunError {
    /// The tick loop stopped on an error.
    #[error(transparent)]
    Tick(Arc<TickError>),
    /// The link failed while it was shut down after the last tick.
    #[error(transparent)]
    Shutdown(Arc<LinkError>),
}

/// Two run errors are the same when they say the same (their causes — I/O, links, sinks —
/// have no equality of their own).
impl PartialEq for RunError {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

/// Why a [`TickSink`] could not take a tick; the run ends with it (what was written is kept).
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    /// The sink's outputs could not be opened.
    #[error("{}", crate::error_chain(.0))]
    Open(crate::output::error::WriteError),
    /// The background writer is gone (its own error is reported when the run ends).
    #[error("the output writer stopped (see the error after the run)")]
    WriterStopped,
    /// Another sink's error.
    #[error(transparent)]
    Other(Box<dyn std::error::Error + Send + Sync>),
}

/// Where the finished ticks of a run go.
pub trait TickSink {
    /// Once before the first tick: the plant's recording, holding row 0 (t = 0, before any
    /// command) as its [`Recording::last_row`](maglev_plant::Recording::last_row).
    fn start(&mut self, recording: &Recording) -> Result<(), SinkError>;
    /// One finished tick: the recording's row at its end and what the tick left behind.
    /// An error (e.g. the disk is full) ends the run with that error.
    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), SinkError>;
    /// How often (every n-th tick, 0 = never) the sink wants the link's counters
    /// ([`Self::link_stats`]); asked once before the first tick.
    fn link_stats_every(&self) -> u64 {
        0
    }
    /// The link's counters after `record`'s tick (runs with a link only).
    fn link_stats(&mut self, _record: &TickRecord, _stats: &LinkStats) -> Result<(), SinkError> {
        Ok(())
    }
    /// A live parameter change took effect at `tick` (its command is the first computed with
    /// it; `--live-params`).
    fn parameter_change(&mut self, _tick: u64, _change: &ParamChange) -> Result<(), SinkError> {
        Ok(())
    }
}

/// A sink that keeps nothing (batch runs: the plant's [`Retention`] keeps the asked-for
/// histories).
#[derive(Clone, Copy, Debug, Default)]
pub struct DiscardSink;

impl TickSink for DiscardSink {
    fn start(&mut self, _recording: &Recording) -> Result<(), SinkError> {
        Ok(())
    }
    fn tick(&mut self, _row: &[f64], _record: &TickRecord) -> Result<(), SinkError> {
        Ok(())
    }
}

/// Keeps every [`TickRecord`] in memory (the rows stay in the plant's recording).
#[derive(Default)]
struct InMemory(Vec<TickRecord>);

impl TickSink for InMemory {
    fn start(&mut self, _recording: &Recording) -> Result<(), SinkError> {
        Ok(())
    }
    fn tick(&mut self, _row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.0.push(*record);
        Ok(())
    }
}

/// Run one scenario closed-loop through the link and pacing of `opts`, keeping everything in
/// memory (the plant's whole recording and one [`TickRecord`] per tick).
///
/// `Err` only when the run cannot start (bad options, plant or link cannot be built); a failure
/// after the first tick is reported in [`RunResult::error`] with the records so far. Safe to
/// call from several threads at once (each call owns its plant, controller and link; iceoryx2
/// runs get unique service names unless `opts.service` is set).
pub fn run_scenario(scenario: &ValidScenario, opts: &RunOptions) -> Result<RunResult, StartError> {
    run_in_memory(scenario, opts, None)
}

/// [`run_scenario`] through a link the caller built (tests, custom transports); `opts.link`
/// is then only used in the summary's name of the link.
pub fn run_scenario_with_link(
    scenario: &ValidScenario,
    opts: &RunOptions,
    link: Box<dyn ControllerLink>,
) -> Result<RunResult, StartError> {
    run_in_memory(scenario, opts, Some(link))
}

fn run_in_memory(
    scenario: &ValidScenario,
    opts: &RunOptions,
    link: Option<Box<dyn ControllerLink>>,
) -> Result<RunResult, StartError> {
    let mut sink = InMemory::default();
    let mut r = run_inner(scenario, opts, Retention::All, link, &mut sink)?;
    r.records = sink.0;
    Ok(r)
}

/// Run one scenario, handing every row and tick record to `sink` as the run goes; the plant
/// keeps only what `retention` asks for ([`Retention::LastRow`]: memory independent of the
/// run's length). [`RunResult::records`] stays empty.
pub fn run_scenario_into(
    scenario: &ValidScenario,
    opts: &RunOptions,
    retention: Retention,
    sink: &mut dyn TickSink,
) -> Result<RunResult, StartError> {
    run_inner(scenario, opts, retention, None, sink)
}

/// Largest run accepted [ticks] (10⁵ s at 1 kHz): a rule of the valid scenario.
pub use maglev_scenario::MAX_TICKS;

/// The plant of a run and its tick count, after checking the options fit the scenario.
fn build_plant(scenario: &ValidScenario, opts: &RunOptions) -> Result<(Plant, u64), StartError> {
    if scenario.controller.loop_form == LoopForm::Paper && opts.link != LinkSpec::Inproc {
        return Err(StartError::PaperLoopLink(opts.link.clone()));
    }
    let plant = Plant::new(scenario).map_err(StartError::Plant)?;
    let ticks_planned = u64::from(plant.total_ticks());
    if ticks_planned == 0 {
        return Err(StartError::NoTicks(scenario.duration_s()));
    }
    Ok((plant, ticks_planned))
}

fn run_inner(
    scenario: &ValidScenario,
    opts: &RunOptions,
    retention: Retention,
    given_link: Option<Box<dyn ControllerLink>>,
    sink: &mut dyn TickSink,
) -> Result<RunResult, StartError> {
    let paper = scenario.controller.loop_form == LoopForm::Paper;
    let (mut plant, ticks_planned) = build_plant(scenario, opts)?;
    plant.set_retention(retention);
    let _affinity = AffinityGuard(match opts.pin_cpus {
        Some((cpu, _)) => Some(pin_thread_to_cpu(cpu).ok_or(StartError::Pin(cpu))?),
        None => None,
    });
    // Fix the iceoryx2 service name here so the summary can name it.
    let service = match opts.link {
        LinkSpec::Iceoryx2 if !paper => Some(
            opts.service
                .clone()
                .unwrap_or_else(iceoryx::unique_service_name),
        ),
        _ => None,
    };
    let mut link_opts = opts.clone();
    link_opts.service = service.clone();
    let mut link: Option<Box<dyn ControllerLink>> = match (paper, given_link) {
        (true, _) => None,
        (false, Some(l)) => Some(l),
        (false, None) => Some(open_link(scenario, &link_opts)?),
    };
    let link_name = link
        .as_ref()
        .map(|l| l.name().to_string())
        .unwrap_or_else(|| "none (paper loop)".to_string());

    let counter = Arc::new(AtomicU64::new(0));
    let progress = Progress::start(
        opts.progress,
        ticks_planned,
        counter.clone(),
        format!(
            "{} {} {}",
            scenario.name.as_str(),
            link_name,
            opts.mode.as_str()
        ),
    );
    let mut tl = TickLoop {
        plant: &mut plant,
        link: link.as_mut().map(|l| l.as_mut() as &mut dyn ControllerLink),
        link_name: &link_name,
        sink,
        stop: opts.stop.as_deref(),
        counter: &counter,
        ticks_planned,
        magnets: scenario.magnet_count() as u32,
        faults: crate::faults::FaultPlan::from_scenario(scenario),
        sensor_faults: None,
        params: opts.live_params.as_deref(),
        restart: RestartState::default(),
        record_every: u64::from(scenario.sim.record_every.max(1)),
    };
    tl.sensor_faults = tl.faults.sensor_faults();
    let period_ns = (scenario.sim.control_period_s * 1e9).round() as u64;
    let start = Instant::now();
    let (mut end, lateness) = match opts.mode {
        Mode::Lockstep => {
            let mut p = Lockstep {
                peer_timeout: opts.peer_timeout,
            };
            (run_ticks(&mut tl, &mut p), p.lateness())
        }
        Mode::Realtime => {
            let mut p = Realtime::new(&opts.realtime, period_ns, opts.peer_timeout);
            (run_ticks(&mut tl, &mut p), p.lateness())
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    let restart = tl.restart;
    drop(progress);

    // The run's error: the tick loop's, else the link's at shutdown.
    let mut error = end.error.take().map(|e| RunError::Tick(Arc::new(e)));
    let mut link_stats = LinkStats::default();
    if let Some(mut l) = link.take() {
        link_stats = l.stats();
        link_stats.peer_deaths += restart.deaths;
        link_stats.controller_restarts += restart.restarts;
        if let Err(e) = l.shutdown()
            && error.is_none()
        {
            error = Some(RunError::Shutdown(Arc::new(e)));
        }
    }
    Ok(RunResult {
        plant,
        records: Vec::new(),
        ticks: end.ticks,
        ticks_planned,
        wall_s,
        link: if paper {
            "inproc (paper loop, no controller)".into()
        } else {
            opts.link.to_string()
        },
        link_stats,
        mode: opts.mode,
        lateness,
        service,
        error,
        stopped_by_event: end.stopped_by_event,
        interrupted: end.interrupted,
        safety_trip_tick: end.safety_trip_tick,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_specs_parse() {
        assert_eq!("inproc".parse::<LinkSpec>().unwrap(), LinkSpec::Inproc);
        assert_eq!(
            "can:vcan0".parse::<LinkSpec>().unwrap(),
            LinkSpec::Can("vcan0".into())
        );
        assert!("can:".parse::<LinkSpec>().is_err());
        assert!("udp".parse::<LinkSpec>().is_err());
        assert!("fast".parse::<Mode>().is_err());
    }

    #[test]
    fn planned_ticks_rounds_to_the_period() {
        let mut s = Scenario::default();
        s.sim.duration_s = Some(0.5);
        assert_eq!(planned_ticks(&s), 500);
        s.sim.duration_s = Some(0.0005);
        assert_eq!(planned_ticks(&s), 1);
    }
}
