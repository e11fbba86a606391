//! What both ends of the iceoryx2 link share: the payload types, the service names and settings,
//! the event doorbells, the wake-up strategy and the poll back-off. The runner
//! ([`super::IceoryxLink`]) and `maglev-ctl` ([`crate::ctl::iceoryx`]) open every service
//! through these functions, so they agree on the settings by construction.

use std::time::Duration;

use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use maglev_shared::can::handshake::ConfigSet;
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};

// The type names below carry the sample layout version; bumping SAMPLE_VERSION without renaming
// them fails to compile here, so two binaries of different layouts get `IncompatibleTypes`
// instead of reading garbage.
const _: () = assert!(
    SAMPLE_VERSION == 2,
    "rename the iceoryx2 payload type names"
);

/// [`SensorPayload::control`]: an ordinary sample of a tick.
pub const CONTROL_TICK: u32 = 0;
/// [`SensorPayload::control`]: the run is over; the controller exits cleanly.
pub const CONTROL_STOP: u32 = 1;
/// [`SensorPayload::control`]: a live parameter change. Just before this sample the plant side
/// published the new [`ConfigSet`] on its configuration service (the handshake's); the
/// controller applies it (`Controller::apply_params`) before stepping this sample and answers
/// on its own configuration service with the set it now runs, before this tick's command.
pub const CONTROL_PARAMS: u32 = 2;

/// What the runner publishes each tick: the plant's [`SensorSample`] plus a control word.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorPayload {
    /// The sample of this tick.
    pub sample: SensorSample,
    /// [`CONTROL_TICK`], [`CONTROL_STOP`] or [`CONTROL_PARAMS`].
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

/// What each end publishes once before the first tick: everything the two must agree on
/// (`maglev_shared::can::handshake`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConfigPayload {
    /// The sender's configuration set.
    pub set: ConfigSet,
}

// SAFETY: all three are #[repr(C)], Copy, fixed size, and contain only u32/f32 fields and arrays
// of them (no pointers, no references, no padding-dependent invariants), so they are valid when
// read from shared memory by another process with the same layout; the versioned type name
// guarantees the layout is the same.
unsafe impl ZeroCopySend for SensorPayload {
    unsafe fn type_name() -> &'static str {
        "maglev-hil::SensorPayload/v2"
    }
}
// SAFETY: see `SensorPayload`.
unsafe impl ZeroCopySend for CommandPayload {
    unsafe fn type_name() -> &'static str {
        "maglev-hil::CommandPayload/v2"
    }
}
// SAFETY: see `SensorPayload`; the handshake version is part of the payload and compared first.
unsafe impl ZeroCopySend for ConfigPayload {
    unsafe fn type_name() -> &'static str {
        "maglev-hil::ConfigPayload/v1"
    }
}

/// An iceoryx2 call that failed: what was attempted, and iceoryx2's error.
#[derive(Debug, thiserror::Error)]
#[error("{what}: {error}")]
pub struct IoxError {
    /// What was attempted (names the service or port).
    pub what: String,
    /// iceoryx2's error.
    pub error: Box<dyn std::error::Error + Send + Sync>,
}

