//! Extra study (not in the paper): which LQR weight χ keeps a_v,max within 0.05 g at 600 km/h in
//! the U = 15 m/s wind. With R = k_w/χ² the LQR is a spring χ and a damper √(2 M0 χ) (Eq. 15).

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;
use maglev_scenario::VehicleDerived;

use super::wind_lqr::{PAPER_CHI, WIND_MPS};
use super::{
    COMFORT_MPS2, Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle,
    Verdict, compared_a_v_figure,
};

/// LQR weights χ run [N/m].
pub const CHIS: [f64; 7] = [0.0, 1.0e2, 1.0e3, 1.0e4, 1.0e5, 1.0e6, 1.0e7];

const FIG: &str = "extra-chi.png";

/// The χ study.
pub struct Chi;

/// The smallest χ > 0 whose run stays within 0.05 g.
fn smallest_comfortable(runs: &ResultSet, v: Vehicle) -> Option<f64> {
    runs.points(RunKind::Chi, v)
        .iter()
        .find(|(c, p)| *c > 0.0 && p.metrics.a_v_max_mps2 <= COMFORT_MPS2)
        .map(|(c, _)| *c)
}

/// "χ=1e2: 0.123, χ=1e3: 0.120 (safety trip), …"
fn row(runs: &ResultSet, v: Vehicle) -> String {
    runs.points(RunKind::Chi, v)
        .iter()
        .map(|(c, p)| {
            let trip = if p.safety_trip_s.is_some() {
                " (safety trip)"
            } else {
                ""
            };
            format!("χ={c:.0e}: {:.3}{trip}", p.metrics.a_v_max_mps2)
        })
        .collect::<Vec<_>>()
        .join(", ")
}

impl Study for Chi {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for chi in CHIS {
                jobs.push(plan.job(RunKind::Chi, v, chi, |s| {
                    s.speed_kmh = 600.0;
                    s.wind.enabled = true;
                    s.wind.mean_speed_mps = WIND_MPS;
                    s.controller.lqr.chi = chi;
                })?);
            }
        }
        Ok(jobs)
    }

    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let curves = Vehicle::COMPARED.map(|v| {
            runs.curve(RunKind::Chi, v, |p| p.metrics.a_v_max_mps2)
                .into_iter()
                .filter(|p| p.0 > 0.0)
                .map(|(x, y)| (x.log10(), y))
                .collect::<Vec<_>>()
        });
        let title = "a_v,max against the LQR weight χ, 600 km/h, U = 15 m/s (not in the paper)";
        let fig = compared_a_v_figure(out, FIG, title, "log10 χ [N/m]", &curves, true)?;
        let mut section =
            Section::new("Extra: the LQR weight χ that keeps 0.05 g (600 km/h, U = 15 m/s)");
        section.figures(vec![fig]);
        let mass_kg = VehicleDerived::from_scenario(&plan.ems).total_mass_kg;
        section.paragraph(format!(
            "With R = k_w/χ² the LQR is a spring χ and a damper √(2 M0 χ) on the car's heave (Eq. 15). χ = 100 N/m on a \
             {:.0} t car is a 0.007 Hz spring and a {:.0} N·s/m damper: too weak to matter, unless the paper's χ is in other units.",
            mass_kg / 1e3,
            (2.0 * mass_kg * PAPER_CHI).sqrt()
        ));
        let mut findings = Vec::new();
        for v in Vehicle::COMPARED {
            section.paragraph(format!("{}: a_v,max [m/s²] {}.", v.name(), row(runs, v)));
            findings.push(Finding {
                figure: format!("extra χ {}", v.name()),
                claim: "(not in the paper) smallest χ within 0.05 g at 600 km/h".into(),
                observed: smallest_comfortable(runs, v)
                    .map(|c| format!("χ = {c:.0e} N/m"))
                    .unwrap_or_else(|| "none up to 1e7 N/m".into()),
                verdict: Verdict::Informative,
            });
        }
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{curve, out_dir, plan, set};

    /// a_v,max falls by a decade per decade of χ from `a0` at χ = 100.
    fn observed(a0: f64) -> Vec<String> {
        let pts: Vec<(f64, f64)> = CHIS
            .iter()
            .map(|&c| (c, if c > 0.0 { a0 * 100.0 / c } else { a0 }))
            .collect();
        let a_v = |m: &mut maglev_plant::Metrics, a: f64| m.a_v_max_mps2 = a;
        let mut runs = curve(RunKind::Chi, Vehicle::EmsMg, &pts, a_v);
        runs.extend(curve(RunKind::Chi, Vehicle::EdsMg, &pts, |m, a| {
            m.a_v_max_mps2 = a * 1e9 // never comfortable
        }));
        let o = Chi.evaluate(&plan(), &set(runs), &out_dir("chi")).unwrap();
        assert!(o.findings.iter().all(|f| f.verdict == Verdict::Informative));
        o.findings.into_iter().map(|f| f.observed).collect()
    }

    #[test]
    fn smallest_chi_moves_with_the_comfort_limit() {
        // 1.0 at χ = 100 (above 0.05 g), 0.1 at 1e3 (within)
        assert_eq!(observed(1.0), vec!["χ = 1e3 N/m", "none up to 1e7 N/m"]);
        assert_eq!(
            observed(COMFORT_MPS2 * 0.99),
            vec!["χ = 1e2 N/m", "none up to 1e7 N/m"]
        );
        assert_eq!(observed(1e4)[0], "χ = 1e7 N/m");
    }
}
