//! `host-sim sweep`: one scenario over a range of speeds, in parallel, with a progress bar.
//! Writes `DIR/sweep.csv` (one row per speed: the `Metrics` figures as columns, appended as
//! each point finishes, sorted by speed at the end), the a_v,max–v (Fig. 11) and a_max–v
//! (Fig. 12) plots, `REPORT.md` and a self-contained `report.html` ([`report`]),
//! and `summary.json` last (`ok`, `failed` or `interrupted`, points done).
//! SIGINT/SIGTERM stop the queue: finished points stay in `sweep.csv`, and `--resume` runs only
//! the speeds it lacks.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use maglev_scenario::{Scenario, ValidScenario};

use crate::batch::{PointError, PointResult, default_jobs, run_many_with};
use crate::figures::{Reference, Series, line_chart};
use crate::output::outdir::OutDir;
use crate::output::{RunExit, Status};
use crate::runner::interrupt::Interrupt;

mod report;
mod summary;
mod table;

pub use summary::SweepSummary;
use table::append_row;
pub use table::{columns, curve, read_rows, row, write_csv, write_rows};

/// Arguments of `host-sim sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
    /// Speeds `start:stop:step` [km/h], e.g. `150:600:10`.
    #[arg(long, default_value = "150:600:10")]
    pub speeds: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Parallel runs (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Remove the files host-sim writes (sweep.csv, plots, summary.json) from a non-empty
    /// --out first; other files are left alone.
    #[arg(long)]
    pub force: bool,
    /// Keep the points already in DIR/sweep.csv and run only the missing speeds.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
}

/// The files a sweep writes.
pub const SWEEP_FILES: &[&str] = &[
    "sweep.csv",
    "a_v_max-v.png",
    "a_max-v.png",
    "REPORT.md",
    "report.html",
    "summary.json",
];

/// Parse `start:stop:step` into the list of values (inclusive of stop within 1e-9).
pub fn parse_speeds(s: &str) -> Result<Vec<f64>> {
    let bad = || {
        anyhow!(
            "--speeds `{s}`: expected start:stop:step in km/h with 0 < start <= stop and step > 0"
        )
    };
    let parts: Vec<&str> = s.split(':').collect();
    let v: Vec<f64> = match parts.len() {
        1 => vec![parts[0].trim().parse().map_err(|_| bad())?],
        3 => parts
            .iter()
            .map(|p| p.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad())?,
        _ => return Err(bad()),
    };
    if v.len() == 1 {
        if !(v[0].is_finite() && v[0] > 0.0) {
            return Err(bad());
        }
        return Ok(v);
    }
    let (a, b, st) = (v[0], v[1], v[2]);
    if !(a.is_finite() && b.is_finite() && st.is_finite() && a > 0.0 && b >= a && st > 0.0) {
        return Err(bad());
    }
    let n = ((b - a) / st + 1e-9).floor() as usize + 1;
    if n > 10_000 {
        bail!("--speeds `{s}`: {n} speeds, at most 10000");
    }
    Ok((0..n).map(|i| a + i as f64 * st).collect())
}

