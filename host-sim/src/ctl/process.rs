//! One lifecycle of the `maglev-ctl` process for every link that starts one (iceoryx2, SocketCAN):
//!
//! 1. **argv**: [`CtlArgs`] is both what `maglev-ctl`'s clap parses and what the spawner writes
//!    ([`CtlArgs::to_argv`]), so the two cannot drift (a unit test parses what it writes);
//! 2. **hand-over**: the effective scenario (file + every `--set`, as the runner loaded it) is
//!    written to a temporary file the process reads ([`CtlProcess::spawn`]); it is removed when
//!    the process is reaped;
//! 3. **spawn**: `--exit-with-parent`, stdin closed, stderr forwarded line by line;
//! 4. **ready**: `maglev-ctl` prints [`READY_LINE`] once its transport is open
//!    ([`CtlProcess::wait_ready`]); the link's configuration handshake
//!    (`maglev_shared::can::handshake`) then proves it serves the same configuration;
//! 5. **stop + reap** ([`CtlProcess::stop`]): the link's own stop request gets a moment to work,
//!    then SIGTERM, [`STOP_GRACE`], SIGKILL; the exit status is checked and the child reaped.

use std::collections::VecDeque;
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use maglev_scenario::ValidScenario;

use crate::link::iceoryx::service::WakeUp;

/// What `maglev-ctl` prints on stderr (as part of one line) once its transport is open.
pub const READY_LINE: &str = "ready, waiting for the plant";

/// After SIGTERM, how long the process has to exit before it is killed.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// The longest `--connect-timeout-s` accepted [s] (one day).
pub const MAX_CONNECT_TIMEOUT_S: f64 = 86_400.0;

/// The transport `maglev-ctl` serves.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CtlLink {
    /// iceoryx2 shared memory (`--service` names the run).
    Iceoryx2,
    /// SocketCAN on an interface.
    Can(String),
}

/// A command-line value of `maglev-ctl` that does not parse.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CtlArgError {
    /// `--link` is neither `iceoryx2` nor `can:<iface>`.
    #[error("`{0}`: expected `iceoryx2` or `can:<iface>`")]
    Link(String),
    /// `--connect-timeout` is not a number.
    #[error("`{given}`: {source}")]
    NotANumber {
        /// What was given.
        given: String,
        /// Why it is not a number.
        source: std::num::ParseFloatError,
    },
    /// `--connect-timeout` is outside (0, [`MAX_CONNECT_TIMEOUT_S`]].
    #[error("`{0}`: expected a number of seconds in (0, {MAX_CONNECT_TIMEOUT_S}]")]
    Timeout(String),
}

impl std::str::FromStr for CtlLink {
    type Err = CtlArgError;
    fn from_str(s: &str) -> Result<Self, CtlArgError> {
        match s.strip_prefix("can:") {
            _ if s == "iceoryx2" => Ok(CtlLink::Iceoryx2),
            Some(iface) if !iface.is_empty() => Ok(CtlLink::Can(iface.to_string())),
            _ => Err(CtlArgError::Link(s.to_string())),
        }
    }
}

impl std::fmt::Display for CtlLink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CtlLink::Iceoryx2 => f.write_str("iceoryx2"),
            CtlLink::Can(iface) => write!(f, "can:{iface}"),
        }
    }
}

fn parse_connect_timeout(s: &str) -> Result<f64, CtlArgError> {
    let v: f64 = s.parse().map_err(|source| CtlArgError::NotANumber {
        given: s.to_string(),
        source,
    })?;
    if v.is_finite() && v > 0.0 && v <= MAX_CONNECT_TIMEOUT_S {
        Ok(v)
    } else {
        Err(CtlArgError::Timeout(s.to_string()))
    }
}

