//! Link benchmarks (issue 5), a `--bench`-style binary (`harness = false`):
//!
//! 1. one tick's round trip over iceoryx2 to a real `maglev-ctl` (sample → `Controller::step` →
//!    command), beside a raw iceoryx2 ping-pong (same payloads, echo process, no controller)
//!    and a UDP-loopback ping-pong (blocking sockets, echo process), in the same run: p50, p99,
//!    p99.9 [µs];
//! 2. lockstep throughput in ticks/s, `inproc` vs `iceoryx2` (goal: iceoryx2 ≥ 50 % of inproc);
//! 3. realtime 1 kHz over 60 s through iceoryx2: lateness p50/p99/max and missed ticks.
//!
//! ```text
//! cargo build --release -p maglev-host-sim --bins
//! cargo bench -p maglev-host-sim --bench links -- [--round-trips N] [--realtime-s S]
//!     [--rt-priority P] [--wakeup event|poll] [--skip-round-trips] [--skip-throughput]
//!     [--skip-realtime]
//! ```
//! The echo processes are this binary re-run with `--echo-iox SERVICE` / `--echo-udp PORT`.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use iceoryx2::prelude::*;
use maglev_host_sim::ctl::process::{CtlArgs, CtlLink, CtlSpawn};
use maglev_host_sim::link::ControllerLink;
use maglev_host_sim::link::iceoryx::{
    self, CONTROL_STOP, CommandPayload, IceoryxLink, IceoryxOptions, WakeUp, backoff,
};
use maglev_host_sim::runner::{LinkSpec, Mode, RunOptions, run_scenario};
use maglev_plant::Plant;
use maglev_shared::CommandSample;

fn scenario_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("hil-configs")
        .join("ems-mg.toml")
}

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (q(0.5), q(0.99), q(0.999), v.last().copied().unwrap_or(0.0))
}

fn print_rt(label: &str, v: Vec<f64>) {
    let n = v.len();
    let (p50, p99, p999, max) = percentiles(v);
    println!(
        "  {label:<44} n={n:>6}  p50 {p50:>7.2}  p99 {p99:>7.2}  p99.9 {p999:>7.2}  max {max:>8.1} µs"
    );
}

/// Echo server: answers each SensorPayload with a CommandPayload carrying its tick.
fn echo_iox(service: &str) -> Result<()> {
    // The services as both ends of the link open them (same settings, same names).
    let run = iceoryx::open_run_services(
        "echo-iox",
        SignalHandlingMode::HandleTerminationRequests,
        service,
    )?;
    let sub = iceoryx::subscriber_on(&run.sensor, &run.sensor_name)?;
    let publ = iceoryx::publisher_on(&run.command, &run.command_name)?;
    let start = Instant::now();
    let mut last = Instant::now();
    let mut polls = 0u32;
    loop {
        if let Some(smp) = sub.receive().map_err(|e| anyhow!("{e:?}"))? {
            let p = *smp.payload();
            drop(smp);
            if p.control == CONTROL_STOP {
                return Ok(());
            }
            let mut cmd = CommandSample::zeroed(p.sample.magnet_count);
            cmd.tick = p.sample.tick;
            publ.send_copy(CommandPayload { command: cmd })
                .map_err(|e| anyhow!("{e:?}"))?;
            last = Instant::now();
            polls = 0;
        } else {
            if last.elapsed() > Duration::from_secs(5) && start.elapsed() > Duration::from_secs(5) {
                bail!("echo-iox: runner silent for 5 s");
            }
            backoff(polls);
            polls = polls.saturating_add(1);
        }
    }
}

fn echo_udp(port: u16) -> Result<()> {
    let sock = UdpSocket::bind(("127.0.0.1", port))?;
    sock.set_read_timeout(Some(Duration::from_secs(5)))?;
    let mut buf = [0u8; 256];
    loop {
        let (n, from) = sock
            .recv_from(&mut buf)
            .context("echo-udp: runner silent for 5 s")?;
        if n == 1 {
            return Ok(());
        }
        sock.send_to(&buf[..64.min(n)], from)?;
    }
}

fn self_exe() -> Result<PathBuf> {
    std::env::current_exe().context("current exe")
}

fn controller_exe() -> Result<PathBuf> {
    let exe = self_exe()?;
    // target/<profile>/deps/links-<hash> → target/<profile>/maglev-ctl
    let p = exe
        .parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("maglev-ctl"))
        .ok_or_else(|| anyhow!("no parent dir"))?;
    if !p.is_file() {
        bail!(
            "{} missing: build it first with `cargo build --release -p maglev-host-sim --bins`",
            p.display()
        );
    }
    Ok(p)
}

