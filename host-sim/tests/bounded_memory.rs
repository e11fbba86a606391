//! Bounded memory (issue 12 "Done when"): a run's resident memory does not grow with its
//! length. Two in-process runs of one scenario (wind off, two spans, no outputs kept), the
//! second ten times longer; the process's peak RSS may grow only by a few MB between them —
//! a per-tick or per-metre store (e.g. the irregularity grid, 8 bytes a centimetre: ~8 MB more for
//! the longer run at 300 km/h) would exceed it. Its own test binary, one test: nothing else
//! allocates in the process meanwhile. No timing is asserted.

use std::path::PathBuf;

use maglev_host_sim::runner::{DiscardSink, LinkSpec, RunOptions, run_scenario_into};
use maglev_plant::Retention;

/// Peak resident set size [kB] (`VmHWM`).
fn peak_rss_kb() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").expect("Linux /proc");
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM in /proc/self/status")
}

fn run(duration_s: f64) -> u64 {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs/ems-mg.toml");
    let sets = [
        "wind.enabled=false".to_string(),
        "guideway.spans=2".to_string(),
        format!("sim.duration_s={duration_s}"),
    ];
    let s = maglev_host_sim::scenario::load(&path, &sets).expect("scenario");
    let r = run_scenario_into(
        &s,
        &RunOptions::new(LinkSpec::Inproc),
        Retention::LastRow,
        &mut DiscardSink,
    )
    .expect("run starts");
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.ticks, (duration_s * 1000.0).round() as u64);
    peak_rss_kb()
}

#[test]
fn peak_rss_does_not_grow_with_run_length() {
    let short = run(8.0);
    let long = run(120.0);
    let growth_kb = long.saturating_sub(short);
    eprintln!("peak RSS: 8 s {short} kB, 120 s {long} kB (+{growth_kb} kB for 112 000 ticks)");
    assert!(
        growth_kb < 4 * 1024,
        "peak RSS grew by {growth_kb} kB from an 8 s to a 120 s run ({short} → {long} kB)"
    );
}
