//! The real `run` path, end to end (issue 16): `runner::run_scenario` in lockstep through the
//! `inproc` link for EMS-MG, EDS-MG and TR06 with wind, irregularity and recording on, as
//! `host-sim run` does it. A `--bench`-style binary (`harness = false`):
//!
//! ```text
//! cargo bench -p maglev-host-sim --bench run_path -- [--reps N] [--only ems-mg] [--streamed-only]
//!     [--end-to-end]
//! ```
//!
//! `--end-to-end` runs what `host-sim run` runs, files included: the streamed run into the
//! [`Streamer`] (writer thread: `timeseries.csv`, `samples.mcap`, fsyncs), then
//! `output::commit_run` (renames, the PNG plots, `summary.json`), into a scratch directory under
//! the system's temporary directory, and prints the medians of: the wall from the run's start to
//! complete data files (ticks per second and × real time, without plots), the same with plots
//! and summary, and the breakdown: tick loop thread CPU, writer thread CPU (of which the final
//! flushes and syncs), the fsyncs' wall, the wait for the writer after the last tick, and the
//! plots + summary (wall and CPU).
//!
//! Prints per scenario the median over N runs of the tick loop's wall time (the figure the
//! summary reports), as ticks per second and as a multiple of real time, and a breakdown of one
//! tick from a replica of the runner's loop timed phase by phase (sense, link + controller,
//! apply, plant advance, bookkeeping), plus the wind and irregularity lookups on the car's path
//! timed alone (the plant now samples them once per plant step, inside `advance`).
//! `--streamed-only` runs only the streamed run (a profile or an instruction count of the path
//! `host-sim run` takes). Medians, not means: the machine is shared. Also prints the plant's corrector iteration
//! counts, and a digest of every recorded value's bits and of every command, so an
//! optimisation that claims to keep the numbers bit for bit can be checked against a run of
//! the code before it.

use std::path::PathBuf;
use std::time::Instant;

use maglev_host_sim::campaign::cpu::thread_cpu_s;
use maglev_host_sim::link::inproc;
use maglev_host_sim::output::outdir::OutDir;
use maglev_host_sim::output::stream::Streamer;
use maglev_host_sim::runner::{
    LinkSpec, RunOptions, SinkError, TickRecord, TickSink, run_scenario, run_scenario_into,
};
use maglev_plant::{Plant, Recording, Retention};
use maglev_scenario::{Scenario, ValidScenario};
use maglev_wind::{Aerodynamics, WindField};

fn config(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("hil-configs")
        .join(format!("{name}.toml"))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Minor page faults of the calling thread so far (first touches of fresh memory: the kernel
/// time they take is in the wall and CPU times, not in an instruction count).
fn thread_minor_faults() -> i64 {
    // SAFETY: an all-zero rusage is a valid value to be overwritten.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: a valid `who` and a valid pointer to a rusage.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    if rc != 0 {
        return -1;
    }
    ru.ru_minflt
}

/// The sink of a streamed run that keeps nothing (what `host-sim run` hands to its writer
/// thread, minus the hand-over); notes the thread CPU time when the tick loop starts.
struct Discard {
    acc: u64,
    cpu_start_s: f64,
}

impl TickSink for Discard {
    fn start(&mut self, _recording: &Recording) -> Result<(), SinkError> {
        self.cpu_start_s = thread_cpu_s();
        Ok(())
    }
    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.acc = self
            .acc
            .wrapping_add(row.len() as u64 + record.sample.tick as u64);
        Ok(())
    }
}

/// Phase times of one replica run [ns per tick]: sense, link + controller, apply, advance, rest,
/// and the tick loop's thread CPU time [ns per tick].
fn replica(s: &ValidScenario) -> anyhow::Result<[f64; 6]> {
    let mut plant = Plant::new(s).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut link = inproc::open(s);
    let n = plant.total_ticks() as usize;
    let mut records: Vec<TickRecord> = Vec::with_capacity(n);
    let mut acc = [0u128; 5];
    let deadline = Instant::now() + std::time::Duration::from_secs(3600);
    let cpu0 = thread_cpu_s();
    let mut t_prev = Instant::now();
    for tick in 0..n {
        let t0 = Instant::now();
        acc[4] += (t0 - t_prev).as_nanos();
        let sample = plant.sense();
        let t1 = Instant::now();
        link.send(&sample)?;
        let command = link
            .receive(sample.tick, deadline)?
            .ok_or_else(|| anyhow::anyhow!("no command at tick {tick}"))?;
        let t2 = Instant::now();
        plant.apply(&command);
        let t3 = Instant::now();
        let r = plant.advance().map_err(|e| anyhow::anyhow!("{e}"))?;
        let t4 = Instant::now();
        records.push(TickRecord {
            sample,
            command,
            lateness_ns: 0,
            command_late: false,
        });
        acc[0] += (t1 - t0).as_nanos();
        acc[1] += (t2 - t1).as_nanos();
        acc[2] += (t3 - t2).as_nanos();
        acc[3] += (t4 - t3).as_nanos();
        t_prev = t4;
        if r.stop || r.finished {
            break;
        }
    }
    let cpu_ns = (thread_cpu_s() - cpu0) * 1e9;
    std::hint::black_box(&records);
    let ticks = records.len().max(1) as f64;
    let p = acc.map(|a| a as f64 / ticks);
    Ok([p[0], p[1], p[2], p[3], p[4], cpu_ns / ticks])
}

