//! `sweep.csv`: one row per speed — the speed, every figure of [`Metrics`] (its declaration
//! order), the events, contact, ticks, wall time and error — written, appended as points
//! finish, read back for `--resume`, and turned into plot curves.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use maglev_plant::Metrics;

use crate::batch::{PointError, PointResult};
use crate::output::error::WriteError;
use crate::output::outdir::OutDir;

/// The CSV header of a sweep: the speed, every figure of [`Metrics`] (in its declaration
/// order), then the events, contact, ticks, wall time and error.
pub fn columns() -> Vec<&'static str> {
    let mut v = vec!["speed_kmh"];
    v.extend_from_slice(Metrics::FIGURES);
    v.extend(["events", "contact", "ticks", "wall_s", "error"]);
    v
}

/// One CSV row for a run.
pub fn row(speed_kmh: f64, r: &Result<PointResult, PointError>) -> Vec<String> {
    let mut v = vec![format!("{speed_kmh}")];
    match r {
        Ok(p) => {
            let m = &p.metrics;
            v.extend(m.figures().iter().map(|(_, x)| format!("{x:.6e}")));
            v.extend([
                format!("{}", m.events.len()),
                format!("{}", m.contact()),
                format!("{}", m.ticks),
                format!("{:.3}", p.wall_s),
                p.error
                    .as_ref()
                    .map(ToString::to_string)
                    .unwrap_or_default(),
            ]);
        }
        Err(e) => {
            v.extend(std::iter::repeat_n(String::new(), columns().len() - 2));
            v.push(crate::error_chain(e));
        }
    }
    v
}

/// The rows of an existing `sweep.csv` (for `--resume`): its header must be [`columns`].
pub fn read_rows(path: &Path) -> Result<Vec<Vec<String>>> {
    let mut r = csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(path)
        .with_context(|| format!("--resume: cannot read `{}`", path.display()))?;
    let header: Vec<String> = r.headers()?.iter().map(String::from).collect();
    if header != columns() {
        bail!(
            "--resume: `{}` has other columns than this version writes",
            path.display()
        );
    }
    let width = header.len();
    // A row cut short by a kill is dropped (and its point runs again).
    Ok(r.records()
        .filter_map(|rec| rec.ok())
        .filter(|rec| rec.len() == width && rec[0].parse::<f64>().is_ok())
        .map(|rec| rec.iter().map(String::from).collect())
        .collect())
}

/// Write a sweep CSV of in-memory results (the reproduction's tables).
pub fn write_csv(
    path: &Path,
    speeds: &[f64],
    results: &[Result<PointResult, PointError>],
) -> Result<(), WriteError> {
    let mut w = csv::Writer::from_path(path).map_err(|source| WriteError::CsvCreate {
        path: path.to_path_buf(),
        source,
    })?;
    w.write_record(columns())?;
    for (v, r) in speeds.iter().zip(results) {
        w.write_record(row(*v, r))?;
    }
    w.flush().map_err(WriteError::Flush)?;
    Ok(())
}

/// Write a sweep CSV (header and rows) atomically.
pub fn write_rows(dir: &OutDir, rows: &[Vec<String>]) -> Result<PathBuf> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(columns())?;
    for r in rows {
        w.write_record(r)?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow!("sweep.csv: {e}"))?;
    Ok(dir.write_atomic("sweep.csv", &bytes)?)
}

/// Points (speed, figure) of the successful rows.
pub fn curve(rows: &[Vec<String>], figure: &str) -> Vec<(f64, f64)> {
    let Some(col) = columns().iter().position(|c| *c == figure) else {
        return Vec::new();
    };
    rows.iter()
        .filter(|r| r.last().is_some_and(|e| e.is_empty()))
        .filter_map(|r| Some((r[0].parse().ok()?, r.get(col)?.parse().ok()?)))
        .collect()
}

/// A line appended to sweep.csv as a point finishes (flushed at once).
pub(super) fn append_row(file: &mut std::fs::File, row: &[String]) -> Result<()> {
    use std::io::Write as _;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(row)?;
    let bytes = w.into_inner().map_err(|e| anyhow!("sweep.csv: {e}"))?;
    file.write_all(&bytes)?;
    file.flush()?;
    Ok(())
}
