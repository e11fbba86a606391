//! Pacing policies of the tick loop, kept apart from the links and the plant (the shape of
//! PX4's lockstep scheduler: the loop asks its pacing when a tick may start and how long its
//! command may take; the bridge only moves samples).
//!
//! * [`Lockstep`]: a tick starts as soon as the previous one ended; its command may take up to
//!   the peer timeout (a missing command is a dead peer).
//! * [`Realtime`]: tick n starts at the absolute deadline t0 + n·Δt, reached with
//!   `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` at 1 ns timer slack, optionally sleeping
//!   to `spin_before` ahead and spinning the rest, optionally under SCHED_FIFO. A command not in
//!   within the command budget is replaced by the last one and counted. Lateness goes into an
//!   HDR histogram (3 significant digits, exact below 2 µs), so its memory does not grow with
//!   the run.

use std::time::{Duration, Instant};

use super::{Lateness, RealtimeOptions};

/// When a tick may start and how long its command may take.
pub trait Pacing {
    /// Wait until tick `tick` may start; returns how late it starts past its deadline [ns].
    fn start_tick(&mut self, tick: u64) -> u64;
    /// The latest time the command of `tick`, started at `tick_start`, may arrive.
    fn command_deadline(&self, tick: u64, tick_start: Instant) -> Instant;
    /// Whether a command missing at its deadline is replaced by the last one (else: peer dead).
    fn reuses_late_command(&self, tick: u64) -> bool;
    /// Account one finished tick.
    fn record(&mut self, lateness_ns: u64, command_late: bool);
    /// The run's lateness figures (None in lockstep).
    fn lateness(&self) -> Option<Lateness>;
}

/// Plant step n waits for the command of tick n, up to the peer timeout.
pub struct Lockstep {
    /// A peer silent for longer than this is dead.
    pub peer_timeout: Duration,
}

impl Pacing for Lockstep {
    fn start_tick(&mut self, _tick: u64) -> u64 {
        0
    }
    fn command_deadline(&self, _tick: u64, tick_start: Instant) -> Instant {
        tick_start + self.peer_timeout + Duration::from_millis(1)
    }
    fn reuses_late_command(&self, _tick: u64) -> bool {
        false
    }
    fn record(&mut self, _lateness_ns: u64, _command_late: bool) {}
    fn lateness(&self) -> Option<Lateness> {
        None
    }
}

/// Wall-clock pacing by absolute deadlines; scheduling restored when dropped.
pub struct Realtime {
    opts: RealtimeOptions,
    peer_timeout: Duration,
    period_ns: u64,
    t0_ns: u64,
    hist: LatenessHistogram,
    missed_ticks: u64,
    late_commands: u64,
    /// Ticks accounted so far.
    recorded: u64,
    guard: RtGuard,
}

impl Realtime {
    /// Enter realtime scheduling; tick 0 is due two periods from now, tick n ≥ 1 n periods
    /// after tick 0 ended (see [`Pacing::record`]).
    pub fn new(opts: &RealtimeOptions, period_ns: u64, peer_timeout: Duration) -> Self {
        let guard = RtGuard::enter(opts.fifo_priority);
        Self {
            opts: opts.clone(),
            peer_timeout,
            period_ns,
            t0_ns: mono_ns() + 2 * period_ns,
            hist: LatenessHistogram::new(),
            missed_ticks: 0,
            late_commands: 0,
            recorded: 0,
            guard,
        }
    }
}

impl Pacing for Realtime {
    fn start_tick(&mut self, tick: u64) -> u64 {
        let deadline_ns = self.t0_ns + tick * self.period_ns;
        wait_deadline(deadline_ns, self.opts.spin_before.as_nanos() as u64);
        mono_ns().saturating_sub(deadline_ns)
    }
    fn command_deadline(&self, tick: u64, tick_start: Instant) -> Instant {
        // The first tick waits for the peer to come up.
        if tick == 0 {
            tick_start + self.peer_timeout + Duration::from_millis(1)
        } else {
            tick_start + self.opts.command_budget
        }
    }
    fn reuses_late_command(&self, tick: u64) -> bool {
        tick > 0
    }
    fn record(&mut self, lateness_ns: u64, command_late: bool) {
        if self.recorded == 0 {
            // Tick 0 waits for the peer to come up (up to the peer timeout: a spawned
            // controller's start, the first page faults); the schedule starts when it is done,
            // tick 1 one period later. Anchored at t0, that start-up delay was counted into the
            // lateness of every later tick (in the vcan guest: p50 80 ms, every tick "missed").
            self.t0_ns = mono_ns();
        }
        self.recorded += 1;
        self.hist.record(lateness_ns);
        self.missed_ticks += u64::from(lateness_ns > self.period_ns);
        self.late_commands += u64::from(command_late);
    }
    fn lateness(&self) -> Option<Lateness> {
        let us = |ns: u64| ns as f64 / 1000.0;
        Some(Lateness {
            p50_us: us(self.hist.percentile(0.50)),
            p99_us: us(self.hist.percentile(0.99)),
            p999_us: us(self.hist.percentile(0.999)),
            max_us: us(self.hist.max()),
            missed_ticks: self.missed_ticks,
            late_commands: self.late_commands,
            fifo_priority: self.guard.fifo,
            spin_before_us: self.opts.spin_before.as_secs_f64() * 1e6,
            command_budget_us: self.opts.command_budget.as_secs_f64() * 1e6,
        })
    }
}

/// Tick lateness [ns] in bounded memory (HDR histogram, 3 significant digits, up to 1 h).
struct LatenessHistogram {
    h: hdrhistogram::Histogram<u64>,
    max: u64,
}

impl LatenessHistogram {
    fn new() -> Self {
        Self {
            h: hdrhistogram::Histogram::new_with_bounds(1, 3_600_000_000_000, 3)
                .unwrap_or_else(|_| hdrhistogram::Histogram::new(3).expect("3 digits are valid")),
            max: 0,
        }
    }
    fn record(&mut self, ns: u64) {
        self.h.saturating_record(ns.max(1));
        self.max = self.max.max(ns);
    }
    /// Nearest-rank percentile (exact below 2048 ns, else within 0.1 %).
    fn percentile(&self, q: f64) -> u64 {
        if self.h.is_empty() {
            0
        } else {
            self.h.value_at_quantile(q).min(self.max)
        }
    }
    fn max(&self) -> u64 {
        self.max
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
pub(super) struct AffinityGuard(pub(super) Option<libc::cpu_set_t>);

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_are_nearest_rank() {
        let mut h = LatenessHistogram::new();
        assert_eq!(h.percentile(0.5), 0);
        for v in 1..=1000 {
            h.record(v);
        }
        assert_eq!(h.percentile(0.5), 500);
        assert_eq!(h.percentile(0.99), 990);
        assert_eq!(h.percentile(0.999), 999);
        assert_eq!(h.max(), 1000);
    }
}