/// The wind (field + relative speed) and irregularity (K magnets) lookups along the run's
/// path, once per tick, timed alone [ns per tick].
fn lookups(s: &Scenario, plant: &Plant) -> anyhow::Result<(f64, f64)> {
    let n = plant.total_ticks();
    let v = s.speed_mps();
    let dt = s.sim.control_period_s;
    let (l, a) = (s.vehicle.length_m, s.guideway.approach_length_m);
    let wind_ns = if s.wind.enabled {
        let field = WindField::generate(&s.wind, s.duration_s(), s.seed)?;
        let aero = Aerodynamics::new(&s.wind, &s.vehicle, s.guideway.span_length_m)?;
        let t = Instant::now();
        let mut acc = 0.0;
        for k in 0..n {
            let t1 = (k + 1) as f64 * dt;
            let w = field.at(v * t1 - l / 2.0 - a, t1);
            acc += aero.relative_speed_mps(v, v * t1, w);
        }
        std::hint::black_box(acc);
        t.elapsed().as_nanos() as f64 / n as f64
    } else {
        0.0
    };
    let irr = plant.irregularity();
    let d: Vec<f64> = s.vehicle.magnet_positions_m.to_vec();
    let t = Instant::now();
    let mut acc = 0.0;
    for k in 0..n {
        let t1 = (k + 1) as f64 * dt;
        for di in &d {
            acc += irr.at(v * t1 - l / 2.0 + di);
        }
    }
    std::hint::black_box(acc);
    Ok((wind_ns, t.elapsed().as_nanos() as f64 / n as f64))
}

/// FNV-1a over 64-bit words.
fn fnv(hash: u64, word: u64) -> u64 {
    let mut h = hash;
    for b in word.to_le_bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Digest of a run: every recorded value's bits, column by column, and every command's
/// voltages (the controller's view of the same plant).
fn digest(r: &maglev_host_sim::runner::RunResult) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325;
    for col in r.plant.recording().columns() {
        for v in col {
            h = fnv(h, v.to_bits());
        }
    }
    for rec in &r.records {
        for v in rec.command.voltage_v.iter() {
            h = fnv(h, v.to_bits() as u64);
        }
    }
    h
}

/// Corrector iterations per plant step over the run: mean, max and a histogram (1..=8+).
fn iterations(r: &maglev_host_sim::runner::RunResult) -> String {
    let it = r.plant.recording().column("iterations").unwrap_or(&[]);
    let it = it.get(1..).unwrap_or(&[]);
    let mut hist = [0usize; 8];
    for v in it {
        hist[(*v as usize).clamp(1, 8) - 1] += 1;
    }
    let mean = it.iter().sum::<f64>() / it.len().max(1) as f64;
    let max = it.iter().copied().fold(0.0, f64::max);
    format!("mean {mean:.3}, max {max}, histogram 1..8+ {hist:?}")
}

fn bench(name: &str, reps: usize, streamed_only: bool) -> anyhow::Result<()> {
    let sets = ["wind.enabled=true", "irregularity.enabled=true"].map(String::from);
    let s = maglev_host_sim::scenario::load(&config(name), &sets)?;
    let opts = RunOptions::new(LinkSpec::Inproc);
    if streamed_only {
        println!("{name}");
        let sim_s = s.tick_count() as f64 * s.sim.control_period_s;
        return streamed(&s, &opts, reps, sim_s);
    }
    let mut walls = Vec::with_capacity(reps);
    let mut cpus = Vec::with_capacity(reps);
    let mut ticks = 0;
    let mut check = (0, String::new());
    let mut faults = Vec::with_capacity(reps);
    for rep in 0..reps {
        let cpu0 = thread_cpu_s();
        let f0 = thread_minor_faults();
        let r = run_scenario(&s, &opts)?;
        cpus.push(thread_cpu_s() - cpu0);
        faults.push((thread_minor_faults() - f0) as f64);
        if let Some(e) = &r.error {
            anyhow::bail!("{name}: {e}");
        }
        ticks = r.ticks;
        walls.push(r.wall_s);
        if rep == 0 {
            check = (digest(&r), iterations(&r));
        }
    }
    let wall = median(walls.clone());
    let lo = walls.iter().copied().fold(f64::INFINITY, f64::min);
    let sim_s = ticks as f64 * s.sim.control_period_s;
    println!(
        "{name:<7} {ticks:>6} ticks  median {:>7.2} ms (min {:>6.2})  {:>9.0} ticks/s  {:>6.0}x real time  {:>5.2} us/tick",
        wall * 1e3,
        lo * 1e3,
        ticks as f64 / wall,
        sim_s / wall,
        wall / ticks as f64 * 1e6
    );
    println!(
        "        CPU of the whole call (plant set-up + tick loop): median {:.2} ms, {:.0} minor page faults",
        median(cpus) * 1e3,
        median(faults)
    );
    streamed(&s, &opts, reps, sim_s)?;
    println!(
        "        corrector iterations per step: {}; digest of the recording and commands {:016x}",
        check.1, check.0
    );
    phases(&s, reps)
}

