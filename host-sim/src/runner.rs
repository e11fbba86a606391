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
mod options;
pub mod pacing;
mod progress;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use maglev_plant::{Plant, Recording, Retention};
use maglev_scenario::{LoopForm, Scenario, ValidScenario};
use maglev_shared::{CommandSample, SensorSample};

use crate::ctl::process::{CtlArgs, CtlLink, CtlSpawn};
use crate::link::iceoryx::{self, IceoryxOptions, WakeUp};
use crate::link::{ControllerLink, LinkError, LinkStats, inproc};
use crate::live::params::{ParamChange, ParamInbox};
pub use options::{LinkSpec, Mode, RealtimeOptions, RunOptions};
pub use pacing::pin_thread_to_cpu;
use pacing::{AffinityGuard, Lockstep, Pacing, Realtime};
use progress::Progress;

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
    pub error: Option<String>,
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

/// Open the link a [`RunOptions`] names (not used in paper loop form).
pub fn open_link(scenario: &ValidScenario, opts: &RunOptions) -> Result<Box<dyn ControllerLink>> {
    match &opts.link {
        LinkSpec::Inproc => Ok(inproc::open(scenario)),
        LinkSpec::Iceoryx2 => {
            let mut io = IceoryxOptions::new(opts.service.clone());
            io.peer_timeout = opts.peer_timeout;
            io.wakeup = opts.wakeup.unwrap_or(match opts.mode {
                Mode::Lockstep => WakeUp::BusyPoll,
                Mode::Realtime => WakeUp::Event,
            });
            if opts.mode == Mode::Realtime {
                io.wait_nap = Some(Duration::from_micros(10));
            }
            io.config = Some(crate::amplifier::config_set(scenario).map_err(|error| {
                LinkError::Protocol {
                    link: opts.link.to_string(),
                    error,
                }
            })?);
            if !opts.external_controller {
                // Realtime: let the controller sleep between ticks (see ctl::iceoryx).
                let path = opts.scenario_path.clone().unwrap_or_default();
                let mut args = CtlArgs::new(CtlLink::Iceoryx2, path);
                args.cpu = opts.pin_cpus.map(|(_, cpu)| cpu);
                if opts.mode == Mode::Realtime {
                    (args.spin_us, args.nap_us) = (30, 20);
                    args.rt_priority = opts.realtime.fifo_priority;
                }
                io.spawn = Some(CtlSpawn {
                    exe: opts.controller_exe.clone(),
                    scenario: scenario.clone(),
                    args,
                });
            }
            Ok(iceoryx::open(&io)?)
        }
        LinkSpec::CanLoopback => Ok(crate::link::can_loopback::open(
            scenario,
            opts.can_log.as_deref(),
        )?),
        LinkSpec::Can(iface) => {
            // The controller process gets the effective scenario (file + --set) from the link.
            let path = opts.scenario_path.clone().unwrap_or_default();
            Ok(crate::link::socketcan::open(
                iface,
                &path,
                scenario,
                opts.can_log.as_deref(),
                !opts.external_controller,
            )?)
        }
    }
}

/// Where the finished ticks of a run go.
pub trait TickSink {
    /// Once before the first tick: the plant's recording, holding row 0 (t = 0, before any
    /// command) as its [`Recording::last_row`](maglev_plant::Recording::last_row).
    fn start(&mut self, recording: &Recording) -> Result<(), String>;
    /// One finished tick: the recording's row at its end and what the tick left behind.
    /// An error (e.g. the disk is full) ends the run with that error.
    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), String>;
    /// How often (every n-th tick, 0 = never) the sink wants the link's counters
    /// ([`Self::link_stats`]); asked once before the first tick.
    fn link_stats_every(&self) -> u64 {
        0
    }
    /// The link's counters after `record`'s tick (runs with a link only).
    fn link_stats(&mut self, _record: &TickRecord, _stats: &LinkStats) -> Result<(), String> {
        Ok(())
    }
    /// A live parameter change took effect at `tick` (its command is the first computed with
    /// it; `--live-params`).
    fn parameter_change(&mut self, _tick: u64, _change: &ParamChange) -> Result<(), String> {
        Ok(())
    }
}

