//! The tick loop ([`run_ticks`]), the same under every pacing policy: live parameter changes
//! at the tick boundary, sample → link → command (with the restart fault's kill and respawn),
//! plant apply and advance, the sink. It neither allocates nor does I/O itself.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use maglev_plant::{Plant, PlantError};
use maglev_shared::{CommandSample, SensorSample};

use super::pacing::Pacing;
use super::{SinkError, TickRecord, TickSink};
use crate::link::{ControllerLink, LinkError};
use crate::live::params::ParamInbox;

/// What the tick loop works on.
pub(super) struct TickLoop<'a> {
    pub(super) plant: &'a mut Plant,
    /// None in the paper loop form (the plant closes the loop itself).
    pub(super) link: Option<&'a mut dyn ControllerLink>,
    pub(super) link_name: &'a str,
    pub(super) sink: &'a mut dyn TickSink,
    pub(super) stop: Option<&'a AtomicBool>,
    pub(super) counter: &'a AtomicU64,
    pub(super) ticks_planned: u64,
    pub(super) magnets: u32,
    /// Plant-side faults (`[[faults]]`), applied to each command before the plant sees it.
    pub(super) faults: crate::faults::FaultPlan,
    /// Sensor faults (`[[faults]]`), applied to each sample before the link sees it.
    pub(super) sensor_faults: Option<crate::faults::SensorFaults>,
    /// Live parameter changes (`--live-params`), taken at the start of a tick.
    pub(super) params: Option<&'a ParamInbox>,
    /// Where a `controller_restart` fault stands.
    pub(super) restart: RestartState,
    /// Hand every N-th tick (and the last) to the sink (`sim.record_every`).
    pub(super) record_every: u64,
}

/// Where a `controller_restart` fault stands (the runner's side of it).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct RestartState {
    /// The controller was killed and not restarted yet.
    pub(super) killed: bool,
    /// The plant side has found it dead: the amplifiers hold the last command.
    pub(super) dead: bool,
    /// Deaths found.
    pub(super) deaths: u64,
    /// Controllers started again.
    pub(super) restarts: u64,
}

/// Why the tick loop ended early with an error (the run keeps what was recorded).
#[derive(Debug, thiserror::Error)]
pub enum TickError {
    /// The sink could not start (its outputs could not be opened).
    #[error(transparent)]
    SinkStart(SinkError),
    /// The sink could not take a tick.
    #[error("tick {tick}: {source}")]
    Sink {
        /// The tick.
        tick: u64,
        /// What the sink said.
        source: SinkError,
    },
    /// The link failed.
    #[error("tick {tick}: {source}")]
    Link {
        /// The tick.
        tick: u64,
        /// What the link said (boxed: the tick path returns this error by value).
        source: Box<LinkError>,
    },
    /// No command in time where the pacing does not reuse one (lockstep: the peer is dead).
    #[error(transparent)]
    NoCommand(Box<LinkError>),
    /// The link refused a live parameter change.
    #[error("tick {tick}: live parameter {name}: {source}")]
    Param {
        /// The tick it was to take effect.
        tick: u64,
        /// The parameter's path.
        name: String,
        /// What the link said.
        source: Box<LinkError>,
    },
    /// Live parameters in the paper loop form (no controller takes part).
    #[error("live parameters: the paper loop form has no controller to tune")]
    ParamsWithoutController,
    /// The plant could not advance.
    #[error("tick {tick}: {source}")]
    Plant {
        /// The tick.
        tick: u64,
        /// What the plant said.
        source: PlantError,
    },
}

/// How the tick loop ended.
#[derive(Default)]
pub(super) struct LoopEnd {
    pub(super) ticks: u64,
    pub(super) error: Option<TickError>,
    pub(super) stopped_by_event: bool,
    pub(super) interrupted: bool,
    pub(super) safety_trip_tick: Option<u64>,
}

/// Command status bits that mean the controller's safety logic tripped (a bridged hold over a
/// lost frame does not: `maglev_firmware::controller`, "What is a trip").
const SAFETY_BITS: u32 = maglev_shared::status::command::TRIP;

/// The tick loop, the same under every pacing policy.
pub(super) fn run_ticks<P: Pacing>(tl: &mut TickLoop<'_>, pacing: &mut P) -> LoopEnd {
    let mut end = LoopEnd::default();
    if let Err(e) = tl.sink.start(tl.plant.recording()) {
        end.error = Some(TickError::SinkStart(e));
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
            Err(source) => {
                end.error = Some(TickError::Plant { tick, source });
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
            && let Err(source) = tl.sink.tick(tl.plant.recording().last_row(), &record)
        {
            end.error = Some(TickError::Sink { tick, source });
            break;
        }
        if let Some(l) = tl.link.as_deref()
            && stats_every > 0
            && tick % stats_every == 0
            && let Err(source) = tl.sink.link_stats(&record, &l.stats())
        {
            end.error = Some(TickError::Sink { tick, source });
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
fn apply_param_changes(
    tl: &mut TickLoop<'_>,
    inbox: &ParamInbox,
    tick: u64,
) -> Result<(), TickError> {
    let Some(changes) = inbox.take(tick) else {
        return Ok(());
    };
    let Some(link) = tl.link.as_deref_mut() else {
        return Err(TickError::ParamsWithoutController);
    };
    for c in &changes {
        // The tick the controller runs it from (later than `tick` on CAN: several ticks on
        // the wire, applied at the tick the link announced).
        let at = link
            .apply_params(c, tick)
            .map_err(|source| TickError::Param {
                tick,
                name: c.name.clone(),
                source: Box::new(source),
            })?;
        tl.sink
            .parameter_change(at, c)
            .map_err(|source| TickError::Sink { tick, source })?;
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
) -> Result<Option<CommandSample>, TickError> {
    use crate::faults::RestartStep;
    let mut tick_start = tick_start;
    match faults.restart(sample.tick) {
        Some(RestartStep::Kill) if !r.killed => {
            link.kill_controller().map_err(|source| TickError::Link {
                tick,
                source: Box::new(source),
            })?;
            r.killed = true;
        }
        Some(RestartStep::Start) if r.killed => {
            link.restart_controller()
                .map_err(|source| TickError::Link {
                    tick,
                    source: Box::new(source),
                })?;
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
        Err(source) => Err(TickError::Link {
            tick,
            source: Box::new(source),
        }),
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
) -> Result<Option<CommandSample>, TickError> {
    let got = link
        .send(sample)
        .and_then(|()| link.receive(sample.tick, pacing.command_deadline(tick, tick_start)));
    match got {
        Ok(Some(c)) => Ok(Some(c)),
        Ok(None) if pacing.reuses_late_command(tick) => Ok(None),
        Ok(None) => Err(TickError::NoCommand(Box::new(LinkError::PeerDead {
            link: link_name.to_string(),
            detail: format!("no command for tick {} in time", sample.tick),
        }))),
        Err(source) => Err(TickError::Link {
            tick,
            source: Box::new(source),
        }),
    }
}
