//! Mean wind speed (Section 6.4, Fig. 16): a_v,max at 600 km/h against the mean wind speed U,
//! PID only.

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::{MIN_TREND_CORRELATION, correlation, y_at};
use super::{
    Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    compared_a_v_figure,
};

/// The strongest mean wind compared with calm air [m/s].
pub const STRONGEST_WIND_MPS: f64 = 40.0;

const FIG16: &str = "fig16-wind-speed.png";

/// The wind-speed study.
pub struct WindSpeed;

impl Study for WindSpeed {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for &u in &plan.winds_mps {
                jobs.push(plan.job(RunKind::WindSpeed, v, u, |s| {
                    s.speed_kmh = 600.0;
                    s.wind.enabled = true;
                    s.wind.mean_speed_mps = u;
                    s.controller.lqr.chi = 0.0;
                })?);
            }
        }
        Ok(jobs)
    }

    fn evaluate(&self, _plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let curves = Vehicle::COMPARED
            .map(|v| runs.curve(RunKind::WindSpeed, v, |p| p.metrics.a_v_max_mps2));
        let title = "a_v,max against mean wind speed U, 600 km/h (cf. Fig. 16)";
        let fig = compared_a_v_figure(out, FIG16, title, "U [m/s]", &curves, true)?;
        let mut section = Section::new("Mean wind speed (Section 6.4, Fig. 16)");
        section.figures(vec![fig]);
        let mut findings = Vec::new();
        for (v, c) in Vehicle::COMPARED.into_iter().zip(&curves) {
            let r = correlation(c);
            let (calm, strong) = (y_at(c, 0.0), y_at(c, STRONGEST_WIND_MPS));
            section.paragraph(format!(
                "{}: a_v,max {calm:.3} m/s² at U = 0, {strong:.3} at U = 40 m/s (corr {r:.2}).",
                v.name()
            ));
            findings.push(Finding {
                figure: format!("Fig. 16 {}", v.name()),
                claim: "higher U amplifies a_v,max".into(),
                observed: format!("a(U=40)/a(U=0) = {:.2}, corr {r:.2}", strong / calm),
                verdict: Verdict::from_bool(r > MIN_TREND_CORRELATION && strong > calm),
            });
        }
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{curve, out_dir, plan, set, verdicts};

    /// EMS-MG a_v,max = 0.1 + `slope`·U; EDS-MG rising.
    fn with(slope: f64) -> Vec<Verdict> {
        let winds = plan().winds_mps;
        let ems: Vec<(f64, f64)> = winds.iter().map(|u| (*u, 0.1 + slope * u)).collect();
        let eds: Vec<(f64, f64)> = winds.iter().map(|u| (*u, 0.1 + 0.01 * u)).collect();
        let a_v = |m: &mut maglev_plant::Metrics, a: f64| m.a_v_max_mps2 = a;
        let mut runs = curve(RunKind::WindSpeed, Vehicle::EmsMg, &ems, a_v);
        runs.extend(curve(RunKind::WindSpeed, Vehicle::EdsMg, &eds, a_v));
        let o = WindSpeed
            .evaluate(&plan(), &set(runs), &out_dir("wind-speed"))
            .unwrap();
        verdicts(&o)
    }

    #[test]
    fn verdict_follows_the_trend_with_u() {
        use Verdict::*;
        assert_eq!(with(0.01), vec![Agrees, Agrees]);
        assert_eq!(with(-0.001), vec![Differs, Agrees]);
    }
}