/// Speed sweep of `base`: one scenario per speed.
pub fn scenarios(base: &Scenario, speeds: &[f64]) -> Result<Vec<ValidScenario>> {
    speeds
        .iter()
        .map(|v| {
            let mut s = base.clone();
            s.speed_kmh = *v;
            Ok(s.validate()?)
        })
        .collect()
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let base = args.input.load()?;
    let speeds = parse_speeds(&args.speeds)?;
    let list = scenarios(&base, &speeds)?;
    let inputs = [args.input.scenario.as_path()];
    let out = if args.resume {
        OutDir::reuse(&args.out, SWEEP_FILES, &inputs)?
    } else {
        OutDir::prepare(&args.out, SWEEP_FILES, args.force, &inputs)?
    };
    let csv_path = out.path().join("sweep.csv");
    let mut rows: Vec<Vec<String>> = if args.resume && csv_path.exists() {
        read_rows(&csv_path)?
    } else {
        Vec::new()
    };
    rows.retain(|r| speeds.iter().any(|v| format!("{v}") == r[0]));
    rows.dedup_by(|a, b| a[0] == b[0]);
    let resumed = rows.len();
    write_rows(&out, &rows)?;
    let todo: Vec<usize> = (0..speeds.len())
        .filter(|&i| !rows.iter().any(|r| r[0] == format!("{}", speeds[i])))
        .collect();
    let todo_list: Vec<ValidScenario> = todo.iter().map(|&i| list[i].clone()).collect();
    let interrupt = Interrupt::install()?;
    let jobs = args.jobs.unwrap_or_else(default_jobs).max(1);
    let start = std::time::Instant::now();
    let mut file = std::fs::OpenOptions::new()
        .append(true)
        .open(&csv_path)
        .with_context(|| format!("cannot append to `{}`", csv_path.display()))?;
    let mut new_rows: Vec<Vec<String>> = Vec::new();
    let mut append_error: Option<anyhow::Error> = None;
    let mut done = |i: usize, r: &Result<PointResult, PointError>| {
        if r.as_ref().is_ok_and(|p| p.interrupted) {
            return;
        }
        let line = row(speeds[todo[i]], r);
        if let Err(e) = append_row(&mut file, &line)
            && append_error.is_none()
        {
            append_error = Some(e);
        }
        new_rows.push(line);
    };
    run_many_with(
        &todo_list,
        jobs,
        &format!("sweep {}", base.name),
        &interrupt.flag(),
        &mut done,
    );
    drop(file);
    if let Some(e) = append_error {
        return Err(e.context(format!("cannot append to `{}`", csv_path.display())));
    }
    rows.extend(new_rows);
    rows.sort_by(|a, b| {
        let v = |r: &Vec<String>| r[0].parse::<f64>().unwrap_or(f64::NAN);
        v(a).total_cmp(&v(b))
    });
    write_rows(&out, &rows)?;
    let plots = sweep_plots(&out, &base, &rows);
    let failed = rows
        .iter()
        .filter(|r| r.last().is_some_and(|e| !e.is_empty()))
        .count();
    let interrupted = interrupt.raised() && rows.len() < speeds.len();
    let summary = SweepSummary {
        status: if interrupted {
            Status::Interrupted
        } else if failed > 0 || rows.len() < speeds.len() {
            Status::Failed
        } else {
            Status::Ok
        },
        scenario: base.name.to_string(),
        points_planned: speeds.len() as u64,
        points_done: rows.len() as u64,
        points_failed: failed as u64,
        points_resumed: resumed as u64,
        wall_s: start.elapsed().as_secs_f64(),
    };
    if plots.is_ok() {
        let report = report::build(&base, &speeds, &rows, &summary);
        crate::report::write(&report, out.path(), "REPORT.md")?;
    }
    let json = serde_json::to_string_pretty(&summary)? + "\n";
    out.write_atomic("summary.json", json.as_bytes())?;
    plots?;
    println!(
        "sweep {}: {}/{} speeds ({} resumed) in {:.1} s on {} jobs, {} failed; wrote {}, a_v_max-v.png, a_max-v.png, REPORT.md, report.html, summary.json",
        base.name,
        rows.len(),
        speeds.len(),
        resumed,
        summary.wall_s,
        jobs,
        failed,
        csv_path.display()
    );
    if interrupted {
        return Err(RunExit::Interrupted {
            done: rows.len() as u64,
            planned: speeds.len() as u64,
            unit: "points",
            dir: args.out.display().to_string(),
        }
        .into());
    }
    if failed > 0 {
        bail!(
            "{failed} of {} runs failed (see the error column of {})",
            speeds.len(),
            csv_path.display()
        );
    }
    Ok(())
}

/// The a_v,max–v (Fig. 11) and a_max–v (Fig. 12) plots of the rows.
fn sweep_plots(out: &OutDir, base: &Scenario, rows: &[Vec<String>]) -> Result<()> {
    let comfort = Reference {
        label: "0.05 g ride comfort".into(),
        y: 0.05 * 9.81,
    };
    let draw = |name: &str, f: &dyn Fn(&Path) -> Result<()>| -> Result<()> {
        let partial = out.partial_path(name);
        let _ = std::fs::remove_file(&partial);
        f(&partial)?;
        out.commit(&partial, name)?;
        Ok(())
    };
    draw("a_v_max-v.png", &|p| {
        Ok(line_chart(
            p,
            &format!("{}: a_v,max against speed (Eq. 31, cf. Fig. 11)", base.name),
            "v [km/h]",
            "a_v,max [m/s²]",
            &[Series::new(base.name.as_str(), curve(rows, "a_v_max_mps2"))],
            Some(&comfort),
        )?)
    })?;
    draw("a_max-v.png", &|p| {
        Ok(line_chart(
            p,
            &format!(
                "{}: largest mid-span acceleration against speed (cf. Fig. 12)",
                base.name
            ),
            "v [km/h]",
            "a_max [m/s²]",
            &[
                Series::new("all modes", curve(rows, "a_mid_max_mps2")),
                Series::new("modes <= 100 Hz", curve(rows, "a_mid_max_le100hz_mps2")),
            ],
            None,
        )?)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_ranges() {
        let v = parse_speeds("150:600:10").unwrap();
        assert_eq!(v.len(), 46);
        assert_eq!(v[45], 600.0);
        assert_eq!(parse_speeds("300").unwrap(), vec![300.0]);
        for bad in ["600:150:10", "150:600:0", "x", "0:10:1", "1:2:3:4"] {
            assert!(parse_speeds(bad).is_err(), "{bad}");
        }
    }
}
