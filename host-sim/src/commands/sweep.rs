//! `host-sim sweep`: one scenario over a range of speeds, in parallel, with a progress bar.
//! Writes `DIR/sweep.csv` (one row per speed, the summary fields as columns) and the
//! a_v,max–v (Fig. 11) and a_max–v (Fig. 12) plots.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use maglev_shared::config::Scenario;

use crate::batch::{PointResult, default_jobs, run_many};
use crate::figures::{Reference, Series, line_chart};

/// Arguments of `host-sim sweep`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario TOML.
    pub scenario: PathBuf,
    /// Speeds `start:stop:step` [km/h], e.g. `150:600:10`.
    #[arg(long, default_value = "150:600:10")]
    pub speeds: String,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Override a scenario field by its TOML path (repeatable).
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Parallel runs (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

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

/// The CSV header of a sweep.
pub const COLUMNS: &[&str] = &[
    "speed_kmh",
    "a_v_max_mps2",
    "a_mid_max_mps2",
    "a_mid_max_le100hz_mps2",
    "a_car_mid_max_mps2",
    "mid_disp_max_m",
    "gap_min_m",
    "gap_max_m",
    "g_max_over_f0",
    "events",
    "contact",
    "ticks",
    "wall_s",
    "error",
];

/// One CSV row for a run.
pub fn row(speed_kmh: f64, r: &Result<PointResult>) -> Vec<String> {
    match r {
        Ok(p) => {
            let m = &p.metrics;
            let contact = m.contact();
            vec![
                format!("{speed_kmh}"),
                format!("{:.6e}", m.a_v_max_mps2),
                format!("{:.6e}", m.a_mid_max_mps2),
                format!("{:.6e}", m.a_mid_max_le100hz_mps2),
                format!("{:.6e}", m.a_mid_max_midpoint_mps2),
                format!("{:.6e}", m.mid_disp_max_m),
                format!("{:.6e}", m.gap_min_m),
                format!("{:.6e}", m.gap_max_m),
                format!("{:.6e}", m.g_max_over_f0),
                format!("{}", m.events.len()),
                format!("{contact}"),
                format!("{}", m.ticks),
                format!("{:.3}", p.wall_s),
                p.error.clone().unwrap_or_default(),
            ]
        }
        Err(e) => {
            let mut v = vec![format!("{speed_kmh}")];
            v.extend(std::iter::repeat_n(String::new(), COLUMNS.len() - 2));
            v.push(format!("{e:#}"));
            v
        }
    }
}

/// Write a sweep CSV.
pub fn write_csv(path: &Path, speeds: &[f64], results: &[Result<PointResult>]) -> Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot write `{}`", path.display()))?;
    w.write_record(COLUMNS)?;
    for (v, r) in speeds.iter().zip(results) {
        w.write_record(row(*v, r))?;
    }
    w.flush()?;
    Ok(())
}

/// Speed sweep of `base`: one scenario per speed.
pub fn scenarios(base: &Scenario, speeds: &[f64]) -> Result<Vec<Scenario>> {
    speeds
        .iter()
        .map(|v| {
            let mut s = base.clone();
            s.speed_kmh = *v;
            s.validate().map_err(|e| anyhow!("{e}"))?;
            Ok(s)
        })
        .collect()
}

/// Points (speed, metric) of the successful runs.
pub fn curve(
    speeds: &[f64],
    results: &[Result<PointResult>],
    f: impl Fn(&PointResult) -> f64,
) -> Vec<(f64, f64)> {
    speeds
        .iter()
        .zip(results)
        .filter_map(|(v, r)| r.as_ref().ok().map(|p| (*v, f(p))))
        .collect()
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let base = crate::scenario::load(&args.scenario, &args.sets)?;
    let speeds = parse_speeds(&args.speeds)?;
    let list = scenarios(&base, &speeds)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let jobs = args.jobs.unwrap_or_else(default_jobs).max(1);
    let start = std::time::Instant::now();
    let results = run_many(&list, &[], jobs, &format!("sweep {}", base.name));
    let csv_path = args.out.join("sweep.csv");
    write_csv(&csv_path, &speeds, &results)?;
    let comfort = Reference {
        label: "0.05 g ride comfort".into(),
        y: 0.05 * 9.81,
    };
    line_chart(
        &args.out.join("a_v_max-v.png"),
        &format!("{}: a_v,max against speed (Eq. 31, cf. Fig. 11)", base.name),
        "v [km/h]",
        "a_v,max [m/s²]",
        &[Series::new(
            base.name.as_str(),
            curve(&speeds, &results, |p| p.metrics.a_v_max_mps2),
        )],
        Some(&comfort),
    )?;
    line_chart(
        &args.out.join("a_max-v.png"),
        &format!(
            "{}: largest mid-span acceleration against speed (cf. Fig. 12)",
            base.name
        ),
        "v [km/h]",
        "a_max [m/s²]",
        &[
            Series::new(
                "all modes",
                curve(&speeds, &results, |p| p.metrics.a_mid_max_mps2),
            ),
            Series::new(
                "modes <= 100 Hz",
                curve(&speeds, &results, |p| p.metrics.a_mid_max_le100hz_mps2),
            ),
        ],
        None,
    )?;
    let failed = results.iter().filter(|r| r.is_err()).count();
    println!(
        "sweep {}: {} speeds in {:.1} s on {} jobs, {} failed; wrote {}, a_v_max-v.png, a_max-v.png",
        base.name,
        speeds.len(),
        start.elapsed().as_secs_f64(),
        jobs,
        failed,
        csv_path.display()
    );
    if failed > 0 {
        bail!(
            "{failed} of {} runs failed (see the error column of {})",
            speeds.len(),
            csv_path.display()
        );
    }
    Ok(())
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