/// The streamed run (`Retention::LastRow`, rows to a sink that keeps nothing): wall, CPU of
/// the call and the tick loop's thread CPU per tick, medians over `reps` runs.
fn streamed(s: &ValidScenario, opts: &RunOptions, reps: usize, sim_s: f64) -> anyhow::Result<()> {
    let mut ticks = 0;
    let (mut walls, mut cpus, mut faults, mut loops) = (vec![], vec![], vec![], vec![]);
    for _ in 0..reps {
        let mut sink = Discard {
            acc: 0,
            cpu_start_s: f64::NAN,
        };
        let cpu0 = thread_cpu_s();
        let f0 = thread_minor_faults();
        let r = run_scenario_into(s, opts, Retention::LastRow, &mut sink)?;
        ticks = r.ticks;
        let cpu1 = thread_cpu_s();
        cpus.push(cpu1 - cpu0);
        loops.push((cpu1 - sink.cpu_start_s) / r.ticks.max(1) as f64);
        faults.push((thread_minor_faults() - f0) as f64);
        walls.push(r.wall_s);
        std::hint::black_box(sink.acc);
    }
    let wall = median(walls);
    let loop_s = median(loops);
    println!(
        "        streamed (Retention::LastRow, rows to a sink, as `host-sim run` without its writer): \
         median {:.2} ms, {:.0} ticks/s, {:.0}x real time; CPU of the whole call {:.2} ms, {:.0} minor page faults; \
         tick loop thread CPU {:.0} ns/tick ({:.0}x real time on CPU time)",
        wall * 1e3,
        ticks as f64 / wall,
        sim_s / wall,
        median(cpus) * 1e3,
        median(faults),
        loop_s * 1e9,
        s.sim.control_period_s / loop_s
    );
    Ok(())
}

/// One `host-sim run`, files included (see the module doc): [wall to complete data files,
/// wall with plots and summary, tick loop thread CPU, writer CPU, writer finish CPU, fsync
/// wall, wait for the writer, plots + summary wall, plots + summary CPU] in seconds, and ticks.
fn one_with_files(s: &ValidScenario, dir: &std::path::Path) -> anyhow::Result<([f64; 9], u64)> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir)?;
    let out = OutDir::existing(dir)?;
    let opts = RunOptions::new(LinkSpec::Inproc);
    let t0 = Instant::now();
    let mut streamer = Streamer::new(&out, s.sim.control_period_s, false)
        .with_scenario(maglev_host_sim::scenario::to_toml(s)?);
    let mut mark = Discard {
        acc: 0,
        cpu_start_s: f64::NAN,
    };
    let r = {
        let mut both = Tee {
            a: &mut mark,
            b: &mut streamer,
        };
        run_scenario_into(s, &opts, Retention::LastRow, &mut both)?
    };
    let loop_cpu_s = thread_cpu_s() - mark.cpu_start_s;
    if let Some(e) = &r.error {
        anyhow::bail!("{e}");
    }
    let t1 = Instant::now();
    let streamed = streamer.finish()?;
    let t2 = Instant::now();
    let times = streamed.times;
    let cpu2 = thread_cpu_s();
    maglev_host_sim::output::commit_run(&out, s, &r, streamed, &[], None)?;
    let t3 = Instant::now();
    let plots_cpu_s = thread_cpu_s() - cpu2;
    let _ = std::fs::remove_dir_all(dir);
    Ok((
        [
            (t2 - t0).as_secs_f64(),
            (t3 - t0).as_secs_f64(),
            loop_cpu_s,
            times.cpu_s,
            times.finish_cpu_s,
            times.fsync_wall_s,
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            plots_cpu_s,
        ],
        r.ticks,
    ))
}

/// Two sinks in one: the first only notes when the tick loop starts.
struct Tee<'a> {
    a: &'a mut Discard,
    b: &'a mut Streamer,
}

