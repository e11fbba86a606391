//! What a run is asked to do besides the scenario: pacing mode, link, realtime knobs.

use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::link::iceoryx::{self, WakeUp};

/// A `--mode` or `--link` value that names no mode or link (the value as given).
#[derive(Debug, thiserror::Error)]
pub enum OptionError {
    /// Not `lockstep` or `realtime`.
    #[error("--mode `{0}`: expected `lockstep` or `realtime`")]
    Mode(String),
    /// Not a link of [`LinkSpec`].
    #[error("--link `{0}`: expected `inproc`, `iceoryx2`, `can:<iface>` or `can-loopback`")]
    Link(String),
}

/// How the tick loop is paced.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Plant step n waits for the command of tick n; deterministic, as fast as possible.
    Lockstep,
    /// Paced to the wall clock at the control period by absolute deadlines.
    Realtime,
}

impl FromStr for Mode {
    type Err = OptionError;
    fn from_str(s: &str) -> Result<Self, OptionError> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            _ => Err(OptionError::Mode(s.to_string())),
        }
    }
}

impl Mode {
    /// The name used on the command line and in summaries.
    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// Which link carries the samples.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkSpec {
    /// The controller called in-process.
    Inproc,
    /// iceoryx2 shared memory to a `maglev-ctl` process.
    Iceoryx2,
    /// The CAN codec and the controller's embedded-can path in-process, no kernel.
    CanLoopback,
    /// SocketCAN on the named interface to a `maglev-ctl --link can:<iface>` process.
    Can(String),
}

impl FromStr for LinkSpec {
    type Err = OptionError;
    fn from_str(s: &str) -> Result<Self, OptionError> {
        match s {
            "inproc" => Ok(LinkSpec::Inproc),
            "iceoryx2" => Ok(LinkSpec::Iceoryx2),
            "can-loopback" => Ok(LinkSpec::CanLoopback),
            _ => match s.strip_prefix("can:") {
                Some(iface) if !iface.is_empty() => Ok(LinkSpec::Can(iface.to_string())),
                _ => Err(OptionError::Link(s.to_string())),
            },
        }
    }
}

impl std::fmt::Display for LinkSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkSpec::Inproc => f.write_str("inproc"),
            LinkSpec::Iceoryx2 => f.write_str("iceoryx2"),
            LinkSpec::CanLoopback => f.write_str("can-loopback"),
            LinkSpec::Can(i) => write!(f, "can:{i}"),
        }
    }
}

/// Pacing knobs of [`Mode::Realtime`] (see the pacing recipe for their measured effect).
#[derive(Clone, Debug)]
pub struct RealtimeOptions {
    /// Run the tick thread under SCHED_FIFO at this priority (1–99); None = normal scheduling.
    pub fifo_priority: Option<i32>,
    /// Sleep until this long before each deadline, then spin (0 = sleep all the way).
    pub spin_before: Duration,
    /// A command not in within this time after its tick started is late (replaced by the last).
    pub command_budget: Duration,
}

impl Default for RealtimeOptions {
    /// No SCHED_FIFO, sleep-then-spin 200 µs ahead, 500 µs command budget.
    fn default() -> Self {
        Self {
            fifo_priority: None,
            spin_before: Duration::from_micros(200),
            command_budget: Duration::from_micros(500),
        }
    }
}

/// Everything a run needs besides the scenario.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The link.
    pub link: LinkSpec,
    /// Lockstep or realtime.
    pub mode: Mode,
    /// The scenario file and `--set` overrides, passed to a spawned controller process so it
    /// builds the same controller (required for `iceoryx2` and `can:` unless external).
    pub scenario_path: Option<PathBuf>,
    /// The `--set` overrides applied to the scenario.
    pub sets: Vec<String>,
    /// iceoryx2 service name (None: unique per run).
    pub service: Option<String>,
    /// Do not spawn `maglev-ctl`: one is already running.
    pub external_controller: bool,
    /// Path of `maglev-ctl` (None: next to the current executable).
    pub controller_exe: Option<PathBuf>,
    /// candump -L log of every CAN frame (CAN links only).
    pub can_log: Option<PathBuf>,
    /// Show a progress bar on stderr (only drawn when stderr is a terminal).
    pub progress: bool,
    /// Realtime pacing knobs.
    pub realtime: RealtimeOptions,
    /// A peer silent for longer than this is dead.
    pub peer_timeout: Duration,
    /// iceoryx2 wake-up strategy of both sides (see [`crate::link::iceoryx`]); None = by mode:
    /// busy-poll in lockstep (fastest hand-off while both sides are busy), event in realtime
    /// (both sides sleep between ticks and are woken promptly even on a loaded machine).
    pub wakeup: Option<WakeUp>,
    /// Pin the tick loop to CPU `.0` and a spawned controller process to CPU `.1` (one process
    /// per CPU, the recipe's fastest placement for busy-polling); None = let the scheduler place.
    pub pin_cpus: Option<(usize, usize)>,
    /// Set (e.g. by a SIGINT handler) to end the run after the current tick.
    pub stop: Option<Arc<AtomicBool>>,
    /// Live parameter changes to apply at tick boundaries (`--live-params`).
    pub live_params: Option<Arc<crate::live::params::ParamInbox>>,
}

impl RunOptions {
    /// Lockstep through `link`, no progress bar, defaults elsewhere.
    pub fn new(link: LinkSpec) -> Self {
        Self {
            link,
            mode: Mode::Lockstep,
            scenario_path: None,
            sets: Vec::new(),
            service: None,
            external_controller: false,
            controller_exe: None,
            can_log: None,
            progress: false,
            realtime: RealtimeOptions::default(),
            peer_timeout: iceoryx::DEFAULT_PEER_TIMEOUT,
            wakeup: None,
            pin_cpus: None,
            stop: None,
            live_params: None,
        }
    }
}
