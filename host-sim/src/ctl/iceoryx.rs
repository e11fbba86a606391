//! `maglev-ctl --link iceoryx2`: the firmware [`Controller`] behind the iceoryx2 services of
//! [`crate::link::iceoryx`].
//!
//! One process serves one run: it waits (bounded) for the first sample, answers every sample with
//! `Controller::step`, and ends on the runner's stop message, on SIGTERM/SIGINT, or with an error
//! when the runner falls silent for longer than the peer timeout (never an infinite wait).
//! Wake-up: busy-poll (spin, then `sched_yield`), and short naps once idle for longer than the
//! spin window — see the module docs of [`crate::link::iceoryx`] for why. In realtime runs the
//! runner starts it with a short spin window and 20 µs naps: a process that sleeps between
//! ticks is woken promptly by the scheduler, whereas one that spins for the whole millisecond
//! is treated as a CPU hog and preempted for milliseconds by other work on a loaded machine.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::prelude::*;
use maglev_firmware::Controller;
use maglev_shared::config::Scenario;
use maglev_shared::params::ControllerParams;

use crate::link::iceoryx::{
    CONTROL_STOP, CommandPayload, EVENT_SPIN, SensorPayload, WakeUp, backoff, cleanup_dead_nodes,
    event_names, open_doorbell, open_pubsub, service_names,
};

/// Options of the controller side.
#[derive(Clone, Debug)]
pub struct CtlOptions {
    /// The run's service name (the runner's `--service`).
    pub service: String,
    /// After the first sample, a runner silent for longer than this is dead.
    pub peer_timeout: Duration,
    /// How long to wait for the first sample.
    pub connect_timeout: Duration,
    /// Busy-poll this long after the last sample before napping.
    pub spin_window: Duration,
    /// Length of one nap once idle past the spin window ([`WakeUp::BusyPoll`]).
    pub nap: Duration,
    /// Wake-up strategy (the runner's `--wakeup`).
    pub wakeup: WakeUp,
}

/// What the controller process did.
#[derive(Clone, Copy, Debug, Default)]
pub struct CtlReport {
    /// Samples answered.
    pub samples: u64,
    /// Samples whose tick did not follow the previous one.
    pub tick_jumps: u64,
    /// Dead iceoryx2 nodes cleaned up at start.
    pub dead_nodes_cleaned: usize,
}

/// Serve one run; returns when the runner sends its stop message.
pub fn run(scenario: &Scenario, opts: &CtlOptions) -> Result<CtlReport> {
    crate::link::iceoryx::quiet_iceoryx_logs();
    let mut report = CtlReport {
        dead_nodes_cleaned: cleanup_dead_nodes(),
        ..CtlReport::default()
    };
    let node_name: NodeName = "maglev-ctl"
        .try_into()
        .map_err(|e| anyhow!("node name: {e:?}"))?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(|e| anyhow!("cannot create the iceoryx2 node: {e:?}"))?;
    node.try_cleanup_dead_nodes();
    let (sensor_name, command_name) = service_names(&opts.service);
    let sensor_service =
        open_pubsub::<SensorPayload>(&node, &sensor_name).map_err(|e| anyhow!(e))?;
    let command_service =
        open_pubsub::<CommandPayload>(&node, &command_name).map_err(|e| anyhow!(e))?;
    let subscriber = sensor_service
        .subscriber_builder()
        .create()
        .map_err(|e| anyhow!("subscriber on `{sensor_name}`: {e:?}"))?;
    let publisher = command_service
        .publisher_builder()
        .create()
        .map_err(|e| anyhow!("publisher on `{command_name}`: {e:?}"))?;

    let (ev_sensor, ev_command) = event_names(&opts.service);
    let (notifier, listener) =
        open_doorbell(&node, &ev_command, &ev_sensor).map_err(|e| anyhow!("{e}"))?;

    let mut controller = Controller::new(ControllerParams::from_scenario(scenario));
    let started = Instant::now();
    let mut last_sample: Option<Instant> = None;
    let mut last_tick: Option<u32> = None;
    let mut polls: u32 = 0;
    loop {
        if let Some(s) = subscriber
            .receive()
            .map_err(|e| anyhow!("receive on `{sensor_name}`: {e:?}"))?
        {
            let payload = *s.payload();
            drop(s);
            if payload.control == CONTROL_STOP {
                return Ok(report);
            }
            let sample = payload.sample;
            if let Some(t) = last_tick
                && sample.tick != t.wrapping_add(1)
            {
                report.tick_jumps += 1;
            }
            last_tick = Some(sample.tick);
            let command = controller.step(&sample);
            let loan = publisher
                .loan_uninit()
                .map_err(|e| anyhow!("loan on `{command_name}`: {e:?}"))?;
            loan.write_payload(CommandPayload { command })
                .send()
                .map_err(|e| anyhow!("send on `{command_name}`: {e:?}"))?;
            if opts.wakeup == WakeUp::Event {
                notifier
                    .notify()
                    .map_err(|e| anyhow!("notify on `{ev_command}`: {e:?}"))?;
            }
            report.samples += 1;
            last_sample = Some(Instant::now());
            polls = 0;
            continue;
        }
        let now = Instant::now();
        let idle = match last_sample {
            Some(t) => {
                let idle = now.duration_since(t);
                if idle > opts.peer_timeout {
                    bail!(
                        "runner silent for {:?} (> peer timeout {:?}) after {} samples on service \
                         `{}`; it died or stalled",
                        idle,
                        opts.peer_timeout,
                        report.samples,
                        opts.service
                    );
                }
                idle
            }
            None => {
                let idle = now.duration_since(started);
                if idle > opts.connect_timeout {
                    bail!(
                        "no sample on service `{}` within {:?}; is `host-sim run --link iceoryx2 \
                         --service {}` running?",
                        opts.service,
                        opts.connect_timeout,
                        opts.service
                    );
                }
                idle
            }
        };
        if opts.wakeup == WakeUp::Event && idle > EVENT_SPIN.min(opts.spin_window) {
            let woken = listener
                .timed_wait(|_| {}, Duration::from_millis(1))
                .map_err(|e| anyhow!("listener on `{ev_sensor}`: {e:?}"))?;
            if woken == 0 {
                node.wait(Duration::ZERO)
                    .map_err(|e| anyhow!("stopped by signal: {e:?}"))
                    .context("maglev-ctl")?;
            }
        } else if idle > opts.spin_window {
            node.wait(opts.nap)
                .map_err(|e| anyhow!("stopped by signal: {e:?}"))
                .context("maglev-ctl")?;
        } else {
            if polls & 0xFFF == 0xFFF {
                node.wait(Duration::ZERO)
                    .map_err(|e| anyhow!("stopped by signal: {e:?}"))
                    .context("maglev-ctl")?;
            }
            backoff(polls);
            polls = polls.wrapping_add(1);
        }
    }
}