/// The command line of `maglev-ctl`: parsed by the binary, written by [`CtlProcess::spawn`].
#[derive(clap::Parser, Clone, Debug, PartialEq)]
#[command(
    name = "maglev-ctl",
    version,
    about = "maglev levitation controller process"
)]
pub struct CtlArgs {
    /// `iceoryx2` or `can:<iface>`.
    #[arg(long)]
    pub link: CtlLink,
    /// iceoryx2 service name of the run (the runner's `--service`).
    #[arg(long)]
    pub service: Option<String>,
    /// Scenario TOML (the same the runner loaded).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Override a scenario field by its TOML path, e.g. `--set controller.lqr.chi=100`.
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// A runner silent for longer than this (after the first sample) is dead [ms].
    #[arg(long, default_value_t = 100)]
    pub peer_timeout_ms: u64,
    /// How long to wait for the plant side (its handshake) [s], at most one day.
    #[arg(long, default_value_t = 30.0, value_parser = parse_connect_timeout, allow_negative_numbers = true)]
    pub connect_timeout_s: f64,
    /// Busy-poll this long after a sample before napping in `--nap-us` steps [µs].
    #[arg(long, default_value_t = 2000)]
    pub spin_us: u64,
    /// Wake-up strategy: `event` (block on an iceoryx2 listener, notify the runner) or `poll`
    /// (spin/yield/nap). Match the runner's (`host-sim run` passes its own when it spawns us);
    /// a mismatch still works, with up to 1 ms extra latency.
    #[arg(long, default_value = "event")]
    pub wakeup: WakeUp,
    /// Nap length once idle past the spin window [µs].
    #[arg(long, default_value_t = 50)]
    pub nap_us: u64,
    /// Run under SCHED_FIFO at this priority (1–99; needs privileges; use with short naps).
    #[arg(long, value_parser = clap::value_parser!(i32).range(1..=99))]
    pub rt_priority: Option<i32>,
    /// Pin this process to one CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Exit when the parent process exits (set by `host-sim run` when it spawns us).
    #[arg(long)]
    pub exit_with_parent: bool,
}

impl CtlArgs {
    /// The defaults of every option (the same as clap's) for `link` and `scenario`.
    pub fn new(link: CtlLink, scenario: PathBuf) -> Self {
        Self {
            link,
            service: None,
            scenario,
            sets: Vec::new(),
            peer_timeout_ms: 100,
            connect_timeout_s: 30.0,
            spin_us: 2000,
            wakeup: WakeUp::Event,
            nap_us: 50,
            rt_priority: None,
            cpu: None,
            exit_with_parent: false,
        }
    }

    /// The arguments (without the program name) that parse back into `self`.
    pub fn to_argv(&self) -> Vec<OsString> {
        let mut v: Vec<OsString> = Vec::new();
        let mut opt = |name: &str, value: OsString| {
            v.push(format!("--{name}").into());
            v.push(value);
        };
        opt("link", self.link.to_string().into());
        if let Some(s) = &self.service {
            opt("service", s.into());
        }
        opt("scenario", self.scenario.clone().into());
        for s in &self.sets {
            opt("set", s.into());
        }
        opt("peer-timeout-ms", self.peer_timeout_ms.to_string().into());
        opt(
            "connect-timeout-s",
            self.connect_timeout_s.to_string().into(),
        );
        opt("spin-us", self.spin_us.to_string().into());
        opt("wakeup", self.wakeup.as_str().into());
        opt("nap-us", self.nap_us.to_string().into());
        if let Some(p) = self.rt_priority {
            opt("rt-priority", p.to_string().into());
        }
        if let Some(c) = self.cpu {
            opt("cpu", c.to_string().into());
        }
        if self.exit_with_parent {
            v.push("--exit-with-parent".into());
        }
        v
    }

    /// `--connect-timeout-s` as a duration (the parser keeps it within a day).
    pub fn connect_timeout(&self) -> Duration {
        Duration::try_from_secs_f64(self.connect_timeout_s.min(MAX_CONNECT_TIMEOUT_S))
            .unwrap_or(Duration::from_secs(30))
    }

