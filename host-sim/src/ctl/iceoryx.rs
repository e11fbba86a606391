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

use iceoryx2::node::Node;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;
use maglev_firmware::Controller;
use maglev_scenario::ValidScenario;
use maglev_shared::can::handshake::{self, ConfigSet};

use crate::ctl::process::READY_LINE;
use crate::link::LinkError;
use crate::link::iceoryx::{
    CONTROL_PARAMS, CONTROL_STOP, CommandPayload, ConfigPorts, EVENT_SPIN, IoxError, WakeUp,
    backoff, cleanup_dead_nodes, event_names, iox, open_doorbell, open_run_services, publisher_on,
    subscriber_on,
};

const LINK: &str = "iceoryx2";

fn transport(error: IoxError) -> LinkError {
    LinkError::Iceoryx {
        link: LINK.into(),
        error,
    }
}

fn silent(detail: String) -> LinkError {
    LinkError::PeerDead {
        link: LINK.into(),
        detail,
    }
}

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
    /// Live parameter changes applied.
    pub param_changes: u64,
}

/// A live parameter change ([`CONTROL_PARAMS`]): take the plant's newest set, apply it if it
/// is a configuration this controller can run (same protocol items, decodable), and answer with
/// the set it runs now — the new one, or the unchanged one so that the plant side names the
/// first differing item.
#[cold]
fn apply_live_params(
    ports: &ConfigPorts,
    controller: &mut Controller,
    own: &mut ConfigSet,
) -> Result<bool, LinkError> {
    let mut applied = false;
    if let Some(set) = ports.receive().map_err(transport)?
        && let Some(params) = set.params()
        && own.with_params(&params) == set
    {
        controller.apply_params(params);
        *own = set;
        applied = true;
    }
    ports.publish(own).map_err(transport)?;
    Ok(applied)
}

/// How long a controller that found a mismatch waits for the plant side to read its set.
const MISMATCH_LINGER: Duration = Duration::from_secs(2);

