//! Ziegler–Nichols tuning (Section 6.1, Table 3, Fig. 10): the tuner's P-only runs and relay
//! test at 600 km/h for each vehicle. It runs its own procedure (`commands::tune`), no batch
//! jobs.

use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::{Finding, Outcome, Plan, ResultSet, Section, Study, Vehicle, Verdict};
use crate::commands::tune::{Trace, TuneOptions, TuneReport, kp_grid, tune};
use crate::figures::{Series, figure};
use crate::report::{Block, Figure, Table};

/// The paper's critical gain K_cr (Table 3, both vehicles).
pub const PAPER_K_CR: f64 = 2.0;
/// How far from [`PAPER_K_CR`] a found K_cr still agrees.
pub const K_CR_TOLERANCE: f64 = 0.5;
/// The paper's critical period T_cr [s]: 0.16 (EMS-MG) and 0.15 (EDS-MG), their mean.
pub const PAPER_T_CR_S: f64 = 0.155;
/// How far from [`PAPER_T_CR_S`] a found T_cr still agrees [s].
pub const T_CR_TOLERANCE_S: f64 = 0.03;

/// The tuning study.
pub struct Tuning;

/// The tuner's options for this study: 600 km/h, 3 s runs, a 25 V relay; K_p 0.5–4 (quick: 1–3).
pub fn options(quick: bool) -> TuneOptions {
    TuneOptions {
        speed_kmh: 600.0,
        kp: if quick {
            kp_grid(1.0, 3.0, 1.0)
        } else {
            kp_grid(0.5, 4.0, 0.5)
        },
        duration_s: 3.0,
        relay_v: 25.0,
    }
}

/// Whether a P-only critical point (K_cr, T_cr) matches Table 3.
pub fn verdict(zn_critical: Option<(f64, f64)>) -> Verdict {
    Verdict::from_bool(zn_critical.is_some_and(|(k, t)| {
        (k - PAPER_K_CR).abs() < K_CR_TOLERANCE && (t - PAPER_T_CR_S).abs() < T_CR_TOLERANCE_S
    }))
}

/// The table row of one vehicle's tuning, and the (K_cr, T_cr), relay texts.
fn row(v: Vehicle, rep: &TuneReport) -> (Vec<String>, String, String) {
    let runs = rep
        .p_only
        .iter()
        .map(|r| {
            format!(
                "Kp {:.1}: growth {:+.2}/s",
                r.kp, r.oscillation.growth_per_s
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let zn = rep
        .zn_critical
        .map(|(k, t)| format!("{k:.2}, {t:.3} s"))
        .unwrap_or_else(|| "none".into());
    let relay = rep
        .relay_critical
        .map(|(k, t)| format!("{k:.1}, {t:.4} s"))
        .unwrap_or_else(|| "none".into());
    let gains = rep
        .relay_gains
        .map(|g| format!("{:.2}, {:.1}, {:.4}", g.kp, g.ki, g.kd))
        .unwrap_or_else(|| "—".into());
    let stability = rep
        .relay_gains_stability
        .as_ref()
        .map(|st| {
            let word = if st.is_stable() { "stable" } else { "unstable" };
            format!("{word} ({:+.3}/s)", st.max_growth_per_s())
        })
        .unwrap_or_else(|| "—".into());
    let cells = vec![
        v.name().to_string(),
        runs,
        zn.clone(),
        relay.clone(),
        gains,
        stability,
    ];
    (cells, zn, relay)
}

/// Fig. 10: every third P-only trace.
fn fig10(out: &Path, v: Vehicle, traces: &[Trace]) -> Result<Figure> {
    let series: Vec<Series> = traces
        .iter()
        .step_by((traces.len() / 3).max(1))
        .map(|(kp, t, e)| {
            let pts = t.iter().copied().zip(e.iter().copied()).collect();
            Series::line(format!("Kp = {kp:.1}"), pts)
        })
        .collect();
    let file = format!("fig10-{}-zn.png", v.stem());
    let title = format!("{}: P-only, Σe_k/(Kγ0) at 600 km/h (cf. Fig. 10)", v.name());
    Ok(figure(
        out,
        &file,
        &title,
        "t [s]",
        "Σe_k/(Kγ0)",
        &series,
        None,
    )?)
}

impl Study for Tuning {
    fn evaluate(&self, plan: &Plan, _runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new("Ziegler–Nichols tuning (Section 6.1, Table 3, Fig. 10)");
        let mut findings = Vec::new();
        let mut table = Table::new([
            "vehicle",
            "P-only runs",
            "steady oscillation (K_cr, T_cr)",
            "relay K_u, T_u",
            "relay Z–N gains",
            "linear model with them",
        ]);
        let options = options(plan.quick);
        for v in Vehicle::COMPARED {
            match tune(plan.scenario(v), &options) {
                Ok((rep, traces)) => {
                    let (cells, zn, relay) = row(v, &rep);
                    table.row(cells);
                    // the figure follows its row, splitting the table
                    let next = Table {
                        continued: true,
                        ..Table::new(table.columns.clone())
                    };
                    section.table(std::mem::replace(&mut table, next));
                    section.figures(vec![fig10(out, v, &traces)?]);
                    let t_cr = if v == Vehicle::EmsMg { "0.16" } else { "0.15" };
                    findings.push(Finding {
                        figure: format!("Table 3 {}", v.name()),
                        claim: format!("K_cr = 2.0, T_cr = {t_cr} s"),
                        observed: format!("P-only steady oscillation: {zn}; relay: {relay}"),
                        verdict: verdict(rep.zn_critical),
                    });
                }
                Err(e) => table.row(
                    [v.name().to_string(), format!("failed: {e:#}")]
                        .into_iter()
                        .chain(std::iter::repeat_n(String::new(), 4)),
                ),
            }
        }
        if !table.rows.is_empty() {
            section.table(table);
        }
        if matches!(section.blocks.last(), Some(Block::Figures(_))) {
            section.blocks.push(Block::Spacer);
        }
        section.paragraph(
            "P-only control of Eqs. 1–6 has no s¹ term in its characteristic polynomial, so it is unstable for \
             every K_p (NOTES #19): the oscillation of Fig. 10 always grows and K_cr is undefined here. The paper's \
             K_cr, T_cr came from its authors' own simulation; the figures below use the Table 3 gains as given.",
        );
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdict_flips_at_the_tolerances() {
        assert_eq!(verdict(Some((2.0, 0.155))), Verdict::Agrees);
        assert_eq!(
            verdict(Some((2.0 + K_CR_TOLERANCE + 0.01, 0.155))),
            Verdict::Differs
        );
        assert_eq!(
            verdict(Some((2.0, 0.155 + T_CR_TOLERANCE_S + 0.001))),
            Verdict::Differs
        );
        assert_eq!(
            verdict(Some((2.0 - K_CR_TOLERANCE + 0.01, 0.13))),
            Verdict::Agrees
        );
        assert_eq!(verdict(None), Verdict::Differs);
        assert_eq!(options(true).kp, vec![1.0, 2.0, 3.0]);
        assert_eq!(options(false).kp.len(), 8);
    }
}