/// Keeps every [`TickRecord`] in memory (the rows stay in the plant's recording).
#[derive(Default)]
struct InMemory(Vec<TickRecord>);

impl TickSink for InMemory {
    fn start(&mut self, _recording: &Recording) -> Result<(), String> {
        Ok(())
    }
    fn tick(&mut self, _row: &[f64], record: &TickRecord) -> Result<(), String> {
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
pub fn run_scenario(scenario: &ValidScenario, opts: &RunOptions) -> Result<RunResult> {
    run_in_memory(scenario, opts, None)
}

/// [`run_scenario`] through a link the caller built (tests, custom transports); `opts.link`
/// is then only used in the summary's name of the link.
pub fn run_scenario_with_link(
    scenario: &ValidScenario,
    opts: &RunOptions,
    link: Box<dyn ControllerLink>,
) -> Result<RunResult> {
    run_in_memory(scenario, opts, Some(link))
}

fn run_in_memory(
    scenario: &ValidScenario,
    opts: &RunOptions,
    link: Option<Box<dyn ControllerLink>>,
) -> Result<RunResult> {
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
) -> Result<RunResult> {
    run_inner(scenario, opts, retention, None, sink)
}

/// Largest run accepted [ticks] (10⁵ s at 1 kHz): a rule of the valid scenario.
pub use maglev_scenario::MAX_TICKS;

/// The plant of a run and its tick count, after checking the options fit the scenario.
fn build_plant(scenario: &ValidScenario, opts: &RunOptions) -> Result<(Plant, u64)> {
    if scenario.controller.loop_form == LoopForm::Paper && opts.link != LinkSpec::Inproc {
        bail!(
            "controller.loop = paper closes the loop inside the plant (Eqs. 6, 16–17): no \
             controller and no link take part; use --link inproc (got `{}`)",
            opts.link
        );
    }
    let plant = Plant::new(scenario).map_err(|e| anyhow!("{e}"))?;
    let ticks_planned = u64::from(plant.total_ticks());
    if ticks_planned == 0 {
        bail!(
            "the scenario has no ticks to run (duration {} s)",
            scenario.duration_s()
        );
    }
    Ok((plant, ticks_planned))
}

fn run_inner(
    scenario: &ValidScenario,
    opts: &RunOptions,
    retention: Retention,
    given_link: Option<Box<dyn ControllerLink>>,
    sink: &mut dyn TickSink,
) -> Result<RunResult> {
    let paper = scenario.controller.loop_form == LoopForm::Paper;
    let (mut plant, ticks_planned) = build_plant(scenario, opts)?;
    plant.set_retention(retention);
    let _affinity = AffinityGuard(match opts.pin_cpus {
        Some((cpu, _)) => Some(
            pin_thread_to_cpu(cpu)
                .ok_or_else(|| anyhow!("--pin-cpus: cannot pin the tick loop to CPU {cpu}"))?,
        ),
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

    let mut link_stats = LinkStats::default();
    if let Some(mut l) = link.take() {
        link_stats = l.stats();
        link_stats.peer_deaths += restart.deaths;
        link_stats.controller_restarts += restart.restarts;
        if let Err(e) = l.shutdown()
            && end.error.is_none()
        {
            end.error = Some(e.to_string());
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
        error: end.error,
        stopped_by_event: end.stopped_by_event,
        interrupted: end.interrupted,
        safety_trip_tick: end.safety_trip_tick,
    })
}

/// What the tick loop works on.
struct TickLoop<'a> {
    plant: &'a mut Plant,
    /// None in the paper loop form (the plant closes the loop itself).
    link: Option<&'a mut dyn ControllerLink>,
    link_name: &'a str,
    sink: &'a mut dyn TickSink,
    stop: Option<&'a AtomicBool>,
    counter: &'a AtomicU64,
    ticks_planned: u64,
    magnets: u32,
    /// Plant-side faults (`[[faults]]`), applied to each command before the plant sees it.
    faults: crate::faults::FaultPlan,
    /// Sensor faults (`[[faults]]`), applied to each sample before the link sees it.
    sensor_faults: Option<crate::faults::SensorFaults>,
    /// Live parameter changes (`--live-params`), taken at the start of a tick.
    params: Option<&'a ParamInbox>,
    /// Where a `controller_restart` fault stands.
    restart: RestartState,
    /// Hand every N-th tick (and the last) to the sink (`sim.record_every`).
    record_every: u64,
}

/// Where a `controller_restart` fault stands (the runner's side of it).
#[derive(Clone, Copy, Debug, Default)]
struct RestartState {
    /// The controller was killed and not restarted yet.
    killed: bool,
    /// The plant side has found it dead: the amplifiers hold the last command.
    dead: bool,
    /// Deaths found.
    deaths: u64,
    /// Controllers started again.
    restarts: u64,
}

/// How the tick loop ended.
#[derive(Default)]
struct LoopEnd {
    ticks: u64,
    error: Option<String>,
    stopped_by_event: bool,
    interrupted: bool,
    safety_trip_tick: Option<u64>,
}

/// Command status bits that mean the controller's safety logic tripped (a bridged hold over a
/// lost frame does not: `maglev_firmware::controller`, "What is a trip").
const SAFETY_BITS: u32 = maglev_shared::status::command::TRIP;

/// The tick loop, the same under every pacing policy.
fn run_ticks<P: Pacing>(tl: &mut TickLoop<'_>, pacing: &mut P) -> LoopEnd {
    let mut end = LoopEnd::default();
    if let Err(e) = tl.sink.start(tl.plant.recording()) {
        end.error = Some(e);
        return end;
    }
    let mut last_cmd = CommandSample::zeroed(tl.magnets);
    let stats_every = tl.sink.link_stats_every();
    for tick in 0..tl.ticks_planned {
        if tl.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            end.interrupted = true;
            break;
        }
        if let Some(inbox) = tl.params
            && let Err(e) = apply_param_changes(tl, inbox, tick)
        {
            end.error = Some(e);
            break;
        }
        let lateness_ns = pacing.start_tick(tick);
        let tick_start = Instant::now();
        let mut sample = tl.plant.sense();
        if let Some(f) = tl.sensor_faults.as_mut() {
            f.apply(&mut sample);
        }
        let stalled = tl.faults.stalled(sample.tick);
        let (command, command_late) = match tl.link.as_deref_mut() {
            None => (last_cmd, false),
            // A stalled plant side sends nothing; the amplifiers hold the last command.
            Some(_) if stalled => (last_cmd, true),
            Some(l) => match link_command(
                l,
                &mut tl.restart,
                &tl.faults,
                &sample,
                (tick, tick_start),
                pacing,
                tl.link_name,
            ) {
                Ok(Some(c)) => (c, false),
                Ok(None) => (last_cmd, true),
                Err(e) => {
                    end.error = Some(e);
                    break;
                }
            },
        };
        if tl.link.is_some() {
            tl.plant.apply(&tl.faults.applied(sample.tick, &command));
        }
        last_cmd = command;
        let report = match tl.plant.advance() {
            Ok(r) => r,
            Err(e) => {
                end.error = Some(format!("tick {tick}: {e}"));
                break;
            }
        };
        if end.safety_trip_tick.is_none() && command.status & SAFETY_BITS != 0 {
            end.safety_trip_tick = Some(tick);
        }
        pacing.record(lateness_ns, command_late);
        let record = TickRecord {
            sample,
            command,
            lateness_ns,
            command_late,
        };
        end.ticks = tick + 1;
        tl.counter.store(end.ticks, Ordering::Relaxed);
        let last = report.stop
            || report.finished
            || tl.plant.is_finished()
            || end.ticks == tl.ticks_planned;
        if (end.ticks % tl.record_every == 0 || last)
            && let Err(e) = tl.sink.tick(tl.plant.recording().last_row(), &record)
        {
            end.error = Some(format!("tick {tick}: {e}"));
            break;
        }
        if let Some(l) = tl.link.as_deref()
            && stats_every > 0
            && tick % stats_every == 0
            && let Err(e) = tl.sink.link_stats(&record, &l.stats())
        {
            end.error = Some(format!("tick {tick}: {e}"));
            break;
        }
        if report.stop {
            end.stopped_by_event = true;
            break;
        }
        if report.finished || tl.plant.is_finished() {
            break;
        }
    }
    end
}

/// Hand the live parameter changes queued since the last tick to the link, before tick `tick`'s
/// sample (so its command is the first computed with them), and to the sink.
fn apply_param_changes(tl: &mut TickLoop<'_>, inbox: &ParamInbox, tick: u64) -> Result<(), String> {
    let Some(changes) = inbox.take(tick) else {
        return Ok(());
    };
    let Some(link) = tl.link.as_deref_mut() else {
        return Err("live parameters: the paper loop form has no controller to tune".into());
    };
    for c in &changes {
        // The tick the controller runs it from (later than `tick` on CAN: several ticks on
        // the wire, applied at the tick the link announced).
        let at = link
            .apply_params(c, tick)
            .map_err(|e| format!("tick {tick}: live parameter {}: {e}", c.name))?;
        tl.sink
            .parameter_change(at, c)
            .map_err(|e| format!("tick {tick}: {e}"))?;
    }
    Ok(())
}

/// The command of one tick through the link, with the steps of a `controller_restart` fault:
/// on its first tick the controller is killed, and the plant side finds out as it would about
/// a crash (the link's dead-peer error, counted); until the window ends the amplifiers hold the
/// last command (`Ok(None)`); on the first tick after it a fresh controller is started and
/// agrees on the configuration again, and the tick is exchanged with it.
fn link_command<P: Pacing>(
    link: &mut dyn ControllerLink,
    r: &mut RestartState,
    faults: &crate::faults::FaultPlan,
    sample: &SensorSample,
    (tick, tick_start): (u64, Instant),
    pacing: &P,
    link_name: &str,
) -> Result<Option<CommandSample>, String> {
    use crate::faults::RestartStep;
    let mut tick_start = tick_start;
    match faults.restart(sample.tick) {
        Some(RestartStep::Kill) if !r.killed => {
            link.kill_controller()
                .map_err(|e| format!("tick {tick}: {e}"))?;
            r.killed = true;
        }
        Some(RestartStep::Start) if r.killed => {
            link.restart_controller()
                .map_err(|e| format!("tick {tick}: {e}"))?;
            // The tick's command is due a period after the new controller agreed (lockstep
            // time stands still meanwhile; in realtime this tick is late, and counted).
            tick_start = Instant::now();
            *r = RestartState {
                killed: false,
                dead: false,
                restarts: r.restarts + 1,
                ..*r
            };
        }
        _ => {}
    }
    if r.dead {
        return Ok(None);
    }
    if !r.killed {
        return exchange(link, sample, tick, tick_start, pacing, link_name);
    }
    let got = link
        .send(sample)
        .and_then(|()| link.receive(sample.tick, pacing.command_deadline(tick, tick_start)));
    match got {
        Ok(Some(c)) => Ok(Some(c)),
        Ok(None) | Err(LinkError::PeerDead { .. }) => {
            r.dead = true;
            r.deaths += 1;
            Ok(None)
        }
        Err(e) => Err(format!("tick {tick}: {e}")),
    }
}

/// Send tick `tick`'s sample and wait for its command until the pacing's deadline.
/// `Ok(None)`: the command is late and the pacing reuses the last one.
fn exchange<P: Pacing>(
    link: &mut dyn ControllerLink,
    sample: &SensorSample,
    tick: u64,
    tick_start: Instant,
    pacing: &P,
    link_name: &str,
) -> Result<Option<CommandSample>, String> {
    let got = link
        .send(sample)
        .and_then(|()| link.receive(sample.tick, pacing.command_deadline(tick, tick_start)));
    match got {
        Ok(Some(c)) => Ok(Some(c)),
        Ok(None) if pacing.reuses_late_command(tick) => Ok(None),
        Ok(None) => Err(LinkError::PeerDead {
            link: link_name.to_string(),
            detail: format!("no command for tick {} in time", sample.tick),
        }
        .to_string()),
        Err(e) => Err(format!("tick {tick}: {e}")),
    }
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