/// Round-trip times of `n` ticks through `link` [µs], after 1000 ticks of warm-up; `missing`
/// names a tick that got no reply.
fn timed_ticks(
    link: &mut IceoryxLink,
    base: &maglev_shared::SensorSample,
    n: usize,
    missing: impl Fn(usize) -> String,
) -> Result<Vec<f64>> {
    let mut v = Vec::with_capacity(n);
    for i in 0..(n + 1000) {
        let mut s = *base;
        s.tick = i as u32;
        let t = Instant::now();
        link.send(&s)?;
        let c = link.receive(s.tick, t + Duration::from_secs(2))?;
        let dt = t.elapsed().as_secs_f64() * 1e6;
        if c.is_none() {
            bail!("{}", missing(i));
        }
        if i >= 1000 {
            v.push(dt);
        }
    }
    Ok(v)
}

fn round_trips(n: usize) -> Result<()> {
    println!("== round trip of one tick (same run, {n} each)");
    let scenario = maglev_host_sim::scenario::load(&scenario_path(), &[])?;
    let plant = Plant::new(&scenario).map_err(|e| anyhow!("{e}"))?;
    let base = plant.sense();

    // (a) iceoryx2 to maglev-ctl: a whole tick of the controller, both wake-up strategies.
    for wakeup in [WakeUp::BusyPoll, WakeUp::Event] {
        let mut o = IceoryxOptions::new(None);
        o.wakeup = wakeup;
        o.spawn = Some(CtlSpawn {
            exe: Some(controller_exe()?),
            scenario: scenario.clone(),
            args: CtlArgs::new(CtlLink::Iceoryx2, scenario_path()),
        });
        o.config = Some(maglev_host_sim::amplifier::config_set(&scenario)?);
        o.peer_timeout = Duration::from_secs(2);
        let mut link = IceoryxLink::open(&o)?;
        let v = timed_ticks(&mut link, &base, n, |i| {
            format!("iceoryx2 tick {i}: no command")
        })?;
        link.shutdown()?;
        print_rt(
            &format!("iceoryx2 tick to maglev-ctl, wake-up {}", wakeup.as_str()),
            v,
        );
    }
    // (b) raw iceoryx2 ping-pong, echo process.
    {
        let service = iceoryx::unique_service_name();
        let mut child = std::process::Command::new(self_exe()?)
            .args(["--echo-iox", &service])
            .spawn()?;
        let mut o = IceoryxOptions::new(Some(service));
        o.peer_timeout = Duration::from_secs(2);
        let mut link = IceoryxLink::open(&o)?;
        let v = timed_ticks(&mut link, &base, n, |i| {
            format!("raw iceoryx2 {i}: no echo")
        })?;
        link.shutdown()?;
        drop(link);
        let _ = child.wait();
        print_rt("raw iceoryx2 ping-pong (busy-poll)", v);
    }
    // (c) UDP loopback ping-pong, blocking.
    {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        let echo = UdpSocket::bind("127.0.0.1:0")?;
        let port = echo.local_addr()?.port();
        drop(echo);
        let mut child = std::process::Command::new(self_exe()?)
            .args(["--echo-udp", &port.to_string()])
            .spawn()?;
        std::thread::sleep(Duration::from_millis(200));
        sock.connect(("127.0.0.1", port))?;
        sock.set_read_timeout(Some(Duration::from_secs(2)))?;
        let msg = [0u8; 96];
        let mut buf = [0u8; 256];
        let mut v = Vec::with_capacity(n);
        for i in 0..(n + 1000) {
            let t = Instant::now();
            sock.send(&msg)?;
            sock.recv(&mut buf).context("udp echo")?;
            let dt = t.elapsed().as_secs_f64() * 1e6;
            if i >= 1000 {
                v.push(dt);
            }
        }
        sock.send(&[1u8])?;
        let _ = child.wait();
        print_rt("UDP 127.0.0.1 ping-pong (blocking)", v);
    }
    Ok(())
}

