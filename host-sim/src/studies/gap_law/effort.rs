//! The gap law's U = 15 m/s grid runs (their force, gap and magnet-displacement histories kept,
//! for this study and [`super::bound`]) and its effort: the largest force the magnets give beyond
//! the car's weight, max_t |Σ_k G_k − f0| / f0, the analogue of the LQR actuator's g_max/f0
//! (Fig. 19), which the gap law does without (its LQR actuator is off).

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;
use maglev_scenario::VehicleDerived;

use super::{WINDS_MPS, gap_job};
use crate::batch::PointResult;
use crate::figures::{Series, figure};
use crate::studies::stats::max_y;
use crate::studies::{
    Finding, History, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    history,
};

/// The effort study of the gap law.
pub struct Effort;

const FIGURE: &str = "gaplaw-effort.png";

/// max_t |Σ_k G_k(t) − f0| / f0 of a run with its force histories (f0 = the car's weight, as
/// the paper's g_max/f0); None without them.
pub fn force_over_weight(p: &PointResult) -> Option<f64> {
    let f0 = VehicleDerived::from_scenario(&p.scenario).weight_n;
    let forces: Vec<&[f64]> = History::forces()
        .filter_map(|h| history::of(p, h).map(|(_, y)| y))
        .collect();
    let n = forces.first()?.len();
    let worst = (0..n)
        .map(|i| (forces.iter().map(|g| g[i]).sum::<f64>() - f0).abs())
        .fold(0.0f64, f64::max);
    Some(worst / f0)
}

impl Study for Effort {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        Vehicle::COMPARED
            .iter()
            .flat_map(|&v| {
                plan.speeds_kmh
                    .iter()
                    .map(move |&speed| gap_job(plan, RunKind::GapWind15, v, speed))
            })
            .collect()
    }

    fn histories(&self) -> Vec<History> {
        History::forces()
            .chain(History::gaps())
            .chain(History::magnet_disps())
            .collect()
    }

    fn own_batch(&self) -> bool {
        true
    }

    fn evaluate(&self, _plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new(format!(
            "Gap-holding law: the force beyond the weight, U = {} m/s (cf. Fig. 19)",
            WINDS_MPS[0]
        ));
        let gap = Vehicle::COMPARED.map(|v| {
            runs.points(RunKind::GapWind15, v)
                .into_iter()
                .filter_map(|(x, p)| force_over_weight(p).map(|g| (x, g)))
                .collect::<Vec<_>>()
        });
        let lqr =
            Vehicle::COMPARED.map(|v| runs.curve(RunKind::WindLqr, v, |p| p.metrics.g_max_over_f0));
        let series = [
            Series::new("EMS-MG gap law: max|ΣG − f0|/f0", gap[0].clone()),
            Series::new("EDS-MG gap law: max|ΣG − f0|/f0", gap[1].clone()),
            Series::new("EMS-MG paper law: LQR g_max/f0, χ=100", lqr[0].clone()),
            Series::new("EDS-MG paper law: LQR g_max/f0, χ=100", lqr[1].clone()),
        ];
        let title = "force beyond the weight, gap law, U = 15 m/s (cf. Fig. 19)";
        let fig = figure(
            out,
            FIGURE,
            title,
            "v [km/h]",
            "force / f0 [-]",
            &series,
            None,
        )?;
        section.figures(vec![fig]);
        let text = format!(
            "The gap law has no LQR actuator: the magnets themselves give the control force. Its \
             largest |Σ_k G_k − f0| / f0 (f0 = the car's weight; the steady aerodynamic lift included) \
             is {:.4} for the EMS-MG and {:.4} for the EDS-MG; the paper law's LQR actuator (χ = 100 N/m) \
             peaks at g_max/f0 = {:.4} / {:.4}.",
            max_y(&gap[0]),
            max_y(&gap[1]),
            max_y(&lqr[0]),
            max_y(&lqr[1])
        );
        section.paragraph(text);
        let finding = Finding {
            figure: "Gap law: effort (cf. Fig. 19)".into(),
            claim: "the force the gap law asks of the magnets beyond the weight".into(),
            observed: format!(
                "max |ΣG − f0|/f0 EMS-MG {:.4}, EDS-MG {:.4}",
                max_y(&gap[0]),
                max_y(&gap[1])
            ),
            verdict: Verdict::Informative,
        };
        Ok(Outcome {
            section,
            findings: vec![finding],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{out_dir, plan, point, set};

    /// A run whose magnets carry `f0·(1 + dev·t)` between them over t = 0..1.
    fn run(dev: f64) -> PointResult {
        let mut p = point(|_| {});
        p.scenario = plan().ems_gap.into_inner();
        let f0 = VehicleDerived::from_scenario(&p.scenario).weight_n;
        let t: Vec<f64> = (0..11).map(|i| i as f64 / 10.0).collect();
        for k in 1..=4 {
            let g = t.iter().map(|t| f0 * (1.0 + dev * t) / 4.0).collect();
            p.histories.push((History::Force(k).column(), t.clone(), g));
        }
        p
    }

    #[test]
    fn force_beyond_the_weight_is_the_closed_form() {
        assert!((force_over_weight(&run(0.03)).unwrap() - 0.03).abs() < 1e-12);
        assert!(force_over_weight(&point(|_| {})).is_none());
        let runs = set(vec![
            (RunKind::GapWind15, Vehicle::EmsMg, 300.0, run(0.02)),
            (RunKind::GapWind15, Vehicle::EmsMg, 600.0, run(0.05)),
        ]);
        let o = Effort
            .evaluate(&plan(), &runs, &out_dir("gap-effort"))
            .unwrap();
        assert_eq!(o.findings[0].verdict, Verdict::Informative);
        assert!(
            o.findings[0].observed.contains("EMS-MG 0.0500"),
            "{}",
            o.findings[0].observed
        );
        assert_eq!(
            Effort.jobs(&plan()).unwrap().len(),
            2 * plan().speeds_kmh.len()
        );
    }
}
