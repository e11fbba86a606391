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

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};

use super::{ControllerLink, LinkError, LinkStats};

const LINK: &str = "iceoryx2";

// The type names below carry the sample layout version; bumping SAMPLE_VERSION without renaming
// them fails to compile here, so two binaries of different layouts get `IncompatibleTypes`
// instead of reading garbage.
const _: () = assert!(
    SAMPLE_VERSION == 1,
    "rename the iceoryx2 payload type names"
);

/// [`SensorPayload::control`]: an ordinary sample of a tick.
pub const CONTROL_TICK: u32 = 0;
/// [`SensorPayload::control`]: the run is over; the controller exits cleanly.
pub const CONTROL_STOP: u32 = 1;

/// What the runner publishes each tick: the plant's [`SensorSample`] plus a control word.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorPayload {
    /// The sample of this tick.
    pub sample: SensorSample,
    /// [`CONTROL_TICK`] or [`CONTROL_STOP`].
    pub control: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

/// What the controller publishes each tick: its [`CommandSample`].
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandPayload {
    /// The command answering `command.tick`.
    pub command: CommandSample,
}

// SAFETY: both are #[repr(C)], Copy, fixed size, and contain only u32/f32 fields and arrays of
// them (no pointers, no references, no padding-dependent invariants), so they are valid when
// read from shared memory by another process with the same layout; the versioned type name
// guarantees the layout is the same.
unsafe impl ZeroCopySend for SensorPayload {
    unsafe fn type_name() -> &'static str {
        "maglev-hil::SensorPayload/v1"
    }
}
// SAFETY: see `SensorPayload`.
unsafe impl ZeroCopySend for CommandPayload {
    unsafe fn type_name() -> &'static str {
        "maglev-hil::CommandPayload/v1"
    }
}

/// Subscriber buffer depth of both services (a late command is kept until the runner drains it).
pub const BUFFER_DEPTH: usize = 4;

/// Default liveness timeout: a silent peer past this is dead (issue 5: within 100 ms).
pub const DEFAULT_PEER_TIMEOUT: Duration = Duration::from_millis(100);

/// How a waiting side learns that the peer has published.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WakeUp {
    /// Poll the subscriber: spin, then `sched_yield` (fastest on an idle machine with a CPU
    /// per process: ~1.3 µs round trips in the recipe).
    BusyPoll,
    /// Spin briefly, then block on an iceoryx2 event listener that the peer notifies after
    /// each publish (robust on a loaded machine: a sleeping waiter is woken at once, while a
    /// spinning one competes with every other runnable task for its time slice).
    Event,
}

impl WakeUp {
    /// The name used on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            WakeUp::BusyPoll => "poll",
            WakeUp::Event => "event",
        }
    }
}

impl std::str::FromStr for WakeUp {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "poll" => Ok(WakeUp::BusyPoll),
            "event" => Ok(WakeUp::Event),
            _ => Err(format!("wake-up `{s}`: expected `poll` or `event`")),
        }
    }
}

/// Spin this long before blocking on the event listener ([`WakeUp::Event`]).
pub const EVENT_SPIN: Duration = Duration::from_micros(20);

/// The event services of a run: `…/sensor-ready` (runner notifies) and `…/command-ready`
/// (controller notifies).
pub fn event_names(service: &str) -> (String, String) {
    (
        format!("maglev-hil/{service}/sensor-ready"),
        format!("maglev-hil/{service}/command-ready"),
    )
}

/// An event notifier (to the peer) and listener (from the peer).
pub type Doorbell = (
    iceoryx2::port::notifier::Notifier<ipc::Service>,
    iceoryx2::port::listener::Listener<ipc::Service>,
);

