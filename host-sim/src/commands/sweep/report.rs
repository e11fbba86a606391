//! The report of a `host-sim sweep`: `REPORT.md` and a self-contained `report.html` (figures
//! embedded) beside `sweep.csv`, built as a [`Report`] and rendered by [`crate::report`].
//!
//! Findings: every point ran, no contact, and a_v,max under the 0.05 g ride-comfort line at
//! every speed; then the two figures and the table of the points.

use maglev_scenario::Scenario;

use super::summary::SweepSummary;
use super::table::{columns, curve};
use crate::report::{Block, Figure, Finding, Findings, Report, Section, Table, Verdict};

/// The ride-comfort line of the a_v,max figure [m/s²] (0.05 g).
pub const COMFORT_MPS2: f64 = 0.05 * 9.81;

/// The figures of a sweep report: `(file, title)`.
pub const FIGURES: [(&str, &str); 2] = [
    (
        "a_v_max-v.png",
        "a_v,max against speed (Eq. 31, cf. Fig. 11)",
    ),
    (
        "a_max-v.png",
        "largest mid-span acceleration against speed (cf. Fig. 12)",
    ),
];

/// Cell `name` of a sweep row.
fn cell<'a>(row: &'a [String], name: &str) -> &'a str {
    columns()
        .iter()
        .position(|c| *c == name)
        .and_then(|i| row.get(i))
        .map_or("", String::as_str)
}

/// The three findings of a sweep.
fn findings(rows: &[Vec<String>], summary: &SweepSummary) -> Findings {
    let ran = summary.points_done == summary.points_planned && summary.points_failed == 0;
    let contact: Vec<&str> = rows
        .iter()
        .filter(|r| cell(r, "contact") == "true")
        .map(|r| r[0].as_str())
        .collect();
    let worst = curve(rows, "a_v_max_mps2")
        .into_iter()
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let comfort = match worst {
        Some((v, a)) => (
            format!("largest a_v,max {a:.3} m/s² at {v} km/h"),
            Verdict::from_bool(a <= COMFORT_MPS2),
        ),
        None => ("no successful point".to_string(), Verdict::Differs),
    };
    let rows = vec![
        Finding {
            figure: "sweep.csv".into(),
            claim: "every speed runs to the end".into(),
            observed: format!(
                "{} of {} points, {} failed",
                summary.points_done, summary.points_planned, summary.points_failed
            ),
            verdict: Verdict::from_bool(ran),
        },
        Finding {
            figure: "sweep.csv".into(),
            claim: "no magnet touches the rail".into(),
            observed: if contact.is_empty() {
                "no contact".into()
            } else {
                format!("contact at {} km/h", contact.join(", "))
            },
            verdict: Verdict::from_bool(contact.is_empty()),
        },
        Finding {
            figure: "a_v_max-v.png".into(),
            claim: format!("a_v,max ≤ 0.05 g = {COMFORT_MPS2:.3} m/s² (ride comfort)"),
            observed: comfort.0,
            verdict: comfort.1,
        },
    ];
    Findings {
        title: "Findings".into(),
        rows,
    }
}

/// The table of every point: speed, the main figures, contact and error.
fn points_table(rows: &[Vec<String>]) -> Table {
    let shown = [
        "a_v_max_mps2",
        "a_mid_max_mps2",
        "gap_min_m",
        "gap_max_m",
        "contact",
        "error",
    ];
    let mut t = Table::new(std::iter::once("speed_kmh").chain(shown));
    for r in rows {
        let cells = std::iter::once(r[0].clone()).chain(shown.iter().map(|c| cell(r, c).into()));
        t.row(cells);
    }
    t
}

/// The report of a sweep of `base` over `speeds` with these (sorted) rows.
pub fn build(
    base: &Scenario,
    speeds: &[f64],
    rows: &[Vec<String>],
    summary: &SweepSummary,
) -> Report {
    let (lo, hi) = (
        speeds.first().copied().unwrap_or(0.0),
        speeds.last().copied().unwrap_or(0.0),
    );
    let preamble = vec![Block::Bullets(vec![
        format!(
            "scenario `{}`, {} speeds from {lo} to {hi} km/h",
            base.name,
            speeds.len()
        ),
        format!(
            "{} points done ({} resumed), {} failed, {:.1} s wall time",
            summary.points_done, summary.points_resumed, summary.points_failed, summary.wall_s
        ),
    ])];
    let mut sections = Vec::new();
    for (file, title) in FIGURES {
        let mut s = Section::new(title);
        s.figures(vec![Figure::new(file, format!("{}: {title}", base.name))]);
        sections.push(s);
    }
    let mut points = Section::new("Points");
    points.paragraph("One row per speed, from `sweep.csv` (every figure is a column there).");
    points.table(points_table(rows));
    sections.push(points);
    Report {
        title: format!("Speed sweep of {}", base.name),
        preamble,
        findings: Some(findings(rows, summary)),
        sections,
        footer: Some("Written by `host-sim sweep`.".into()),
    }
}