impl TickSink for Tee<'_> {
    fn start(&mut self, recording: &Recording) -> Result<(), SinkError> {
        self.b.start(recording)?;
        self.a.start(recording)
    }
    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.b.tick(row, record)
    }
    fn link_stats_every(&self) -> u64 {
        self.b.link_stats_every()
    }
    fn link_stats(
        &mut self,
        record: &TickRecord,
        stats: &maglev_host_sim::link::LinkStats,
    ) -> Result<(), SinkError> {
        self.b.link_stats(record, stats)
    }
    fn parameter_change(
        &mut self,
        tick: u64,
        c: &maglev_host_sim::live::params::ParamChange,
    ) -> Result<(), SinkError> {
        self.b.parameter_change(tick, c)
    }
}

/// `--end-to-end`: medians of [`one_with_files`] over `reps` runs.
fn with_files(name: &str, reps: usize) -> anyhow::Result<()> {
    let sets = ["wind.enabled=true", "irregularity.enabled=true"].map(String::from);
    let s = maglev_host_sim::scenario::load(&config(name), &sets)?;
    let dir = std::env::temp_dir().join(format!("run_path-{}-{name}", std::process::id()));
    let mut all: Vec<[f64; 9]> = Vec::new();
    let mut ticks = 0;
    for _ in 0..reps.max(1) {
        let (v, n) = one_with_files(&s, &dir)?;
        all.push(v);
        ticks = n;
    }
    let m: Vec<f64> = (0..9)
        .map(|i| median(all.iter().map(|p| p[i]).collect()))
        .collect();
    let sim_s = ticks as f64 * s.sim.control_period_s;
    println!(
        "{name:<7} {ticks:>6} ticks, files included ({} runs): to complete data files median {:.2} ms, \
         {:.0} ticks/s, {:.0}x real time; with plots + summary {:.2} ms, {:.0}x real time",
        all.len(),
        m[0] * 1e3,
        ticks as f64 / m[0],
        sim_s / m[0],
        m[1] * 1e3,
        sim_s / m[1]
    );
    println!(
        "        breakdown (medians): tick loop thread CPU {:.2} ms ({:.0} ns/tick) | writer thread CPU \
         {:.2} ms (final flushes + syncs {:.2} ms; fsync wall {:.2} ms) | wait for the writer after \
         the last tick {:.2} ms | plots + summary {:.2} ms wall, {:.2} ms CPU",
        m[2] * 1e3,
        m[2] / ticks.max(1) as f64 * 1e9,
        m[3] * 1e3,
        m[4] * 1e3,
        m[5] * 1e3,
        m[6] * 1e3,
        m[7] * 1e3,
        m[8] * 1e3
    );
    Ok(())
}

/// The replica's per-phase times and the lookups timed alone.
fn phases(s: &ValidScenario, reps: usize) -> anyhow::Result<()> {
    let mut phases: Vec<[f64; 6]> = Vec::new();
    for _ in 0..reps.clamp(1, 7) {
        phases.push(replica(&s)?);
    }
    let m: Vec<f64> = (0..6)
        .map(|i| median(phases.iter().map(|p| p[i]).collect()))
        .collect();
    let plant = Plant::new(&s).map_err(|e| anyhow::anyhow!("{e}"))?;
    let (wind_ns, irr_ns) = lookups(&s, &plant)?;
    println!(
        "        per tick [ns]: sense {:.0} | link+controller {:.0} | apply {:.0} | plant advance {:.0} \
         (incl. recording) | loop bookkeeping + timers {:.0}; tick loop thread CPU {:.0} ns/tick \
         ({:.0}x real time on CPU time)",
        m[0],
        m[1],
        m[2],
        m[3],
        m[4],
        m[5],
        s.sim.control_period_s * 1e9 / m[5]
    );
    println!(
        "        alone [ns/tick]: wind field + U_r lookup {wind_ns:.0}, irregularity x{} magnets {irr_ns:.0}",
        s.magnet_count()
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let mut reps = 15;
    let mut only: Option<String> = None;
    let mut streamed_only = false;
    let mut end_to_end = false;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--reps" => {
                reps = args.get(i + 1).and_then(|v| v.parse().ok()).unwrap_or(reps);
                i += 1;
            }
            "--streamed-only" => streamed_only = true,
            "--end-to-end" => end_to_end = true,
            "--only" => {
                only = args.get(i + 1).cloned();
                i += 1;
            }
            _ => {}
        }
        i += 1;
    }
    println!("run path (lockstep, inproc, wind + irregularity + recording on), {reps} runs each");
    for name in ["ems-mg", "eds-mg", "tr06"] {
        if only.as_deref().is_none_or(|o| o == name) {
            if end_to_end {
                with_files(name, reps)?;
            } else {
                bench(name, reps, streamed_only)?;
            }
        }
    }
    Ok(())
}