/// Open the notifier on `notify_name` and the listener on `listen_name`.
pub fn open_doorbell(
    node: &Node<ipc::Service>,
    notify_name: &str,
    listen_name: &str,
) -> Result<Doorbell, String> {
    let open = |name: &str| {
        let sn: ServiceName = name
            .try_into()
            .map_err(|e| format!("service name `{name}`: {e:?}"))?;
        node.service_builder(&sn)
            .event()
            .max_notifiers(2)
            .max_listeners(2)
            .open_or_create()
            .map_err(|e| format!("event service `{name}`: {e:?}"))
    };
    let n = open(notify_name)?
        .notifier_builder()
        .create()
        .map_err(|e| format!("notifier on `{notify_name}`: {e:?}"))?;
    let l = open(listen_name)?
        .listener_builder()
        .create()
        .map_err(|e| format!("listener on `{listen_name}`: {e:?}"))?;
    Ok((n, l))
}

/// Open (or create) one publish–subscribe service of a run with the settings both ends must
/// agree on: one publisher, at most two subscribers, no history, a `BUFFER_DEPTH` buffer that
/// overwrites the oldest sample. The runner and `maglev-ctl` both call this.
pub(crate) fn open_pubsub<T: core::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    String,
> {
    let service: ServiceName = name
        .try_into()
        .map_err(|e| format!("service name `{name}`: {e:?}"))?;
    node.service_builder(&service)
        .publish_subscribe::<T>()
        .max_publishers(1)
        .max_subscribers(2)
        .history_size(0)
        .subscriber_max_buffer_size(BUFFER_DEPTH)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| format!("service `{name}`: {e:?}"))
}

/// The iceoryx2 service names of a run, `maglev-hil/<service>/{sensor,command}`.
pub fn service_names(service: &str) -> (String, String) {
    (
        format!("maglev-hil/{service}/sensor"),
        format!("maglev-hil/{service}/command"),
    )
}

/// A service name unique to this process and moment, so parallel runs never collide.
pub fn unique_service_name() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!(
        "run-{}-{}-{nanos:09}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// Keep iceoryx2's log to errors (it warns about the missing optional config file on every
/// start) unless `IOX2_LOG_LEVEL` asks for more.
pub fn quiet_iceoryx_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Remove the shared-memory resources of iceoryx2 nodes whose process died (kill -9, crash).
/// Returns how many dead nodes were cleaned.
pub fn cleanup_dead_nodes() -> usize {
    let mut cleaned = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    });
    cleaned
}

fn transport(detail: impl Into<String>) -> LinkError {
    LinkError::Transport {
        link: LINK.into(),
        detail: detail.into(),
    }
}

/// How to start the controller process.
#[derive(Clone, Debug)]
pub struct SpawnSpec {
    /// Path of the `maglev-ctl` binary.
    pub exe: PathBuf,
    /// The scenario file the runner loaded.
    pub scenario_path: PathBuf,
    /// The same `--set` overrides, so both sides build the same controller.
    pub sets: Vec<String>,
    /// Further `maglev-ctl` arguments (wake-up tuning, `--rt-priority`).
    pub extra_args: Vec<String>,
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
    pub spawn: Option<SpawnSpec>,
    /// While waiting for a command, nap this long between polls after a short spin instead of
    /// `sched_yield` (realtime runs: a SCHED_FIFO runner that yields never lets a normal
    /// controller on its CPU run — priority inversion).
    pub wait_nap: Option<Duration>,
    /// Wake-up strategy of both sides.
    pub wakeup: WakeUp,
}

impl IceoryxOptions {
    /// Defaults: a unique service name, 100 ms peer timeout, 10 s to connect, no spawn.
    pub fn new(service: Option<String>) -> Self {
        Self {
            service: service.unwrap_or_else(unique_service_name),
            peer_timeout: DEFAULT_PEER_TIMEOUT,
            connect_timeout: Duration::from_secs(10),
            spawn: None,
            wait_nap: None,
            wakeup: WakeUp::BusyPoll,
        }
    }
}