/// Map an iceoryx2 error to an [`IoxError`] saying `what` failed.
pub fn iox<E: std::error::Error + Send + Sync + 'static>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> IoxError {
    let what = what.into();
    move |e| IoxError {
        what,
        error: Box::new(e),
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

/// A wake-up name that is neither `poll` nor `event`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("wake-up `{0}`: expected `poll` or `event`")]
pub struct UnknownWakeUp(pub String);

impl std::str::FromStr for WakeUp {
    type Err = UnknownWakeUp;
    fn from_str(s: &str) -> Result<Self, UnknownWakeUp> {
        match s {
            "poll" => Ok(WakeUp::BusyPoll),
            "event" => Ok(WakeUp::Event),
            _ => Err(UnknownWakeUp(s.to_string())),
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

fn service_name(name: &str) -> Result<ServiceName, IoxError> {
    name.try_into()
        .map_err(iox(format!("service name `{name}`")))
}

/// Open the notifier on `notify_name` and the listener on `listen_name`.
pub fn open_doorbell(
    node: &Node<ipc::Service>,
    notify_name: &str,
    listen_name: &str,
) -> Result<Doorbell, IoxError> {
    let open = |name: &str| {
        let service = service_name(name)?;
        retry_transient(
            || {
                node.service_builder(&service)
                    .event()
                    .max_notifiers(2)
                    .max_listeners(2)
                    .open_or_create()
            },
            event_is_transient,
        )
        .map_err(iox(format!("event service `{name}`")))
    };
    let n = open(notify_name)?
        .notifier_builder()
        .create()
        .map_err(iox(format!("notifier on `{notify_name}`")))?;
    let l = open(listen_name)?
        .listener_builder()
        .create()
        .map_err(iox(format!("listener on `{listen_name}`")))?;
    Ok((n, l))
}

/// A publish–subscribe service of a run.
pub type PubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>;

/// What each end of a run opens first: its node and the run's two sample services.
pub struct RunServices {
    /// The node (`host-sim` or `maglev-ctl`).
    pub node: Node<ipc::Service>,
    /// Name of the sensor service.
    pub sensor_name: String,
    /// Name of the command service.
    pub command_name: String,
    /// The sensor service (the runner publishes, the controller subscribes).
    pub sensor: PubSub<SensorPayload>,
    /// The command service (the controller publishes, the runner subscribes).
    pub command: PubSub<CommandPayload>,
}

/// The publisher of `service` (named `name` in errors).
pub fn publisher_on<T: core::fmt::Debug + ZeroCopySend>(
    service: &PubSub<T>,
    name: &str,
) -> Result<iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>, IoxError> {
    service
        .publisher_builder()
        .create()
        .map_err(iox(format!("publisher on `{name}`")))
}

/// A subscriber of `service` (named `name` in errors).
pub fn subscriber_on<T: core::fmt::Debug + ZeroCopySend>(
    service: &PubSub<T>,
    name: &str,
) -> Result<iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>, IoxError> {
    service
        .subscriber_builder()
        .create()
        .map_err(iox(format!("subscriber on `{name}`")))
}

/// Create the node `node_name` (`signals`: whether iceoryx2 handles SIGINT/SIGTERM in this
/// process), clean up dead nodes, and open (or create) the sensor and command services of
/// `service`, as both ends do.
pub fn open_run_services(
    node_name: &str,
    signals: SignalHandlingMode,
    service: &str,
) -> Result<RunServices, IoxError> {
    let name: NodeName = node_name.try_into().map_err(iox("node name"))?;
    let node = NodeBuilder::new()
        .name(&name)
        .signal_handling_mode(signals)
        .create::<ipc::Service>()
        .map_err(iox("creating the iceoryx2 node (is /dev/shm writable?)"))?;
    node.try_cleanup_dead_nodes();
    let (sensor_name, command_name) = service_names(service);
    let sensor = open_pubsub::<SensorPayload>(&node, &sensor_name)?;
    let command = open_pubsub::<CommandPayload>(&node, &command_name)?;
    Ok(RunServices {
        node,
        sensor_name,
        command_name,
        sensor,
        command,
    })
}

/// Open (or create) one publish–subscribe service of a run with the settings both ends must
/// agree on: one publisher, at most two subscribers, no history, a `BUFFER_DEPTH` buffer that
/// overwrites the oldest sample. The runner and `maglev-ctl` both call this.
pub fn open_pubsub<T: core::fmt::Debug + ZeroCopySend>(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<PubSub<T>, IoxError> {
    let service = service_name(name)?;
    retry_transient(
        || {
            node.service_builder(&service)
                .publish_subscribe::<T>()
                .max_publishers(1)
                .max_subscribers(2)
                .history_size(0)
                .subscriber_max_buffer_size(BUFFER_DEPTH)
                .enable_safe_overflow(true)
                .open_or_create()
        },
        pubsub_is_transient,
    )
    .map_err(iox(format!("service `{name}`")))
}

/// How long a service that the peer is creating (or tearing down) at this very moment is
/// retried before its error counts. Both ends call `open_or_create` at about the same time;
/// on a loaded machine the creator can be descheduled mid-creation and the opener sees
/// `HangsInCreation` (seen in CI at load 8).
pub const SERVICE_RACE_TIMEOUT: Duration = Duration::from_secs(2);

/// Call `attempt` until it succeeds, fails for good, or a transient failure outlasts
/// [`SERVICE_RACE_TIMEOUT`] (then that error).
fn retry_transient<T, E>(
    mut attempt: impl FnMut() -> Result<T, E>,
    transient: impl Fn(&E) -> bool,
) -> Result<T, E> {
    let start = std::time::Instant::now();
    loop {
        match attempt() {
            Err(e) if transient(&e) && start.elapsed() < SERVICE_RACE_TIMEOUT => {
                std::thread::sleep(Duration::from_millis(5));
            }
            other => return other,
        }
    }
}

/// A publish–subscribe open-or-create failure caused by the peer creating or removing the same
/// service right now.
fn pubsub_is_transient(e: &PublishSubscribeOpenOrCreateError) -> bool {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    matches!(
        e,
        PublishSubscribeOpenOrCreateError::SystemInFlux
            | PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                O::HangsInCreation | O::IsMarkedForDestruction | O::DoesNotExist
            )
            | PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(
                C::AlreadyExists | C::IsBeingCreatedByAnotherInstance
            )
    )
}

/// An event open-or-create failure caused by the peer creating or removing the same service.
fn event_is_transient(e: &EventOpenOrCreateError) -> bool {
    use EventCreateError as C;
    use EventOpenError as O;
    matches!(
        e,
        EventOpenOrCreateError::SystemInFlux
            | EventOpenOrCreateError::EventOpenError(
                O::HangsInCreation | O::IsMarkedForDestruction | O::DoesNotExist
            )
            | EventOpenOrCreateError::EventCreateError(
                C::AlreadyExists | C::IsBeingCreatedByAnotherInstance
            )
    )
}

/// The iceoryx2 service names of a run, `maglev-hil/<service>/{sensor,command}`.
pub fn service_names(service: &str) -> (String, String) {
    (
        format!("maglev-hil/{service}/sensor"),
        format!("maglev-hil/{service}/command"),
    )
}

/// The handshake services of a run, `maglev-hil/<service>/config-{plant,controller}`.
pub fn config_service_names(service: &str) -> (String, String) {
    (
        format!("maglev-hil/{service}/config-plant"),
        format!("maglev-hil/{service}/config-controller"),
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

/// One end's handshake ports: publishes its [`ConfigSet`], receives the peer's.
pub struct ConfigPorts {
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, ConfigPayload, ()>,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, ConfigPayload, ()>,
    publishing_on: String,
}

impl ConfigPorts {
    /// The plant side's (`plant = true`) or the controller's ports of run `service`.
    pub fn open(node: &Node<ipc::Service>, service: &str, plant: bool) -> Result<Self, IoxError> {
        let (plant_name, ctl_name) = config_service_names(service);
        let (out, inp) = if plant {
            (plant_name, ctl_name)
        } else {
            (ctl_name, plant_name)
        };
        let publisher = open_pubsub::<ConfigPayload>(node, &out)?
            .publisher_builder()
            .create()
            .map_err(iox(format!("publisher on `{out}`")))?;
        let subscriber = open_pubsub::<ConfigPayload>(node, &inp)?
            .subscriber_builder()
            .create()
            .map_err(iox(format!("subscriber on `{inp}`")))?;
        Ok(Self {
            publisher,
            subscriber,
            publishing_on: out,
        })
    }

    /// Publish this end's set; how many subscribers got it.
    pub fn publish(&self, set: &ConfigSet) -> Result<usize, IoxError> {
        let what = || format!("publishing on `{}`", self.publishing_on);
        self.publisher
            .loan_uninit()
            .map_err(iox(what()))?
            .write_payload(ConfigPayload { set: *set })
            .send()
            .map_err(iox(what()))
    }

    /// The newest set the peer published, if any arrived.
    pub fn receive(&self) -> Result<Option<ConfigSet>, IoxError> {
        let mut newest = None;
        while let Some(s) = self
            .subscriber
            .receive()
            .map_err(iox("receiving the peer's configuration"))?
        {
            newest = Some(s.payload().set);
        }
        Ok(newest)
    }

    /// Whether the peer's subscriber is still connected to this end's publisher.
    pub fn peer_connected(&self, node: &Node<ipc::Service>) -> bool {
        open_pubsub::<ConfigPayload>(node, &self.publishing_on)
            .map(|s| s.dynamic_config().number_of_subscribers() > 0)
            .unwrap_or(false)
    }
}