    /// `--peer-timeout-ms` as a duration.
    pub fn peer_timeout(&self) -> Duration {
        Duration::from_millis(self.peer_timeout_ms)
    }
}

/// A failure of the controller process's lifecycle.
#[derive(Debug, thiserror::Error)]
pub enum CtlProcessError {
    /// The binary is not where it is looked for.
    #[error(
        "cannot find `maglev-ctl` next to {}; build it (`cargo build -p maglev-host-sim --bins`) \
         or start one yourself and pass --external-controller",
        near.display()
    )]
    NotFound {
        /// The executable it was looked for next to.
        near: PathBuf,
    },
    /// The current executable's path is unknown.
    #[error("cannot locate the current executable: {0}")]
    CurrentExe(std::io::Error),
    /// The effective scenario cannot be written for the process.
    #[error("cannot hand the scenario to maglev-ctl (`{}`): {detail}", path.display())]
    HandOver {
        /// The temporary file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// `exec` failed.
    #[error("cannot start `{}`: {error}; build it or use --external-controller", exe.display())]
    Spawn {
        /// The binary.
        exe: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// The process ended before it was ready.
    #[error("maglev-ctl exited at start ({status}){last}")]
    ExitedAtStart {
        /// Its exit status.
        status: ExitStatus,
        /// `; its last message: …` or empty.
        last: String,
    },
    /// The process did not say it was ready in time.
    #[error("maglev-ctl did not open its transport within {timeout:?}")]
    NotReady {
        /// The limit.
        timeout: Duration,
    },
    /// The process ended with a failure status.
    #[error("maglev-ctl ended with {status}{last}")]
    Failed {
        /// Its exit status.
        status: ExitStatus,
        /// `; its last message: …` or empty.
        last: String,
    },
    /// The process ignored SIGTERM and was killed.
    #[error("maglev-ctl ignored SIGTERM for {grace:?}; killed it")]
    Killed {
        /// How long it was given.
        grace: Duration,
    },
}

/// The path of `maglev-ctl` next to the current executable (or one directory up, for test and
/// bench binaries that live in `target/<profile>/deps/`).
pub fn find_controller_exe() -> Result<PathBuf, CtlProcessError> {
    let exe = std::env::current_exe().map_err(CtlProcessError::CurrentExe)?;
    let mut dir = exe.parent().map(Path::to_path_buf);
    for _ in 0..2 {
        if let Some(d) = dir {
            let candidate = d.join("maglev-ctl");
            if candidate.is_file() {
                return Ok(candidate);
            }
            dir = d.parent().map(Path::to_path_buf);
        }
    }
    Err(CtlProcessError::NotFound { near: exe })
}

/// Write the effective scenario (file + every `--set`) to a fresh temporary file.
fn write_effective_scenario(scenario: &ValidScenario) -> Result<PathBuf, CtlProcessError> {
    static SEQ: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = SEQ.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let path = std::env::temp_dir().join(format!("maglev-ctl-{}-{n}.toml", std::process::id()));
    let fail = |detail: String| CtlProcessError::HandOver {
        path: path.clone(),
        detail,
    };
    let text = toml::to_string(scenario).map_err(|e| fail(e.to_string()))?;
    std::fs::write(&path, text).map_err(|e| fail(e.to_string()))?;
    Ok(path)
}

/// Lines of the process's stderr kept for error messages.
const KEPT_LINES: usize = 4;

/// What to start: the binary, the scenario to hand over, and the arguments.
#[derive(Clone, Debug)]
pub struct CtlSpawn {
    /// Path of `maglev-ctl` (None: [`find_controller_exe`]).
    pub exe: Option<PathBuf>,
    /// The scenario as the runner loaded it (file + every `--set`).
    pub scenario: ValidScenario,
    /// The arguments; `scenario`, `sets` and `exit_with_parent` are set by
    /// [`CtlProcess::spawn`].
    pub args: CtlArgs,
}

/// A running `maglev-ctl` this process started (see the module doc).
pub struct CtlProcess {
    child: Option<Child>,
    scenario_file: Option<PathBuf>,
    ready: Receiver<()>,
    is_ready: bool,
    last_lines: Arc<Mutex<VecDeque<String>>>,
}

impl CtlProcess {
    /// Start `spec.exe` with `spec.args`, handing it `spec.scenario` as loaded: `args.scenario`
    /// and `args.sets` are replaced by the effective scenario file.
    pub fn spawn(spec: &CtlSpawn) -> Result<Self, CtlProcessError> {
        let exe = match &spec.exe {
            Some(p) => p.clone(),
            None => find_controller_exe()?,
        };
        let mut args = spec.args.clone();
        let file = write_effective_scenario(&spec.scenario)?;
        args.scenario = file.clone();
        args.sets.clear();
        args.exit_with_parent = true;
        let spawned = Command::new(&exe)
            .args(args.to_argv())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn();
        let mut child = match spawned {
            Ok(c) => c,
            Err(error) => {
                let _ = std::fs::remove_file(&file);
                return Err(CtlProcessError::Spawn { exe, error });
            }
        };
        let (tx, ready) = std::sync::mpsc::channel::<()>();
        let last_lines = Arc::new(Mutex::new(VecDeque::new()));
        if let Some(err) = child.stderr.take() {
            let kept = last_lines.clone();
            std::thread::spawn(move || forward_stderr(err, tx, kept));
        }
        Ok(Self {
            child: Some(child),
            scenario_file: Some(file),
            ready,
            is_ready: false,
            last_lines,
        })
    }

    /// The process id.
    pub fn id(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    fn last(&self) -> String {
        let lines = self
            .last_lines
            .lock()
            .map(|l| l.clone())
            .unwrap_or_default();
        match lines.back() {
            Some(l) => format!("; its last message: `{l}`"),
            None => String::new(),
        }
    }

    /// The exit status if the process has ended (it is reaped then).
    pub fn exited(&mut self) -> Option<ExitStatus> {
        self.child.as_mut()?.try_wait().ok().flatten()
    }

    /// An error if the process has ended (before or while being used).
    pub fn check_alive(&mut self) -> Result<(), CtlProcessError> {
        match self.exited() {
            Some(status) => Err(CtlProcessError::ExitedAtStart {
                status,
                last: self.last(),
            }),
            None => Ok(()),
        }
    }

    /// Wait until the process printed [`READY_LINE`] (its transport is open).
    pub fn wait_ready(&mut self, timeout: Duration) -> Result<(), CtlProcessError> {
        let t0 = Instant::now();
        while !self.is_ready {
            match self.ready.recv_timeout(Duration::from_millis(20)) {
                Ok(()) => self.is_ready = true,
                Err(RecvTimeoutError::Disconnected) => {
                    // stderr closed without the line: it is ending; wait for its status.
                    std::thread::sleep(Duration::from_millis(20));
                    self.check_alive()?;
                }
                Err(RecvTimeoutError::Timeout) => {
                    self.check_alive()?;
                    if t0.elapsed() > timeout {
                        return Err(CtlProcessError::NotReady { timeout });
                    }
                }
            }
        }
        Ok(())
    }

    /// SIGKILL and reap (a crash, as a fault injects it); idempotent.
    pub fn kill(&mut self) -> Result<(), CtlProcessError> {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
        if let Some(p) = self.scenario_file.take() {
            let _ = std::fs::remove_file(p);
        }
        Ok(())
    }

    /// Stop and reap: give the link's own stop request `linger` to end the process, then
    /// SIGTERM and [`STOP_GRACE`], then SIGKILL. `Ok` when it exited successfully. Idempotent.
    pub fn stop(&mut self, linger: Duration) -> Result<(), CtlProcessError> {
        let result = match self.child.take() {
            Some(mut child) => self.stop_child(&mut child, linger),
            None => Ok(()),
        };
        if let Some(p) = self.scenario_file.take() {
            let _ = std::fs::remove_file(p);
        }
        result
    }

    fn stop_child(&self, child: &mut Child, linger: Duration) -> Result<(), CtlProcessError> {
        let status = match wait_for(child, linger) {
            Some(s) => s,
            None => {
                // SAFETY: kill(2) on the pid of a child we own and have not reaped.
                unsafe {
                    libc::kill(child.id() as libc::pid_t, libc::SIGTERM);
                }
                match wait_for(child, STOP_GRACE) {
                    Some(s) => s,
                    None => {
                        let _ = child.kill();
                        let _ = child.wait();
                        return Err(CtlProcessError::Killed { grace: STOP_GRACE });
                    }
                }
            }
        };
        if status.success() {
            Ok(())
        } else {
            Err(CtlProcessError::Failed {
                status,
                last: self.last(),
            })
        }
    }
}

/// Poll `child` for up to `limit`; its status if it ended.
fn wait_for(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let t0 = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(status)) => return Some(status),
            Ok(None) if t0.elapsed() < limit => std::thread::sleep(Duration::from_millis(2)),
            _ => return None,
        }
    }
}

