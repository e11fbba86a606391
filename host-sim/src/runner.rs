//! The 1 kHz runner: one tick = `Plant::sense` → link → `Controller::step` → link →
//! `Plant::apply` → `Plant::advance` (ARCHITECTURE.md "One tick, as data").
//!
//! * [`Mode::Lockstep`]: the plant integrates step n only once the command answering tick n has
//!   arrived. Deterministic (the same scenario and seed give the same bits through every link)
//!   and as fast as the machine allows.
//! * [`Mode::Realtime`]: tick n starts at the absolute deadline t0 + n·Δt (Δt = 1 ms), reached
//!   with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` at 1 ns timer slack, optionally
//!   sleeping to `spin_before` ahead of it and spinning the rest, optionally under SCHED_FIFO —
//!   the combinations the pacing recipe measured. A command that has not arrived within the
//!   command budget after the tick's start is replaced by the last one and counted; the result
//!   reports the lateness of the tick starts (p50/p99/p99.9/max) and the missed ticks.
//!
//! Everything per tick is kept in memory in a buffer preallocated for the whole run; the tick
//! loop neither allocates nor does I/O (progress is drawn by a separate thread from an atomic
//! counter). A failure mid-run ends the loop and is returned inside [`RunResult::error`] together
//! with everything recorded so far, so the caller can write it to disk.

use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Result, anyhow, bail};
use maglev_plant::Plant;
use maglev_shared::config::{LoopForm, Scenario};
use maglev_shared::{CommandSample, SensorSample};

use crate::link::iceoryx::{self, IceoryxOptions, SpawnSpec, WakeUp};
use crate::link::{ControllerLink, LinkError, LinkStats, inproc};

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
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "lockstep" => Ok(Mode::Lockstep),
            "realtime" => Ok(Mode::Realtime),
            _ => bail!("--mode `{s}`: expected `lockstep` or `realtime`"),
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
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "inproc" => Ok(LinkSpec::Inproc),
            "iceoryx2" => Ok(LinkSpec::Iceoryx2),
            "can-loopback" => Ok(LinkSpec::CanLoopback),
            _ => match s.strip_prefix("can:") {
                Some(iface) if !iface.is_empty() => Ok(LinkSpec::Can(iface.to_string())),
                _ => bail!(
                    "--link `{s}`: expected `inproc`, `iceoryx2`, `can:<iface>` or `can-loopback`"
                ),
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
        }
    }
}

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

/// The outcome of [`run_scenario`]: everything recorded, even when the run failed.
pub struct RunResult {
    /// The plant after the last tick (its recording and metrics).
    pub plant: Plant,
    /// One record per completed tick.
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
pub fn open_link(scenario: &Scenario, opts: &RunOptions) -> Result<Box<dyn ControllerLink>> {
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
            if !opts.external_controller {
                let scenario_path = opts.scenario_path.clone().ok_or_else(|| {
                    anyhow!(
                        "link iceoryx2: spawning maglev-ctl needs the scenario file path \
                         (RunOptions::scenario_path), or use --external-controller"
                    )
                })?;
                let exe = match &opts.controller_exe {
                    Some(p) => p.clone(),
                    None => iceoryx::find_controller_exe()?,
                };
                // Realtime: let the controller sleep between ticks (see ctl::iceoryx).
                let mut extra_args = Vec::new();
                if let Some((_, cpu)) = opts.pin_cpus {
                    extra_args.extend(["--cpu".to_string(), cpu.to_string()]);
                }
                if opts.mode == Mode::Realtime {
                    extra_args.extend(["--spin-us", "30", "--nap-us", "20"].map(String::from));
                    if let Some(p) = opts.realtime.fifo_priority {
                        extra_args.extend(["--rt-priority".to_string(), p.to_string()]);
                    }
                }
                io.spawn = Some(SpawnSpec {
                    exe,
                    scenario_path,
                    sets: opts.sets.clone(),
                    extra_args,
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

/// Monotonic clock in ns (the clock `clock_nanosleep` sleeps on).
fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleep until the absolute monotonic time `t_ns` (TIMER_ABSTIME; retried on EINTR).
fn sleep_until_ns(t_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (t_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (t_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Wait for the absolute deadline: sleep to `spin_ns` before it, then spin.
fn wait_deadline(deadline_ns: u64, spin_ns: u64) {
    let now = mono_ns();
    if now >= deadline_ns {
        return;
    }
    if deadline_ns - now > spin_ns {
        sleep_until_ns(deadline_ns - spin_ns);
    }
    while mono_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// Scheduling of the tick thread for a realtime run; restored on drop.
struct RtGuard {
    old_policy: Option<(libc::c_int, libc::sched_param)>,
    old_slack_ns: libc::c_int,
    fifo: Option<i32>,
}

impl RtGuard {
    fn enter(fifo_priority: Option<i32>) -> Self {
        // SAFETY: PR_GET/SET_TIMERSLACK take integers; 1 ns slack for this thread.
        let old_slack_ns = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK) };
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
        }
        let mut guard = Self {
            old_policy: None,
            old_slack_ns,
            fifo: None,
        };
        if let Some(prio) = fifo_priority {
            // SAFETY: plain calls on the calling thread (pid 0) with valid param structs.
            unsafe {
                let mut old = libc::sched_param { sched_priority: 0 };
                let old_pol = libc::sched_getscheduler(0);
                libc::sched_getparam(0, &mut old);
                let p = libc::sched_param {
                    sched_priority: prio,
                };
                if libc::sched_setscheduler(0, libc::SCHED_FIFO, &p) == 0 {
                    guard.old_policy = Some((old_pol, old));
                    guard.fifo = Some(prio);
                }
            }
        }
        guard
    }
}

impl Drop for RtGuard {
    fn drop(&mut self) {
        if self.old_slack_ns > 0 {
            // SAFETY: restores the slack read in `enter`.
            unsafe {
                libc::prctl(libc::PR_SET_TIMERSLACK, self.old_slack_ns as libc::c_ulong);
            }
        }
        if let Some((pol, param)) = self.old_policy.take() {
            // SAFETY: restores the policy read in `enter`.
            unsafe {
                libc::sched_setscheduler(0, pol, &param);
            }
        }
    }
}

/// Pin the calling thread to one CPU; returns the previous affinity to restore, or None if
/// it could not be set.
pub fn pin_thread_to_cpu(cpu: usize) -> Option<libc::cpu_set_t> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return None;
    }
    // SAFETY: cpu_set_t is plain data; the calls take valid pointers to it and act on the
    // calling thread (pid 0).
    unsafe {
        let mut old: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut old) != 0 {
            return None;
        }
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            return None;
        }
        Some(old)
    }
}

/// Restores an affinity saved by [`pin_thread_to_cpu`] when dropped.
struct AffinityGuard(Option<libc::cpu_set_t>);

impl Drop for AffinityGuard {
    fn drop(&mut self) {
        if let Some(old) = &self.0 {
            // SAFETY: see `pin_thread_to_cpu`.
            unsafe {
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), old);
            }
        }
    }
}

