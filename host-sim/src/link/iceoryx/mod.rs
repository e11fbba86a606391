//! The `iceoryx2` link: samples and commands as zero-copy payloads in shared memory, to a
//! `maglev-ctl --link iceoryx2` process.
//!
//! Two publish–subscribe services per run, `maglev-hil/<service>/sensor` (runner → controller)
//! and `maglev-hil/<service>/command` (controller → runner), history 0, a small buffer that
//! overwrites the oldest sample (the runner matches commands to ticks and counts the rest as
//! late).
//!
//! **Wake-up strategy** ([`WakeUp`], chosen per run; `auto` = busy-poll in lockstep, event in
//! realtime). The recipe's figures on these 2-vCPU VMs: both sides busy-polling on their own CPU
//! round-trip in 1.2–1.4 µs (p50); a Listener/WaitSet wake-up costs 7–8 µs on one CPU and any
//! blocking hand-off between vCPUs 55–67 µs (p50), 370–470 µs (p99.9), because waking an idle
//! vCPU costs ~35–40 µs each way. So lockstep, where both sides are busy all the time, polls
//! (spin, then `sched_yield`, so two pollers sharing a CPU hand over at once instead of at
//! scheduler ticks); measured here (`benches/links.rs`, load average 3–4 from other work):
//! tick round trip p50 1.65 µs, p99 88 µs. In realtime each side is idle for most of every
//! millisecond, and a process that spins through it is treated as a CPU hog and preempted for
//! milliseconds by other work; there both sides spin 20 µs and then block on an iceoryx2 event
//! listener the peer notifies after each publish (p50 49 µs, p99 143 µs, well inside the
//! 500 µs command budget; 60 s at 1 kHz under SCHED_FIFO: 8 late commands of 60 000).
//!
//! Liveness: a command missing for longer than the peer timeout (100 ms by default) is
//! [`LinkError::PeerDead`], and a spawned controller that exited is reported with its exit
//! status; the runner never waits forever.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use maglev_shared::can::handshake::{self, ConfigSet};
use maglev_shared::{CommandSample, SensorSample};

use super::{ControllerLink, LinkError, LinkStats};
use crate::ctl::process::{CtlProcess, CtlSpawn};

pub mod service;
pub use service::*;

const LINK: &str = "iceoryx2";

fn transport(error: IoxError) -> LinkError {
    LinkError::Iceoryx {
        link: LINK.into(),
        error,
    }
}

/// Options of the runner side of the link.
#[derive(Clone, Debug)]
pub struct IceoryxOptions {
    /// The run's service name (see [`unique_service_name`]).
    pub service: String,
    /// A peer silent for longer than this is dead.
    pub peer_timeout: Duration,
    /// How long to wait for the controller to connect at start.
    pub connect_timeout: Duration,
    /// Start `maglev-ctl` (None: `--external-controller`, one is already running).
    pub spawn: Option<CtlSpawn>,
    /// The configuration the controller must agree on before the first tick
    /// (`maglev_shared::can::handshake`); None: no handshake (a raw echo peer in benches).
    pub config: Option<ConfigSet>,
    /// While waiting for a command, nap this long between polls after a short spin instead of
    /// `sched_yield` (realtime runs: a SCHED_FIFO runner that yields never lets a normal
    /// controller on its CPU run — priority inversion).
    pub wait_nap: Option<Duration>,
    /// Wake-up strategy of both sides.
    pub wakeup: WakeUp,
}

impl IceoryxOptions {
    /// Defaults: a unique service name, 100 ms peer timeout, 10 s to connect, no spawn, no
    /// handshake.
    pub fn new(service: Option<String>) -> Self {
        Self {
            service: service.unwrap_or_else(unique_service_name),
            peer_timeout: DEFAULT_PEER_TIMEOUT,
            connect_timeout: Duration::from_secs(10),
            spawn: None,
            config: None,
            wait_nap: None,
            wakeup: WakeUp::BusyPoll,
        }
    }
}

/// The runner side: publishes samples, subscribes to commands.
pub struct IceoryxLink {
    name: String,
    service: String,
    // Field order = drop order: ports before their node.
    publisher: Publisher<ipc::Service, SensorPayload, ()>,
    subscriber: Subscriber<ipc::Service, CommandPayload, ()>,
    /// The handshake's ports, kept for a restarted controller.
    config_ports: ConfigPorts,
    _node: Node<ipc::Service>,
    child: Option<CtlProcess>,
    peer_timeout: Duration,
    wait_nap: Option<Duration>,
    wakeup: WakeUp,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    /// When the oldest sample still without any reply was sent.
    unanswered_since: Option<Instant>,
    stats: LinkStats,
    stopped: bool,
    /// The options it was opened with (a restarted controller is spawned from them).
    opts: IceoryxOptions,
    /// The set the controller runs after the live parameter changes so far (None: no
    /// handshake, no live parameters).
    running: Option<ConfigSet>,
    /// A live parameter change to send with the next sample.
    params_next: Option<ConfigSet>,
    /// The set the controller must acknowledge with the command of this tick.
    ack_expected: Option<(u32, ConfigSet)>,
}