impl Drop for CtlProcess {
    fn drop(&mut self) {
        let _ = self.stop(Duration::ZERO);
    }
}

/// Pass the process's stderr on line by line, signal [`READY_LINE`], keep the last lines.
fn forward_stderr(
    err: std::process::ChildStderr,
    tx: std::sync::mpsc::Sender<()>,
    kept: Arc<Mutex<VecDeque<String>>>,
) {
    use std::io::BufRead;
    let mut tx = Some(tx);
    for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
        eprintln!("{line}");
        if line.contains(READY_LINE)
            && let Some(t) = tx.take()
        {
            let _ = t.send(());
        }
        if let Ok(mut k) = kept.lock() {
            if k.len() == KEPT_LINES {
                k.pop_front();
            }
            k.push_back(line);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn parse(args: &CtlArgs) -> Result<CtlArgs, clap::Error> {
        let mut argv: Vec<OsString> = vec!["maglev-ctl".into()];
        argv.extend(args.to_argv());
        CtlArgs::try_parse_from(argv)
    }

    #[test]
    fn what_the_spawner_writes_the_binary_parses_back() {
        let minimal = CtlArgs::new(CtlLink::Iceoryx2, "s.toml".into());
        assert_eq!(parse(&minimal).expect("parses"), minimal);
        // The defaults of `new` are clap's.
        let bare =
            CtlArgs::try_parse_from(["maglev-ctl", "--link", "iceoryx2", "--scenario", "s.toml"]);
        assert_eq!(bare.expect("parses"), minimal);
        let full = CtlArgs {
            link: CtlLink::Can("vcan0".into()),
            service: Some("run-1".into()),
            sets: vec!["speed_kmh=450".into(), "controller.kp=2".into()],
            peer_timeout_ms: 250,
            connect_timeout_s: 1.5,
            spin_us: 30,
            wakeup: WakeUp::BusyPoll,
            nap_us: 20,
            rt_priority: Some(80),
            cpu: Some(1),
            exit_with_parent: true,
            ..minimal
        };
        assert_eq!(parse(&full).expect("parses"), full);
    }

    #[test]
    fn connect_timeout_out_of_range_names_the_flag_and_limit() {
        for bad in ["1e300", "0", "-1", "inf", "NaN", "86401"] {
            let e = CtlArgs::try_parse_from([
                "maglev-ctl",
                "--link",
                "iceoryx2",
                "--scenario",
                "s.toml",
                "--connect-timeout-s",
                bad,
            ])
            .expect_err(bad)
            .to_string();
            assert!(e.contains("--connect-timeout-s"), "{e}");
            assert!(e.contains("86400"), "{e}");
        }
    }
}
