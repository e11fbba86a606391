//! Percentiles per group of a merged campaign: the cases that differ only in their
//! replicate axes (the seed) form a group; each group gets a_v,max percentiles, the gap
//! extremes and the contact / safety-trip / error counts.

use std::collections::BTreeMap;

use super::merge::Merged;

/// Axis keys that count as replicates (realisations), not as the group's identity.
pub const REPLICATE_KEYS: &[&str] = &["seed"];

/// Percentiles reported for a_v,max.
pub const PERCENTILES: &[f64] = &[50.0, 95.0, 99.0];

/// The statistics of one group.
#[derive(Clone, Debug, PartialEq)]
pub struct GroupStats {
    /// The identity (scenario and every non-replicate axis) as (column, value).
    pub key: Vec<(String, String)>,
    /// Cases in the group.
    pub cases: usize,
    /// a_v,max at [`PERCENTILES`], then the maximum [m/s²] (cases with a result only).
    pub a_v_max_mps2: Vec<f64>,
    /// Smallest gap over the group [m].
    pub gap_min_m: f64,
    /// Largest gap over the group [m].
    pub gap_max_m: f64,
    /// Cases that reached contact.
    pub contacts: usize,
    /// Cases in which the controller's safety logic acted.
    pub trips: usize,
    /// Cases that failed to run.
    pub errors: usize,
}

/// Percentile `p` (0–100) of sorted values, linear between closest ranks (Hyndman–Fan type 7).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * (p / 100.0).clamp(0.0, 1.0);
            let lo = h.floor() as usize;
            let hi = (lo + 1).min(n - 1);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// Group the merged rows and compute their statistics, groups in first-case order.
pub fn groups(m: &Merged) -> Vec<GroupStats> {
    let id_cols: Vec<usize> = (1..m.header.len())
        .take_while(|i| m.header[*i] != "ticks")
        .filter(|i| !REPLICATE_KEYS.contains(&m.header[*i].as_str()))
        .collect();
    let col = |name: &str| m.column(name);
    let (a_col, gmin, gmax, contact, trip, err) = (
        col("a_v_max_mps2"),
        col("gap_min_m"),
        col("gap_max_m"),
        col("contact"),
        col("safety_trip"),
        col("error"),
    );
    let mut order: Vec<Vec<String>> = Vec::new();
    let mut rows_of: BTreeMap<Vec<String>, Vec<&Vec<String>>> = BTreeMap::new();
    for r in &m.rows {
        let key: Vec<String> = id_cols
            .iter()
            .map(|i| r.get(*i).cloned().unwrap_or_default())
            .collect();
        let entry = rows_of.entry(key.clone()).or_default();
        if entry.is_empty() {
            order.push(key);
        }
        entry.push(r);
    }
    let num = |r: &Vec<String>, c: Option<usize>| -> Option<f64> {
        c.and_then(|c| r.get(c)).and_then(|s| s.parse::<f64>().ok())
    };
    let flag =
        |r: &Vec<String>, c: Option<usize>| c.and_then(|c| r.get(c)).is_some_and(|s| s == "true");
    order
        .into_iter()
        .map(|key| {
            let rows = &rows_of[&key];
            let mut a: Vec<f64> = rows
                .iter()
                .filter_map(|r| num(r, a_col))
                .filter(|x| x.is_finite())
                .collect();
            a.sort_by(f64::total_cmp);
            let mut a_v: Vec<f64> = PERCENTILES.iter().map(|p| percentile(&a, *p)).collect();
            a_v.push(a.last().copied().unwrap_or(f64::NAN));
            GroupStats {
                key: id_cols
                    .iter()
                    .map(|i| m.header[*i].clone())
                    .zip(key.iter().cloned())
                    .collect(),
                cases: rows.len(),
                a_v_max_mps2: a_v,
                gap_min_m: rows
                    .iter()
                    .filter_map(|r| num(r, gmin))
                    .fold(f64::INFINITY, f64::min),
                gap_max_m: rows
                    .iter()
                    .filter_map(|r| num(r, gmax))
                    .fold(f64::NEG_INFINITY, f64::max),
                contacts: rows.iter().filter(|r| flag(r, contact)).count(),
                trips: rows.iter().filter(|r| flag(r, trip)).count(),
                errors: rows
                    .iter()
                    .filter(|r| err.and_then(|c| r.get(c)).is_some_and(|s| !s.is_empty()))
                    .count(),
            }
        })
        .collect()
}

/// How a group's figures are written: `percentiles.csv`'s exact SI values (`{:e}`) or the
/// report table's rounded ones (a_v,max to 4 decimals, gaps in mm).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cells {
    /// `percentiles.csv`.
    Csv,
    /// The report's table.
    Report,
}

/// The columns of a group row, one declaration for the CSV and the report: the key's, `cases`,
/// a_v,max at [`PERCENTILES`] and its maximum, the gap extremes, then the counts.
pub fn header(groups: &[GroupStats], cells: Cells) -> Vec<String> {
    let mut h: Vec<String> = groups
        .first()
        .map(|g| g.key.iter().map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    h.push("cases".into());
    let figures = match cells {
        Cells::Csv => {
            h.extend(PERCENTILES.iter().map(|p| format!("a_v_max_p{p}_mps2")));
            ["a_v_max_max_mps2", "gap_min_m", "gap_max_m"]
        }
        Cells::Report => {
            h.extend(PERCENTILES.iter().map(|p| format!("a_v,max p{p} [m/s²]")));
            ["a_v,max max [m/s²]", "gap min [mm]", "gap max [mm]"]
        }
    };
    h.extend(figures.map(String::from));
    h.extend(["contacts", "trips", "errors"].map(String::from));
    h
}

/// One group's row in the columns of [`header`].
pub fn cells(g: &GroupStats, cells: Cells) -> Vec<String> {
    let mut r: Vec<String> = g.key.iter().map(|(_, v)| v.clone()).collect();
    r.push(g.cases.to_string());
    match cells {
        Cells::Csv => {
            r.extend(g.a_v_max_mps2.iter().map(|x| format!("{x:e}")));
            r.extend([format!("{:e}", g.gap_min_m), format!("{:e}", g.gap_max_m)]);
        }
        Cells::Report => {
            r.extend(g.a_v_max_mps2.iter().map(|x| format!("{x:.4}")));
            r.extend([g.gap_min_m, g.gap_max_m].map(|m| format!("{:.2}", m * 1e3)));
        }
    }
    r.extend([g.contacts, g.trips, g.errors].map(|n| n.to_string()));
    r
}

/// The percentile table as CSV text.
pub fn to_csv(groups: &[GroupStats]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    if !groups.is_empty() {
        let _ = w.write_record(header(groups, Cells::Csv));
    }
    for g in groups {
        let _ = w.write_record(cells(g, Cells::Csv));
    }
    String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_match_type_7() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(percentile(&v, 50.0), 3.0);
        assert_eq!(percentile(&v, 100.0), 5.0);
        assert_eq!(percentile(&v, 0.0), 1.0);
        assert!((percentile(&v, 95.0) - 4.8).abs() < 1e-12);
        assert!((percentile(&[0.0, 10.0], 25.0) - 2.5).abs() < 1e-12);
        assert!(percentile(&[], 50.0).is_nan());
    }
}