/// Open the link: clean up dead nodes, create the services, start `maglev-ctl` if asked
/// ([`CtlProcess`]), and exchange the configuration with the controller (a mismatch is
/// [`LinkError::ConfigMismatch`], before any tick).
pub fn open(opts: &IceoryxOptions) -> Result<Box<dyn ControllerLink>, LinkError> {
    Ok(Box::new(IceoryxLink::open(opts)?))
}

/// How long the controller gets to act on the stop message before SIGTERM.
const STOP_LINGER: Duration = Duration::from_secs(2);

/// Interval of re-publishing the plant's configuration while the controller has not answered.
const CONFIG_RESEND: Duration = Duration::from_millis(5);

impl IceoryxLink {
    /// See [`open`].
    pub fn open(opts: &IceoryxOptions) -> Result<Self, LinkError> {
        quiet_iceoryx_logs();
        cleanup_dead_nodes();
        // Ctrl-C keeps its default meaning for the runner; stale resources are cleaned up by the
        // next start.
        let RunServices {
            node,
            sensor_name,
            command_name,
            sensor: sensor_service,
            command: command_service,
        } = open_run_services("host-sim", SignalHandlingMode::Disabled, &opts.service)
            .map_err(transport)?;
        let publisher = publisher_on(&sensor_service, &sensor_name).map_err(transport)?;
        let subscriber = subscriber_on(&command_service, &command_name).map_err(transport)?;
        let (ev_sensor, ev_command) = event_names(&opts.service);
        let (notifier, listener) =
            open_doorbell(&node, &ev_sensor, &ev_command).map_err(transport)?;
        let config_ports = ConfigPorts::open(&node, &opts.service, true).map_err(transport)?;

        let mut child = Self::spawn_child(opts)?;
        let connected = |child: &mut Option<CtlProcess>| -> Result<bool, LinkError> {
            if let Some(p) = child.as_mut() {
                p.check_alive().map_err(process)?;
            }
            Ok(sensor_service.dynamic_config().number_of_subscribers() >= 1
                && command_service.dynamic_config().number_of_publishers() >= 1)
        };
        let start = Instant::now();
        match opts.config {
            Some(own) => plant_handshake(&config_ports, &own, opts, &mut child, &connected)?,
            None => {
                while !connected(&mut child)? {
                    if start.elapsed() > opts.connect_timeout {
                        return Err(not_connected(opts));
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        }
        Ok(Self {
            name: LINK.into(),
            service: opts.service.clone(),
            publisher,
            subscriber,
            config_ports,
            _node: node,
            child,
            peer_timeout: opts.peer_timeout,
            wait_nap: opts.wait_nap,
            wakeup: opts.wakeup,
            notifier,
            listener,
            unanswered_since: None,
            stats: LinkStats::default(),
            stopped: false,
            opts: opts.clone(),
            running: opts.config,
            params_next: None,
            ack_expected: None,
        })
    }

    /// Start `maglev-ctl` as [`IceoryxOptions::spawn`] says, wait for its ready line.
    fn spawn_child(opts: &IceoryxOptions) -> Result<Option<CtlProcess>, LinkError> {
        let Some(spec) = &opts.spawn else {
            return Ok(None);
        };
        let mut spec = spec.clone();
        spec.args.service = Some(opts.service.clone());
        spec.args.peer_timeout_ms = opts.peer_timeout.as_millis() as u64;
        spec.args.wakeup = opts.wakeup;
        let mut p = CtlProcess::spawn(&spec).map_err(process)?;
        p.wait_ready(opts.connect_timeout).map_err(process)?;
        Ok(Some(p))
    }

    /// The service name of this run.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn publish(&mut self, payload: SensorPayload) -> Result<usize, LinkError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| transport(iox("loan")(e)))?;
        sample
            .write_payload(payload)
            .send()
            .map_err(|e| transport(iox("send")(e)))
    }

    fn dead(&mut self, why: &str) -> LinkError {
        let mut detail = format!(
            "{why} (service `{}`, timeout {:?})",
            self.service, self.peer_timeout
        );
        if let Some(status) = self.child.as_mut().and_then(|c| c.exited()) {
            detail = format!("maglev-ctl exited with {status}; {detail}");
        }
        LinkError::PeerDead {
            link: self.name.clone(),
            detail,
        }
    }

    /// Publish the pending live parameter change on the configuration service, just before
    /// the sample that carries [`CONTROL_PARAMS`]; its acknowledgement is due with that
    /// sample's command.
    #[cold]
    fn publish_params(&mut self, tick: u32) -> Result<u32, LinkError> {
        let Some(set) = self.params_next.take() else {
            return Ok(CONTROL_TICK);
        };
        // Anything the controller left on its configuration service is no answer to this.
        while self.config_ports.receive().map_err(transport)?.is_some() {}
        self.config_ports.publish(&set).map_err(transport)?;
        self.ack_expected = Some((tick, set));
        Ok(CONTROL_PARAMS)
    }

    /// The controller's acknowledgement of the change sent with tick `tick`'s sample (it
    /// publishes it before that tick's command): the set it runs now must be the one sent,
    /// else the first differing item is named, as in the handshake.
    #[cold]
    fn check_ack(&mut self, tick: u32) -> Result<(), LinkError> {
        let Some((at, want)) = self.ack_expected.take() else {
            return Ok(());
        };
        let got = self.config_ports.receive().map_err(transport)?;
        let Some(got) = got else {
            return Err(LinkError::ParamChange {
                link: LINK.into(),
                tick: u64::from(at),
                detail: format!(
                    "the controller answered tick {tick} without acknowledging the new \
                     configuration (digest 0x{:08X})",
                    want.digest()
                ),
            });
        };
        match handshake::compare(&want, &got) {
            None => Ok(()),
            Some(mismatch) => Err(LinkError::ConfigMismatch {
                link: LINK.into(),
                mismatch,
            }),
        }
    }

    /// The stop message, then the process lifecycle's stop ([`CtlProcess::stop`]).
    fn stop_child(&mut self) -> Result<(), LinkError> {
        if self.stopped {
            return Ok(());
        }
        self.stopped = true;
        let mut stop = SensorPayload {
            sample: SensorSample::zeroed(0),
            control: CONTROL_STOP,
            reserved: 0,
        };
        stop.sample.tick = u32::MAX;
        let _ = self.publish(stop);
        match self.child.take() {
            Some(mut p) => p.stop(STOP_LINGER).map_err(process),
            None => Ok(()),
        }
    }
}

fn process(error: crate::ctl::process::CtlProcessError) -> LinkError {
    LinkError::Process {
        link: LINK.into(),
        error,
    }
}

fn not_connected(opts: &IceoryxOptions) -> LinkError {
    LinkError::PeerDead {
        link: LINK.into(),
        detail: format!(
            "no controller answered on service `{}` within {:?}; start `maglev-ctl --link \
             iceoryx2 --service {} --scenario FILE` or drop --external-controller",
            opts.service, opts.connect_timeout, opts.service
        ),
    }
}

/// The plant side of the handshake: publish `own` (again every few ms) until the controller's
/// set arrives, then compare. A mismatch names the first differing item.
fn plant_handshake(
    ports: &ConfigPorts,
    own: &ConfigSet,
    opts: &IceoryxOptions,
    child: &mut Option<CtlProcess>,
    connected: &dyn Fn(&mut Option<CtlProcess>) -> Result<bool, LinkError>,
) -> Result<(), LinkError> {
    let start = Instant::now();
    let mut next_publish = start;
    loop {
        if let Some(peer) = ports.receive().map_err(transport)? {
            return match handshake::compare(own, &peer) {
                Some(mismatch) => Err(LinkError::ConfigMismatch {
                    link: LINK.into(),
                    mismatch,
                }),
                // The controller creates its ports before it answers.
                None => Ok(()),
            };
        }
        let now = Instant::now();
        if now >= next_publish {
            // Also notices a spawned controller that died.
            connected(child)?;
            ports.publish(own).map_err(transport)?;
            next_publish = now + CONFIG_RESEND;
        }
        if start.elapsed() > opts.connect_timeout {
            return Err(not_connected(opts));
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

impl ControllerLink for IceoryxLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError> {
        let control = if self.params_next.is_some() {
            self.publish_params(sample.tick)?
        } else {
            CONTROL_TICK
        };
        let delivered = self.publish(SensorPayload {
            sample: *sample,
            control,
            reserved: 0,
        })?;
        if delivered == 0 {
            return Err(self.dead("no controller is subscribed any more"));
        }
        if self.wakeup == WakeUp::Event {
            self.notifier
                .notify()
                .map_err(|e| transport(iox("notify")(e)))?;
        }
        self.stats.samples_sent += 1;
        if self.unanswered_since.is_none() {
            self.unanswered_since = Some(Instant::now());
        }
        Ok(())
    }

    fn receive(
        &mut self,
        tick: u32,
        deadline: Instant,
    ) -> Result<Option<CommandSample>, LinkError> {
        let mut polls: u32 = 0;
        let wait_start = Instant::now();
        loop {
            loop {
                match self.subscriber.receive() {
                    Ok(Some(s)) => {
                        let cmd = s.payload().command;
                        self.unanswered_since = None;
                        if cmd.tick == tick {
                            if self.ack_expected.is_some() {
                                self.check_ack(tick)?;
                            }
                            self.stats.commands_received += 1;
                            return Ok(Some(cmd));
                        }
                        self.stats.commands_late += 1;
                    }
                    Ok(None) => break,
                    Err(e) => return Err(transport(iox("receive")(e))),
                }
            }
            let now = Instant::now();
            if let Some(since) = self.unanswered_since
                && now.duration_since(since) > self.peer_timeout
            {
                let silent_ms = now.duration_since(since).as_secs_f64() * 1e3;
                return Err(self.dead(&format!("no command for {silent_ms:.1} ms")));
            }
            if now >= deadline {
                return Ok(None);
            }
            match (self.wakeup, self.wait_nap) {
                (WakeUp::Event, _) if now.duration_since(wait_start) >= EVENT_SPIN => {
                    // Wake on the controller's notification, at the latest at the deadline or
                    // when the peer timeout expires.
                    let mut limit = deadline.saturating_duration_since(now);
                    if let Some(since) = self.unanswered_since {
                        limit = limit.min(
                            (since + self.peer_timeout + Duration::from_micros(100))
                                .saturating_duration_since(now),
                        );
                    }
                    // Capped at 1 ms, so a peer that does not notify (an external controller
                    // started with another --wakeup) is still seen within a millisecond.
                    let limit = limit.clamp(Duration::from_micros(1), Duration::from_millis(1));
                    // A signal (Ctrl-C: the runner's stop flag) interrupts the wait: that is a
                    // wake-up like any other, the runner ends the run after this tick.
                    match self.listener.timed_wait(|_| {}, limit) {
                        Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                        Err(e) => return Err(transport(iox("listener wait")(e))),
                    }
                }
                (WakeUp::Event, _) => backoff(polls.min(255)),
                (WakeUp::BusyPoll, Some(nap)) if polls >= 64 => {
                    std::thread::sleep(nap.min(deadline.saturating_duration_since(now)))
                }
                (WakeUp::BusyPoll, _) => backoff(polls),
            }
            polls = polls.saturating_add(1);
        }
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    /// The new set ([`ConfigSet::with_params`] of the running one) goes to the controller with
    /// this tick's sample ([`CONTROL_PARAMS`]); the controller applies it before stepping that
    /// sample, so the change runs from `tick`, as on inproc.
    fn apply_params(
        &mut self,
        change: &crate::live::params::ParamChange,
        tick: u64,
    ) -> Result<u64, LinkError> {
        let Some(base) = self.params_next.or(self.running) else {
            return Err(LinkError::Unsupported {
                link: self.name.clone(),
                what: "live parameter changes without the configuration handshake",
            });
        };
        let next = base.with_params(&change.params);
        self.params_next = Some(next);
        self.running = Some(next);
        Ok(tick)
    }

    fn shutdown(&mut self) -> Result<(), LinkError> {
        self.stop_child()
    }

    /// SIGKILL to the spawned `maglev-ctl` (reaped): a crash, no stop message.
    fn kill_controller(&mut self) -> Result<(), LinkError> {
        super::kill_spawned(self.child.as_mut(), &self.name)
    }

    /// A new `maglev-ctl` (dead nodes of the killed one cleaned up first), then the
    /// handshake again; the next sample goes to it.
    fn restart_controller(&mut self) -> Result<(), LinkError> {
        if let Some(mut old) = self.child.take() {
            let _ = old.kill();
        }
        cleanup_dead_nodes();
        self._node.try_cleanup_dead_nodes();
        let mut child = Self::spawn_child(&self.opts)?;
        let alive = |c: &mut Option<CtlProcess>| -> Result<bool, LinkError> {
            if let Some(p) = c.as_mut() {
                p.check_alive().map_err(process)?;
            }
            Ok(true)
        };
        if let Some(own) = self.opts.config {
            plant_handshake(&self.config_ports, &own, &self.opts, &mut child, &alive)?;
        }
        // Whatever the dead one left in the buffer answers no tick of the new one.
        while let Ok(Some(_)) = self.subscriber.receive() {}
        self.child = child;
        self.unanswered_since = None;
        // A fresh controller starts from the scenario; the live changes so far go to it with
        // the next sample, so it runs what the killed one ran (as inproc's restart does).
        self.ack_expected = None;
        if self.running != self.opts.config {
            self.params_next = self.running;
        }
        Ok(())
    }
}

impl Drop for IceoryxLink {
    fn drop(&mut self) {
        let _ = self.stop_child();
    }
}