/// Percentile (nearest rank) of sorted data.
fn percentile(sorted: &[u64], q: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let idx = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[idx]
}

/// Advance the plant one control period; returns whether the plant asks the run to stop
/// (a stopping event) and whether it reached t_end.
fn advance_plant(plant: &mut Plant) -> Result<(bool, bool), String> {
    plant
        .advance()
        .map(|r| (r.stop, r.finished))
        .map_err(|e| e.to_string())
}

/// Progress indication on stderr from a separate thread (hidden when stderr is not a TTY).
struct Progress {
    done: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    fn start(enabled: bool, total: u64, counter: Arc<AtomicU64>, label: String) -> Self {
        let done = Arc::new(AtomicBool::new(false));
        let handle = if enabled && total >= 2000 {
            let done2 = done.clone();
            std::thread::Builder::new()
                .name("progress".into())
                .spawn(move || {
                    let bar = indicatif::ProgressBar::with_draw_target(
                        Some(total),
                        indicatif::ProgressDrawTarget::stderr(),
                    );
                    if let Ok(style) = indicatif::ProgressStyle::with_template(
                        "{msg} [{bar:30}] {pos}/{len} ticks {per_sec} eta {eta}",
                    ) {
                        bar.set_style(style.progress_chars("=> "));
                    }
                    bar.set_message(label);
                    while !done2.load(Ordering::Relaxed) {
                        bar.set_position(counter.load(Ordering::Relaxed));
                        std::thread::sleep(Duration::from_millis(100));
                    }
                    bar.set_position(counter.load(Ordering::Relaxed));
                    bar.finish_and_clear();
                })
                .ok()
        } else {
            None
        };
        Self { done, handle }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Run one scenario closed-loop through the link and pacing of `opts`.
///
/// `Err` only when the run cannot start (bad options, plant or link cannot be built); a failure
/// after the first tick is reported in [`RunResult::error`] with the records so far. Safe to
/// call from several threads at once (each call owns its plant, controller and link; iceoryx2
/// runs get unique service names unless `opts.service` is set).
pub fn run_scenario(scenario: &Scenario, opts: &RunOptions) -> Result<RunResult> {
    run_scenario_inner(scenario, opts, None)
}

/// [`run_scenario`] through a link the caller built (tests, custom transports); `opts.link`
/// is then only used in the summary's name of the link.
pub fn run_scenario_with_link(
    scenario: &Scenario,
    opts: &RunOptions,
    link: Box<dyn ControllerLink>,
) -> Result<RunResult> {
    run_scenario_inner(scenario, opts, Some(link))
}

fn run_scenario_inner(
    scenario: &Scenario,
    opts: &RunOptions,
    given_link: Option<Box<dyn ControllerLink>>,
) -> Result<RunResult> {
    let paper = scenario.controller.loop_form == LoopForm::Paper;
    if paper && opts.link != LinkSpec::Inproc {
        bail!(
            "controller.loop = paper closes the loop inside the plant (Eqs. 6, 16–17): no \
             controller and no link take part; use --link inproc (got `{}`)",
            opts.link
        );
    }
    let mut plant = Plant::new(scenario).map_err(|e| anyhow!("{e}"))?;
    let ticks_planned = u64::from(plant.total_ticks());
    if ticks_planned == 0 {
        bail!(
            "the scenario has no ticks to run (duration {} s)",
            scenario.duration_s()
        );
    }
    if ticks_planned > 100_000_000 {
        bail!(
            "the scenario has {ticks_planned} ticks (duration {} s); limit sim.duration_s",
            scenario.duration_s()
        );
    }
    let mut records: Vec<TickRecord> = Vec::with_capacity(ticks_planned as usize);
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

    let k = scenario.magnet_count() as u32;
    let period_ns = (scenario.sim.control_period_s * 1e9).round() as u64;
    let rt = opts.mode == Mode::Realtime;
    let rt_guard = if rt {
        Some(RtGuard::enter(opts.realtime.fifo_priority))
    } else {
        None
    };
    let spin_ns = opts.realtime.spin_before.as_nanos() as u64;
    let budget = opts.realtime.command_budget;
    let peer_timeout = opts.peer_timeout;

    let mut error: Option<String> = None;
    let mut stopped_by_event = false;
    let mut last_cmd = CommandSample::zeroed(k);
    let fault_plan = crate::faults::FaultPlan::from_scenario(scenario);
    let start = Instant::now();
    let t0_ns = mono_ns() + 2 * period_ns;
    for tick in 0..ticks_planned {
        let mut lateness_ns = 0;
        if rt {
            let deadline_ns = t0_ns + tick * period_ns;
            wait_deadline(deadline_ns, spin_ns);
            lateness_ns = mono_ns().saturating_sub(deadline_ns);
        }
        let tick_start = Instant::now();
        let sample = plant.sense();
        let mut command_late = false;
        let command = match link.as_mut() {
            None => last_cmd,
            Some(l) => {
                let got = l.send(&sample).and_then(|()| {
                    // Lockstep, and the first realtime tick: wait up to the peer timeout.
                    let deadline = if rt && tick > 0 {
                        tick_start + budget
                    } else {
                        tick_start + peer_timeout + Duration::from_millis(1)
                    };
                    l.receive(sample.tick, deadline)
                });
                match got {
                    Ok(Some(c)) => c,
                    Ok(None) if rt && tick > 0 => {
                        command_late = true;
                        last_cmd
                    }
                    Ok(None) => {
                        error = Some(
                            LinkError::PeerDead {
                                link: link_name.clone(),
                                detail: format!("no command for tick {} in time", sample.tick),
                            }
                            .to_string(),
                        );
                        break;
                    }
                    Err(e) => {
                        error = Some(format!("tick {tick}: {e}"));
                        break;
                    }
                }
            }
        };
        if !paper {
            plant.apply(&fault_plan.applied(sample.tick, &command));
        }
        last_cmd = command;
        let (stop, finished) = match advance_plant(&mut plant) {
            Ok(x) => x,
            Err(e) => {
                error = Some(format!("tick {tick}: {e}"));
                break;
            }
        };
        records.push(TickRecord {
            sample,
            command,
            lateness_ns,
            command_late,
        });
        counter.store(tick + 1, Ordering::Relaxed);
        if stop {
            stopped_by_event = true;
            break;
        }
        if finished || plant.is_finished() {
            break;
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let fifo_applied = rt_guard.as_ref().and_then(|g| g.fifo);
    drop(rt_guard);
    drop(progress);

    let mut link_stats = LinkStats::default();
    if let Some(mut l) = link.take() {
        link_stats = l.stats();
        if let Err(e) = l.shutdown()
            && error.is_none()
        {
            error = Some(e.to_string());
        }
    }

    let lateness = if rt {
        let mut lat: Vec<u64> = records.iter().map(|r| r.lateness_ns).collect();
        lat.sort_unstable();
        let us = |ns: u64| ns as f64 / 1000.0;
        Some(Lateness {
            p50_us: us(percentile(&lat, 0.50)),
            p99_us: us(percentile(&lat, 0.99)),
            p999_us: us(percentile(&lat, 0.999)),
            max_us: us(lat.last().copied().unwrap_or(0)),
            missed_ticks: lat.iter().filter(|&&l| l > period_ns).count() as u64,
            late_commands: records.iter().filter(|r| r.command_late).count() as u64,
            fifo_priority: fifo_applied,
            spin_before_us: opts.realtime.spin_before.as_secs_f64() * 1e6,
            command_budget_us: budget.as_secs_f64() * 1e6,
        })
    } else {
        None
    };

    Ok(RunResult {
        plant,
        ticks: records.len() as u64,
        records,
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
        stopped_by_event,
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
    fn percentiles_are_nearest_rank() {
        let v: Vec<u64> = (1..=1000).collect();
        assert_eq!(percentile(&v, 0.5), 500);
        assert_eq!(percentile(&v, 0.99), 990);
        assert_eq!(percentile(&v, 0.999), 999);
        assert_eq!(percentile(&[], 0.5), 0);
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