/// The controller side of the handshake: wait (up to the connect timeout) for the plant's set,
/// answer with `own`, compare. On a mismatch wait until the plant has read the answer (it
/// disconnects) so both sides name the same item.
fn controller_handshake(
    node: &Node<ipc::Service>,
    ports: &ConfigPorts,
    own: &ConfigSet,
    opts: &CtlOptions,
) -> Result<(), LinkError> {
    let start = Instant::now();
    let plant = loop {
        if let Some(set) = ports.receive().map_err(transport)? {
            break set;
        }
        if start.elapsed() > opts.connect_timeout {
            return Err(silent(format!(
                "no plant side on service `{}` within {:?}; is `host-sim run --link iceoryx2 \
                 --external-controller --service {}` running?",
                opts.service, opts.connect_timeout, opts.service
            )));
        }
        if node.wait(Duration::from_micros(500)).is_err() {
            return Err(silent("stopped by a signal before the handshake".into()));
        }
    };
    ports.publish(own).map_err(transport)?;
    match handshake::compare(&plant, own) {
        None => Ok(()),
        Some(mismatch) => {
            let t0 = Instant::now();
            while ports.peer_connected(node) && t0.elapsed() < MISMATCH_LINGER {
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(LinkError::ConfigMismatch {
                link: LINK.into(),
                mismatch,
            })
        }
    }
}

/// Between samples: give up when the runner has been silent for longer than the connect
/// timeout (before the first sample: the plant side may still be setting up its run) or the
/// peer timeout (after it); otherwise wait in the way `opts.wakeup` says and report whether a
/// termination request (SIGTERM / SIGINT) arrived. `(idle, samples)`: time since the last
/// sample and samples served.
fn wait_idle(
    node: &Node<ipc::Service>,
    listener: &iceoryx2::port::listener::Listener<ipc::Service>,
    opts: &CtlOptions,
    (idle, samples): (Duration, u64),
    polls: &mut u32,
    ev_sensor: &str,
) -> Result<bool, LinkError> {
    let limit = if samples == 0 {
        opts.connect_timeout
    } else {
        opts.peer_timeout
    };
    if idle > limit {
        return Err(silent(format!(
            "runner silent for {idle:?} (> {limit:?}) after {samples} samples on service `{}`; it \
             died or stalled",
            opts.service
        )));
    }
    Ok(
        if opts.wakeup == WakeUp::Event && idle > EVENT_SPIN.min(opts.spin_window) {
            // SIGTERM / SIGINT interrupt the wait: no wake-up, the stop check below decides.
            let woken = match listener.timed_wait(|_| {}, Duration::from_millis(1)) {
                Ok(n) => n,
                Err(ListenerWaitError::InterruptSignal) => 0,
                Err(e) => return Err(transport(iox(format!("listener on `{ev_sensor}`"))(e))),
            };
            woken == 0 && node.wait(Duration::ZERO).is_err()
        } else if idle > opts.spin_window {
            node.wait(opts.nap).is_err()
        } else {
            let check = *polls & 0xFFF == 0xFFF && node.wait(Duration::ZERO).is_err();
            backoff(*polls);
            *polls = polls.wrapping_add(1);
            check
        },
    )
}

/// Serve one run; returns when the runner sends its stop message or a termination signal
/// arrives. `config`: what the plant side must agree on (see [`crate::ctl::process`]).
pub fn run(
    scenario: &ValidScenario,
    config: &ConfigSet,
    opts: &CtlOptions,
) -> Result<CtlReport, LinkError> {
    crate::link::iceoryx::quiet_iceoryx_logs();
    let mut report = CtlReport {
        dead_nodes_cleaned: cleanup_dead_nodes(),
        ..CtlReport::default()
    };
    // `run` keeps both services alive while the ports are in use.
    let run = open_run_services(
        "maglev-ctl",
        SignalHandlingMode::HandleTerminationRequests,
        &opts.service,
    )
    .map_err(transport)?;
    let (node, sensor_name, command_name) = (run.node, run.sensor_name, run.command_name);
    let subscriber = subscriber_on(&run.sensor, &sensor_name).map_err(transport)?;
    let publisher = publisher_on(&run.command, &command_name).map_err(transport)?;
    let (ev_sensor, ev_command) = event_names(&opts.service);
    let (notifier, listener) = open_doorbell(&node, &ev_command, &ev_sensor).map_err(transport)?;
    let config_ports = ConfigPorts::open(&node, &opts.service, false).map_err(transport)?;
    eprintln!(
        "maglev-ctl: on iceoryx2 service `{}` (K = {}): {READY_LINE}",
        opts.service,
        scenario.magnet_count()
    );
    controller_handshake(&node, &config_ports, config, opts)?;

    let mut controller = Controller::new(maglev_scenario::controller_params(scenario));
    let mut own = *config;
    let mut last_sample = Instant::now();
    let mut last_tick: Option<u32> = None;
    let mut polls: u32 = 0;
    loop {
        if let Some(s) = subscriber
            .receive()
            .map_err(|e| transport(iox(format!("receive on `{sensor_name}`"))(e)))?
        {
            let payload = *s.payload();
            drop(s);
            if payload.control == CONTROL_STOP {
                return Ok(report);
            }
            if payload.control == CONTROL_PARAMS
                && apply_live_params(&config_ports, &mut controller, &mut own)?
            {
                report.param_changes += 1;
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
                .map_err(|e| transport(iox(format!("loan on `{command_name}`"))(e)))?;
            loan.write_payload(CommandPayload { command })
                .send()
                .map_err(|e| transport(iox(format!("send on `{command_name}`"))(e)))?;
            if opts.wakeup == WakeUp::Event {
                notifier
                    .notify()
                    .map_err(|e| transport(iox(format!("notify on `{ev_command}`"))(e)))?;
            }
            report.samples += 1;
            last_sample = Instant::now();
            polls = 0;
            continue;
        }
        let stopped = wait_idle(
            &node,
            &listener,
            opts,
            (last_sample.elapsed(), report.samples),
            &mut polls,
            &ev_sensor,
        )?;
        if stopped {
            eprintln!("maglev-ctl: stopped by a termination request");
            return Ok(report);
        }
    }
}