/// The path of `maglev-ctl` next to the current executable (or one directory up, for test and
/// bench binaries that live in `target/<profile>/deps/`).
pub fn find_controller_exe() -> Result<PathBuf, LinkError> {
    let exe = std::env::current_exe()
        .map_err(|e| transport(format!("cannot locate the current executable: {e}")))?;
    let mut dir = exe.parent().map(|p| p.to_path_buf());
    for _ in 0..2 {
        if let Some(d) = dir {
            let candidate = d.join("maglev-ctl");
            if candidate.is_file() {
                return Ok(candidate);
            }
            dir = d.parent().map(|p| p.to_path_buf());
        }
    }
    Err(transport(format!(
        "cannot find `maglev-ctl` next to {}; build it (`cargo build -p maglev-host-sim --bins`) \
         or start one yourself and pass --external-controller",
        exe.display()
    )))
}

/// The runner side: publishes samples, subscribes to commands.
pub struct IceoryxLink {
    name: String,
    service: String,
    // Field order = drop order: ports before their node.
    publisher: Publisher<ipc::Service, SensorPayload, ()>,
    subscriber: Subscriber<ipc::Service, CommandPayload, ()>,
    _node: Node<ipc::Service>,
    child: Option<Child>,
    peer_timeout: Duration,
    wait_nap: Option<Duration>,
    wakeup: WakeUp,
    notifier: iceoryx2::port::notifier::Notifier<ipc::Service>,
    listener: iceoryx2::port::listener::Listener<ipc::Service>,
    /// When the oldest sample still without any reply was sent.
    unanswered_since: Option<Instant>,
    stats: LinkStats,
    stopped: bool,
}

/// Open the link: clean up dead nodes, create the services, start `maglev-ctl` if asked, and
/// wait until the controller is connected.
pub fn open(opts: &IceoryxOptions) -> Result<Box<dyn ControllerLink>, LinkError> {
    Ok(Box::new(IceoryxLink::open(opts)?))
}

