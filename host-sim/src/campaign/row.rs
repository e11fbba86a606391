//! One campaign result row: the case's identity, then its figures, in a fixed column order.
//!
//! Every figure is written with Rust's shortest round-trip formatting (`{:e}`), so a row is a
//! pure function of the case: two shardings of the same spec give byte-identical tables.

use super::spec::{Campaign, Case};
use crate::batch::{PointError, PointResult};

/// The figure columns after the case identity, in order.
pub const FIGURES: &[&str] = &[
    "ticks",
    "a_v_max_mps2",
    "a_mid_max_mps2",
    "a_mid_max_le100hz_mps2",
    "mid_disp_max_m",
    "gap_min_m",
    "gap_max_m",
    "g_max_over_f0",
    "events",
    "contact",
    "safety_trip",
    "stopped_by_event",
    "error",
];

/// Index of a figure column within a row (identity columns come first).
pub fn figure_index(campaign: &Campaign, name: &str) -> Option<usize> {
    FIGURES
        .iter()
        .position(|f| *f == name)
        .map(|i| 2 + campaign.axes.len() + i)
}

/// The CSV header: `case`, `scenario`, one column per axis key, then [`FIGURES`].
pub fn header(campaign: &Campaign) -> Vec<String> {
    let mut h = vec!["case".to_string(), "scenario".to_string()];
    h.extend(campaign.axes.iter().map(|a| a.key.clone()));
    h.extend(FIGURES.iter().map(|s| s.to_string()));
    h
}

/// The CSV line (with its newline) of one finished case.
pub fn row(campaign: &Campaign, case: &Case, result: &Result<PointResult, PointError>) -> String {
    let mut fields = vec![
        case.id.to_string(),
        campaign
            .scenarios
            .get(case.scenario)
            .map(|s| s.label.clone())
            .unwrap_or_default(),
    ];
    fields.extend(case.values.iter().map(|v| v.trim_matches('"').to_string()));
    match result {
        Ok(p) => {
            let m = &p.metrics;
            fields.extend([
                m.ticks.to_string(),
                format!("{:e}", m.a_v_max_mps2),
                format!("{:e}", m.a_mid_max_mps2),
                format!("{:e}", m.a_mid_max_le100hz_mps2),
                format!("{:e}", m.mid_disp_max_m),
                format!("{:e}", m.gap_min_m),
                format!("{:e}", m.gap_max_m),
                format!("{:e}", m.g_max_over_f0),
                m.events.len().to_string(),
                m.contact().to_string(),
                p.safety_trip_s.is_some().to_string(),
                p.stopped_by_event.to_string(),
                one_line(
                    &p.error
                        .as_ref()
                        .map(ToString::to_string)
                        .unwrap_or_default(),
                ),
            ]);
        }
        Err(e) => {
            fields.extend(std::iter::repeat_n(String::new(), FIGURES.len() - 1));
            fields.push(one_line(&crate::error_chain(e)));
        }
    }
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    // Writing to a Vec cannot fail; an error here would only lose this row's quoting.
    let _ = w.write_record(&fields);
    let bytes = w.into_inner().unwrap_or_default();
    String::from_utf8(bytes).unwrap_or_default()
}

/// Keep a row on one line whatever an error message holds (the resume scan is line-based).
fn one_line(s: &str) -> String {
    s.replace(['\n', '\r'], " ")
}