fn throughput() -> Result<()> {
    println!(
        "== lockstep throughput, ems-mg.toml at 300 km/h, 30 s (30 000 ticks, events do not stop)"
    );
    let sets: Vec<String> = vec![
        "sim.duration_s=30".into(),
        "sim.on_contact=\"continue\"".into(),
        "sim.on_gap_band=\"continue\"".into(),
    ];
    let scenario = maglev_host_sim::scenario::load(&scenario_path(), &sets)?;
    let mut rates = Vec::new();
    for (link, wakeup, pin) in [
        (LinkSpec::Inproc, WakeUp::Event, None),
        (LinkSpec::Iceoryx2, WakeUp::BusyPoll, None),
        (LinkSpec::Iceoryx2, WakeUp::Event, None),
        (LinkSpec::CanLoopback, WakeUp::Event, None),
        (LinkSpec::Iceoryx2, WakeUp::BusyPoll, Some((0, 1))),
    ] {
        let mut o = RunOptions::new(link.clone());
        o.wakeup = Some(wakeup);
        o.pin_cpus = pin;
        o.sets = sets.clone();
        o.scenario_path = Some(scenario_path());
        o.controller_exe = Some(controller_exe()?);
        o.peer_timeout = Duration::from_secs(2);
        let mut best = 0.0f64;
        for _ in 0..3 {
            let r = run_scenario(&scenario, &o)?;
            if let Some(e) = r.error {
                bail!("{link}: {e}");
            }
            best = best.max(r.ticks as f64 / r.wall_s);
        }
        let label = match (&link, pin) {
            (LinkSpec::Iceoryx2, None) => format!("iceoryx2 ({})", wakeup.as_str()),
            (LinkSpec::Iceoryx2, Some(_)) => {
                format!("iceoryx2 ({}, pinned 0/1)", wakeup.as_str())
            }
            (l, _) => l.to_string(),
        };
        println!("  {label:<28} {best:>10.0} ticks/s (best of 3)");
        rates.push(best);
    }
    println!(
        "  iceoryx2 / inproc = {:.1} % (poll), {:.1} % (event) (goal ≥ 50 %)",
        100.0 * rates[1] / rates[0],
        100.0 * rates[2] / rates[0]
    );
    println!(
        "  can-loopback / inproc = {:.1} %; iceoryx2 poll pinned / inproc = {:.1} %",
        100.0 * rates[3] / rates[0],
        100.0 * rates[4] / rates[0]
    );
    Ok(())
}

fn realtime(seconds: f64, fifo: Option<i32>, wakeup: WakeUp) -> Result<()> {
    println!(
        "== realtime 1 kHz over {seconds} s through iceoryx2 (wake-up {}, runner sleep-then-spin 200 µs, command budget 500 µs, SCHED_FIFO {fifo:?} on both processes)",
        wakeup.as_str()
    );
    // Pacing is measured over the whole duration whatever the physics does (the car may leave
    // the guideway or touch down in a long run): events are recorded, not stopping.
    let sets = vec![
        format!("sim.duration_s={seconds}"),
        "sim.on_contact=\"continue\"".to_string(),
        "sim.on_gap_band=\"continue\"".to_string(),
    ];
    let scenario = maglev_host_sim::scenario::load(&scenario_path(), &sets)?;
    let mut o = RunOptions::new(LinkSpec::Iceoryx2);
    o.mode = Mode::Realtime;
    o.scenario_path = Some(scenario_path());
    o.sets = sets;
    o.controller_exe = Some(controller_exe()?);
    o.realtime.fifo_priority = fifo;
    o.wakeup = Some(wakeup);
    let r = run_scenario(&scenario, &o)?;
    if let Some(e) = &r.error {
        println!("  run failed: {e}");
    }
    if let Some(l) = r.lateness {
        println!(
            "  ticks {}  lateness p50 {:.1} µs  p99 {:.1} µs  p99.9 {:.1} µs  max {:.0} µs  missed ticks {}  late commands {}",
            r.ticks, l.p50_us, l.p99_us, l.p999_us, l.max_us, l.missed_ticks, l.late_commands
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    if let Some(s) = arg("--echo-iox") {
        return echo_iox(&s);
    }
    if let Some(p) = arg("--echo-udp") {
        return echo_udp(p.parse()?);
    }
    let n: usize = arg("--round-trips")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(100_000);
    let rt_s: f64 = arg("--realtime-s")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(60.0);
    let fifo: Option<i32> = arg("--rt-priority").map(|s| s.parse()).transpose()?;
    if !args.iter().any(|a| a == "--skip-round-trips") {
        round_trips(n)?;
    }
    if !args.iter().any(|a| a == "--skip-throughput") {
        throughput()?;
    }
    if !args.iter().any(|a| a == "--skip-realtime") {
        let wakeup = match arg("--wakeup").as_deref() {
            Some("poll") => WakeUp::BusyPoll,
            _ => WakeUp::Event,
        };
        realtime(rt_s, fifo, wakeup)?;
    }
    Ok(())
}