impl IceoryxLink {
    /// See [`open`].
    pub fn open(opts: &IceoryxOptions) -> Result<Self, LinkError> {
        quiet_iceoryx_logs();
        cleanup_dead_nodes();
        let node_name: NodeName = "host-sim"
            .try_into()
            .map_err(|e| transport(format!("node name: {e:?}")))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            // Ctrl-C keeps its default meaning for the runner; stale resources are cleaned up by
            // the next start.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| {
                transport(format!(
                    "cannot create the iceoryx2 node ({e:?}); check /dev/shm is writable"
                ))
            })?;
        node.try_cleanup_dead_nodes();
        let (sensor_name, command_name) = service_names(&opts.service);
        let sensor_service =
            open_pubsub::<SensorPayload>(&node, &sensor_name).map_err(transport)?;
        let command_service =
            open_pubsub::<CommandPayload>(&node, &command_name).map_err(transport)?;
        let publisher = sensor_service
            .publisher_builder()
            .create()
            .map_err(|e| transport(format!("publisher on `{sensor_name}`: {e:?}")))?;
        let subscriber = command_service
            .subscriber_builder()
            .create()
            .map_err(|e| transport(format!("subscriber on `{command_name}`: {e:?}")))?;

        let (ev_sensor, ev_command) = event_names(&opts.service);
        let (notifier, listener) =
            open_doorbell(&node, &ev_sensor, &ev_command).map_err(transport)?;

        let mut child =
            match &opts.spawn {
                Some(spec) => {
                    let mut cmd = Command::new(&spec.exe);
                    cmd.arg("--link")
                        .arg("iceoryx2")
                        .arg("--service")
                        .arg(&opts.service)
                        .arg("--scenario")
                        .arg(&spec.scenario_path)
                        .arg("--peer-timeout-ms")
                        .arg(opts.peer_timeout.as_millis().to_string())
                        .arg("--exit-with-parent");
                    for s in &spec.sets {
                        cmd.arg("--set").arg(s);
                    }
                    cmd.arg("--wakeup").arg(opts.wakeup.as_str());
                    cmd.args(&spec.extra_args);
                    cmd.stdin(Stdio::null())
                        .stdout(Stdio::null())
                        .stderr(Stdio::inherit());
                    Some(cmd.spawn().map_err(|e| {
                        transport(format!("cannot start {}: {e}", spec.exe.display()))
                    })?)
                }
                None => None,
            };

        // Wait for the controller's subscriber and publisher to appear.
        let start = Instant::now();
        loop {
            let subs = sensor_service.dynamic_config().number_of_subscribers();
            let pubs = command_service.dynamic_config().number_of_publishers();
            if subs >= 1 && pubs >= 1 {
                break;
            }
            if let Some(c) = child.as_mut()
                && let Ok(Some(status)) = c.try_wait()
            {
                return Err(LinkError::PeerDead {
                    link: LINK.into(),
                    detail: format!("maglev-ctl exited at start with {status}"),
                });
            }
            if start.elapsed() > opts.connect_timeout {
                if let Some(mut c) = child.take() {
                    let _ = c.kill();
                    let _ = c.wait();
                }
                return Err(LinkError::PeerDead {
                    link: LINK.into(),
                    detail: format!(
                        "no controller connected to service `{}` within {:?}; start \
                         `maglev-ctl --link iceoryx2 --service {} --scenario FILE` or drop \
                         --external-controller",
                        opts.service, opts.connect_timeout, opts.service
                    ),
                });
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(Self {
            name: LINK.into(),
            service: opts.service.clone(),
            publisher,
            subscriber,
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
        })
    }

    /// The service name of this run.
    pub fn service(&self) -> &str {
        &self.service
    }

    fn publish(&mut self, payload: SensorPayload) -> Result<usize, LinkError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| transport(format!("loan failed: {e:?}")))?;
        sample
            .write_payload(payload)
            .send()
            .map_err(|e| transport(format!("send failed: {e:?}")))
    }

    fn dead(&mut self, why: &str) -> LinkError {
        let mut detail = format!(
            "{why} (service `{}`, timeout {:?})",
            self.service, self.peer_timeout
        );
        if let Some(c) = self.child.as_mut()
            && let Ok(Some(status)) = c.try_wait()
        {
            detail = format!("maglev-ctl exited with {status}; {detail}");
        }
        LinkError::PeerDead {
            link: self.name.clone(),
            detail,
        }
    }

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
        if let Some(mut c) = self.child.take() {
            let start = Instant::now();
            loop {
                match c.try_wait() {
                    Ok(Some(status)) if status.success() => return Ok(()),
                    Ok(Some(status)) => {
                        return Err(transport(format!("maglev-ctl ended with {status}")));
                    }
                    Ok(None) if start.elapsed() < Duration::from_secs(2) => {
                        std::thread::sleep(Duration::from_millis(2))
                    }
                    _ => {
                        let _ = c.kill();
                        let _ = c.wait();
                        return Err(transport(
                            "maglev-ctl did not stop within 2 s of the stop message; killed it",
                        ));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Polls spent spinning (`pause`) before a waiting side starts to `sched_yield`.
pub const SPIN_POLLS: u32 = 4096;

/// Poll-loop back-off shared by both sides: spin for the first polls, then yield the CPU.
#[inline]
pub fn backoff(polls: u32) {
    if polls < SPIN_POLLS {
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

impl ControllerLink for IceoryxLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError> {
        let delivered = self.publish(SensorPayload {
            sample: *sample,
            control: CONTROL_TICK,
            reserved: 0,
        })?;
        if delivered == 0 {
            return Err(self.dead("no controller is subscribed any more"));
        }
        if self.wakeup == WakeUp::Event {
            self.notifier
                .notify()
                .map_err(|e| transport(format!("notify failed: {e:?}")))?;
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
                            self.stats.commands_received += 1;
                            return Ok(Some(cmd));
                        }
                        self.stats.commands_late += 1;
                    }
                    Ok(None) => break,
                    Err(e) => return Err(transport(format!("receive failed: {e:?}"))),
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
                    self.listener
                        .timed_wait(|_| {}, limit)
                        .map_err(|e| transport(format!("listener wait failed: {e:?}")))?;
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

    fn shutdown(&mut self) -> Result<(), LinkError> {
        self.stop_child()
    }
}

impl Drop for IceoryxLink {
    fn drop(&mut self) {
        let _ = self.stop_child();
    }
}
