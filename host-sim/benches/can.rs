//! CAN benchmarks (issue 5), a `--bench`-style binary: `cargo bench -p maglev-host-sim --bench can`.
//!
//! 1. Lockstep throughput in ticks/s of a full run of `hil-configs/ems-mg.toml` (300 km/h,
//!    24 spans, plant included) through `inproc` and `can-loopback` (CAN FD and classic), best
//!    of 3 runs each, through the runner (`run_scenario`).
//! 2. The CAN path alone: one tick's sample → amplifier frames → firmware `CanNode` →
//!    `Controller::step` → command frames → assembled command, without the plant, per tick
//!    (median of 20 batches of 20 000 ticks), beside `inproc` (the controller alone).
//!
//! The vcan figures come from the guest test (`scripts/vcan-guest/run.sh` prints
//! `figure: … lockstep_ticks_per_s`): TCG emulation, for relative comparison only.
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Result, bail};
use maglev_host_sim::link::ControllerLink;
use maglev_host_sim::link::can_loopback::CanLoopback;
use maglev_host_sim::link::inproc::InprocLink;
use maglev_host_sim::runner::{LinkSpec, RunOptions, run_scenario};
use maglev_plant::Plant;

fn scenario_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("hil-configs")
        .join("ems-mg.toml")
}

fn throughput() -> Result<()> {
    println!(
        "== lockstep throughput, ems-mg.toml at 300 km/h, full run (24 spans), plant included"
    );
    let mut base = 0.0;
    for (label, link, sets) in [
        ("inproc", LinkSpec::Inproc, vec![]),
        (
            "can-loopback FD",
            LinkSpec::CanLoopback,
            vec!["can.fd=true".to_string()],
        ),
        (
            "can-loopback classic",
            LinkSpec::CanLoopback,
            vec!["can.fd=false".to_string()],
        ),
    ] {
        let scenario = maglev_host_sim::scenario::load(&scenario_path(), &sets)?;
        let o = RunOptions::new(link);
        let mut best = 0.0f64;
        let mut ticks = 0;
        for _ in 0..10 {
            let r = run_scenario(&scenario, &o)?;
            if let Some(e) = r.error {
                bail!("{label}: {e}");
            }
            ticks = r.ticks;
            best = best.max(r.ticks as f64 / r.wall_s);
        }
        if base == 0.0 {
            base = best;
        }
        println!(
            "  {label:<22} {best:>10.0} ticks/s (best of 10, {ticks} ticks)  {:>5.1} % of inproc",
            100.0 * best / base
        );
    }
    Ok(())
}

/// Median time per tick of `send` + `receive` on a fixed plant sample (no plant).
fn per_tick<L: ControllerLink>(mut link: L, sample: maglev_shared::SensorSample) -> Result<f64> {
    let mut s = sample;
    let mut per = Vec::new();
    for _ in 0..20 {
        let t0 = Instant::now();
        for _ in 0..20_000 {
            s.tick = s.tick.wrapping_add(1);
            link.send(&s)?;
            if link
                .receive(s.tick, Instant::now() + Duration::from_millis(10))?
                .is_none()
            {
                bail!("{}: no command for tick {}", link.name(), s.tick);
            }
        }
        per.push(t0.elapsed().as_secs_f64() / 20_000.0);
    }
    per.sort_by(|a, b| a.total_cmp(b));
    Ok(per[per.len() / 2])
}

fn link_only() -> Result<()> {
    println!("== the link alone, per tick (no plant; median of 20 × 20 000 ticks)");
    for fd in [true, false] {
        let sets = vec![format!("can.fd={fd}")];
        let scenario = maglev_host_sim::scenario::load(&scenario_path(), &sets)?;
        let plant = Plant::new(&scenario).map_err(|e| anyhow::anyhow!("{e}"))?;
        let sample = plant.sense();
        let inproc = per_tick(InprocLink::new(&scenario), sample)?;
        let can = per_tick(CanLoopback::new(&scenario, None)?, sample)?;
        println!(
            "  {:<8} inproc {:>7.3} µs/tick   can-loopback {:>7.3} µs/tick ({:.0} ticks/s; codec + node + assembler {:.3} µs)",
            if fd { "CAN FD" } else { "classic" },
            inproc * 1e6,
            can * 1e6,
            1.0 / can,
            (can - inproc) * 1e6
        );
    }
    Ok(())
}

fn main() -> Result<()> {
    // `cargo bench` passes `--bench`; nothing else is read.
    throughput()?;
    link_only()?;
    Ok(())
}
