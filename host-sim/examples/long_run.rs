//! A long in-process run with no outputs, for measuring resident memory against run length
//! (issue 12 "Done when": a 10⁵ s run keeps RSS under 200 MB). Usage:
//! `long_run SCENARIO [--set key=value …]`; prints the ticks run and the peak RSS (VmHWM).
//! Measure with `/usr/bin/time -v target/…/examples/long_run hil-configs/ems-mg.toml --set
//! wind.enabled=false --set guideway.spans=2 --set sim.duration_s=1e5`.

use maglev_host_sim::runner::{LinkSpec, RunOptions, TickRecord, TickSink, run_scenario_into};
use maglev_plant::{Recording, Retention};

/// Counts ticks, keeps nothing.
struct Count(u64);

impl TickSink for Count {
    fn start(&mut self, _recording: &Recording) -> Result<(), maglev_host_sim::runner::SinkError> {
        Ok(())
    }
    fn tick(
        &mut self,
        _row: &[f64],
        _record: &TickRecord,
    ) -> Result<(), maglev_host_sim::runner::SinkError> {
        self.0 += 1;
        Ok(())
    }
}

/// Peak resident set size of this process [kB] (Linux `VmHWM`), 0 elsewhere.
fn peak_rss_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: long_run SCENARIO [--set key=value …]"))?;
    let mut sets = Vec::new();
    while let Some(a) = args.next() {
        match (a.as_str(), args.next()) {
            ("--set", Some(kv)) => sets.push(kv),
            _ => anyhow::bail!("unexpected argument `{a}`"),
        }
    }
    let scenario = maglev_host_sim::scenario::load(std::path::Path::new(&path), &sets)?;
    let mut sink = Count(0);
    let r = run_scenario_into(
        &scenario,
        &RunOptions::new(LinkSpec::Inproc),
        Retention::LastRow,
        &mut sink,
    )?;
    if let Some(e) = r.error {
        anyhow::bail!("the run failed at tick {}: {e}", r.ticks);
    }
    println!(
        "long_run: {} ticks ({} s simulated), peak RSS {} kB",
        sink.0,
        scenario.duration_s(),
        peak_rss_kb()
    );
    Ok(())
}
