//! `host-sim bound SCENARIO [--set …] --out DIR`: run the scenario in process, take the track
//! under the magnets from its recording, and compute the best gap half-band vs a_v,max any
//! rigid-car law could reach with perfect preview ([`crate::bound`]). Writes `bound.csv`,
//! `bound.json` and `bound.png` (the curve with the run's own point) and prints the curve.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use maglev_scenario::Scenario;

use crate::bound::{self, BoundOptions, BoundReport};
use crate::figures::{self, Series};
use crate::runner::{LinkSpec, RunOptions, run_scenario};

/// Arguments of `host-sim bound`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Solve on every N-th tick (1 = the control period).
    #[arg(long, default_value_t = 1)]
    pub step_ticks: usize,
    /// Leave the car's initial state free (default: it starts at rest, as every run does).
    #[arg(long)]
    pub free_start: bool,
    /// a_v,max values of the curve [m/s²], comma separated (default: 0.02 … 2).
    #[arg(long, value_delimiter = ',')]
    pub accels: Vec<f64>,
    /// Also report the smallest a_v,max that keeps every gap within h0 ± this [mm].
    #[arg(long, default_value_t = 5.0)]
    pub band_mm: f64,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    if args.step_ticks == 0 {
        bail!("--step-ticks must be ≥ 1");
    }
    let scenario = args.input.load()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let accels = if args.accels.is_empty() {
        bound::DEFAULT_ACCELS_MPS2.to_vec()
    } else {
        args.accels.clone()
    };
    let opts = BoundOptions {
        step_ticks: args.step_ticks,
        start_at_rest: !args.free_start,
    };
    eprintln!(
        "host-sim bound: running {} at {} km/h …",
        scenario.name.as_str(),
        scenario.speed_kmh
    );
    let r = run_scenario(&scenario, &RunOptions::new(LinkSpec::Inproc))?;
    if let Some(e) = &r.error {
        eprintln!(
            "host-sim bound: the run failed ({e}); using the {} ticks recorded",
            r.ticks
        );
    }
    let rec = r.plant.recording();
    let h0 = scenario.magnets.nominal_gap_m;
    let d: Vec<f64> = scenario.vehicle.magnet_positions_m.to_vec();
    let period = scenario.sim.control_period_s;
    eprintln!(
        "host-sim bound: solving {} LPs on {} ticks …",
        accels.len() + 2,
        rec.len()
    );
    let report = bound::analyse(rec, h0, &d, period, &accels, opts)?;
    let track = bound::Track::from_recording(rec, h0, &d, period)?;
    let at_band = bound::min_accel(&track, args.band_mm * 1e-3, opts).ok();
    print_report(&scenario, &report, args.band_mm, at_band);
    write_csv(&args.out.join("bound.csv"), &report, at_band)?;
    write_json(
        &args.out.join("bound.json"),
        &scenario,
        &report,
        args.band_mm,
        at_band,
    )?;
    plot(&args.out.join("bound.png"), &scenario, &report)?;
    eprintln!(
        "host-sim bound: wrote bound.csv, bound.json, bound.png in {}",
        args.out.display()
    );
    Ok(())
}

fn print_report(s: &Scenario, r: &BoundReport, band_mm: f64, at_band: Option<bound::BoundPoint>) {
    println!(
        "bound: {} at {} km/h, U = {} m/s{}, step {} ms, {}",
        s.name.as_str(),
        s.speed_kmh,
        s.wind.mean_speed_mps,
        if s.wind.enabled { "" } else { " (wind off)" },
        r.step_s * 1e3,
        if r.start_at_rest {
            "from rest"
        } else {
            "free start"
        }
    );
    println!("{:>16} {:>16}", "a_v,max [m/s²]", "half-band [mm]");
    for p in &r.curve {
        println!("{:>16.3} {:>16.3}", p.a_v_max_mps2, p.half_band_m * 1e3);
    }
    if let Some(p) = at_band {
        println!("±{band_mm} mm needs a_v,max ≥ {:.3} m/s²", p.a_v_max_mps2);
    }
    match (r.at_run_accel, r.band_ratio) {
        (Some(b), Some(ratio)) => println!(
            "run: ±{:.3} mm at a_v,max {:.3} m/s²; the bound at that a_v,max: ±{:.3} mm (run / bound = {ratio:.2})",
            r.run.half_band_m * 1e3,
            r.run.a_v_max_mps2,
            b.half_band_m * 1e3
        ),
        _ => println!(
            "run: ±{:.3} mm at a_v,max {:.3} m/s²",
            r.run.half_band_m * 1e3,
            r.run.a_v_max_mps2
        ),
    }
}

fn write_csv(path: &Path, r: &BoundReport, at_band: Option<bound::BoundPoint>) -> Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot write `{}`", path.display()))?;
    w.write_record(["kind", "a_v_max_mps2", "half_band_m"])?;
    let mut row = |kind: &str, p: &bound::BoundPoint| {
        w.write_record([
            kind.to_string(),
            format!("{:.6e}", p.a_v_max_mps2),
            format!("{:.6e}", p.half_band_m),
        ])
    };
    for p in &r.curve {
        row("bound", p)?;
    }
    if let Some(p) = &r.at_run_accel {
        row("bound_at_run_accel", p)?;
    }
    if let Some(p) = &at_band {
        row("bound_at_band", p)?;
    }
    row("run", &r.run)?;
    w.flush()?;
    Ok(())
}

fn write_json(
    path: &Path,
    s: &Scenario,
    r: &BoundReport,
    band_mm: f64,
    at_band: Option<bound::BoundPoint>,
) -> Result<()> {
    let v = serde_json::json!({
        "scenario": s.name.as_str(),
        "speed_kmh": s.speed_kmh,
        "wind_mean_speed_mps": if s.wind.enabled { s.wind.mean_speed_mps } else { 0.0 },
        "seed": s.seed,
        "nominal_gap_m": s.magnets.nominal_gap_m,
        "report": r,
        "band_mm": band_mm,
        "bound_at_band": at_band,
    });
    std::fs::write(path, serde_json::to_string_pretty(&v)?)
        .with_context(|| format!("cannot write `{}`", path.display()))
}

fn plot(path: &Path, s: &Scenario, r: &BoundReport) -> Result<()> {
    let curve: Vec<(f64, f64)> = r
        .curve
        .iter()
        .map(|p| (p.a_v_max_mps2, p.half_band_m * 1e3))
        .collect();
    let top = curve.iter().fold(0.0f64, |m, p| m.max(p.1));
    let run = (r.run.a_v_max_mps2, r.run.half_band_m * 1e3);
    let mut series = vec![Series::new("bound (rigid car, perfect preview)", curve)];
    let mut title = format!(
        "{} {} km/h: gap half-band vs a_v,max",
        s.name.as_str(),
        s.speed_kmh
    );
    // a run far off the curve would squash it: name it in the title instead
    let a_top = r.curve.iter().fold(0.0f64, |m, p| m.max(p.a_v_max_mps2));
    if run.1 <= 4.0 * top.max(1e-3) && run.0 <= 2.0 * a_top.max(1e-3) {
        series.push(Series::new(
            format!("this run ({:.2} m/s², ±{:.2} mm)", run.0, run.1),
            vec![run],
        ));
    } else {
        title.push_str(&format!(
            " (run off chart: {:.2} m/s², ±{:.1} mm)",
            run.0, run.1
        ));
    }
    Ok(figures::line_chart(
        path,
        &title,
        "a_v,max [m/s²]",
        "half-band [mm]",
        &series,
        None,
    )?)
}
