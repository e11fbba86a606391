//! No wind, 150–600 km/h (Figs. 11–12): a_v,max and the mid-span acceleration against speed,
//! PID only. Also writes each vehicle's sweep as `sweep-nowind-<vehicle>.csv`.

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::{MIN_TREND_CORRELATION, contacts, correlation, max_y, min_y};
use super::{
    Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    compared_a_v_figure,
};
use crate::batch::{PointError, PointResult};
use crate::commands::sweep::write_csv;
use crate::figures::{Series, figure};
use crate::report::Figure;

/// The no-wind study.
pub struct NoWind;

const FIG11: &str = "fig11-av-v-nowind.png";
const FIG12: &str = "fig12-amid-v-nowind.png";

/// The curves the study judges, per vehicle (EMS-MG, EDS-MG).
struct Curves {
    a_v: [Vec<(f64, f64)>; 2],
    a_mid: [Vec<(f64, f64)>; 2],
    a_mid_low: [Vec<(f64, f64)>; 2],
}

impl Curves {
    fn of(runs: &ResultSet) -> Self {
        let c = |f: fn(&PointResult) -> f64| {
            Vehicle::COMPARED.map(|v| runs.curve(RunKind::NoWind, v, f))
        };
        Self {
            a_v: c(|p| p.metrics.a_v_max_mps2),
            a_mid: c(|p| p.metrics.a_mid_max_mps2),
            a_mid_low: c(|p| p.metrics.a_mid_max_le100hz_mps2),
        }
    }

    fn figures(&self, out: &Path) -> Result<Vec<Figure>> {
        let t11 = "a_v,max against speed, no wind (cf. Fig. 11)";
        let f11 = compared_a_v_figure(out, FIG11, t11, "v [km/h]", &self.a_v, true)?;
        let t12 = "largest mid-span acceleration, no wind (cf. Fig. 12)";
        let s12 = [
            Series::new("EMS-MG", self.a_mid[0].clone()),
            Series::new("EDS-MG", self.a_mid[1].clone()),
            Series::new("EMS-MG, modes <= 100 Hz", self.a_mid_low[0].clone()),
            Series::new("EDS-MG, modes <= 100 Hz", self.a_mid_low[1].clone()),
        ];
        let f12 = figure(out, FIG12, t12, "v [km/h]", "a_max [m/s²]", &s12, None)?;
        Ok(vec![f11, f12])
    }

    /// Speeds at which the EDS-MG's a_v,max is above the EMS-MG's.
    fn eds_higher(&self) -> usize {
        let [ems, eds] = &self.a_v;
        ems.iter().zip(eds).filter(|(a, b)| b.1 > a.1).count()
    }

    fn findings(&self) -> Vec<Finding> {
        let r_ems = correlation(&self.a_v[0]);
        let n = self.a_v[0].len();
        let eds_higher = self.eds_higher();
        let r_mid = correlation(&self.a_mid[0]);
        let (mid_ems, mid_eds) = (max_y(&self.a_mid[0]), max_y(&self.a_mid[1]));
        vec![
            Finding {
                figure: "Fig. 11".into(),
                claim: "a_v,max grows with speed; EDS-MG above EMS-MG".into(),
                observed: format!(
                    "EMS-MG corr(v, a_v,max) = {r_ems:.2}; EDS-MG higher at {eds_higher}/{n} speeds"
                ),
                // EDS-MG above at more than half the speeds
                verdict: Verdict::from_bool(r_ems > MIN_TREND_CORRELATION && eds_higher * 2 > n),
            },
            Finding {
                figure: "Fig. 12".into(),
                claim: "mid-span a_max grows with speed; EDS-MG above EMS-MG".into(),
                observed: format!(
                    "EMS-MG corr(v, a_max) = {r_mid:.2}; max EMS {mid_ems:.3} / EDS {mid_eds:.3} m/s²"
                ),
                verdict: Verdict::from_bool(r_mid > MIN_TREND_CORRELATION && mid_eds > mid_ems),
            },
        ]
    }
}

/// Write each vehicle's no-wind runs as a sweep CSV.
fn write_csvs(runs: &ResultSet, out: &Path) -> Result<()> {
    for v in Vehicle::COMPARED {
        let pts = runs.points(RunKind::NoWind, v);
        let xs: Vec<f64> = pts.iter().map(|(x, _)| *x).collect();
        let res: Vec<Result<PointResult, PointError>> =
            pts.iter().map(|(_, p)| Ok((*p).clone())).collect();
        write_csv(
            &out.join(format!("sweep-nowind-{}.csv", v.stem())),
            &xs,
            &res,
        )?;
    }
    Ok(())
}

impl Study for NoWind {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for &speed in &plan.speeds_kmh {
                jobs.push(plan.job(RunKind::NoWind, v, speed, |s| {
                    s.speed_kmh = speed;
                    s.wind.enabled = false;
                    s.controller.lqr.chi = 0.0;
                })?);
            }
        }
        Ok(jobs)
    }

    fn evaluate(&self, _plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let c = Curves::of(runs);
        let mut section = Section::new("No wind, 150–600 km/h (Figs. 11–12)");
        section.figures(c.figures(out)?);
        write_csvs(runs, out)?;
        let n_contacts = Vehicle::COMPARED
            .map(|v| contacts(runs.points(RunKind::NoWind, v).iter().map(|p| p.1)));
        section.paragraph(format!(
            "a_v,max: EMS-MG {:.3}–{:.3} m/s² (correlation with v {:.2}); EDS-MG {:.3}–{:.3} m/s², above EMS-MG at {} of {} speeds; \
             runs reaching contact: EMS-MG {}, EDS-MG {}. Mid-span acceleration (all modes) EMS-MG up to {:.3}, EDS-MG up to {:.3} m/s²; \
             limited to modes ≤ 100 Hz {:.3} / {:.3} m/s² (NOTES #20: the all-mode peak depends on the step and the scheme).",
            min_y(&c.a_v[0]),
            max_y(&c.a_v[0]),
            correlation(&c.a_v[0]),
            min_y(&c.a_v[1]),
            max_y(&c.a_v[1]),
            c.eds_higher(),
            c.a_v[0].len().min(c.a_v[1].len()),
            n_contacts[0],
            n_contacts[1],
            max_y(&c.a_mid[0]),
            max_y(&c.a_mid[1]),
            max_y(&c.a_mid_low[0]),
            max_y(&c.a_mid_low[1])
        ));
        Ok(Outcome {
            section,
            findings: c.findings(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{curve, out_dir, plan, set, verdicts};

    /// EMS-MG a_v,max = `slope`·v + 0.1, EDS-MG `eds_offset` above it; mid-span likewise.
    fn with(slope: f64, eds_offset: f64) -> Vec<Verdict> {
        let speeds = [150.0, 300.0, 450.0, 600.0];
        let ems: Vec<(f64, f64)> = speeds.iter().map(|v| (*v, 0.1 + slope * v)).collect();
        let eds: Vec<(f64, f64)> = ems.iter().map(|(v, a)| (*v, a + eds_offset)).collect();
        let set_both = |m: &mut maglev_plant::Metrics, a: f64| {
            m.a_v_max_mps2 = a;
            m.a_mid_max_mps2 = a;
        };
        let mut runs = curve(RunKind::NoWind, Vehicle::EmsMg, &ems, set_both);
        runs.extend(curve(RunKind::NoWind, Vehicle::EdsMg, &eds, set_both));
        let o = NoWind
            .evaluate(&plan(), &set(runs), &out_dir("no-wind"))
            .unwrap();
        verdicts(&o)
    }

    #[test]
    fn verdicts_follow_the_trend_and_the_order_of_the_vehicles() {
        use Verdict::*;
        assert_eq!(with(1e-4, 0.05), vec![Agrees, Agrees]);
        assert_eq!(
            with(-1e-4, 0.05),
            vec![Differs, Differs],
            "falling with speed"
        );
        assert_eq!(with(1e-4, -0.05), vec![Differs, Differs], "EDS-MG below");
    }
}
