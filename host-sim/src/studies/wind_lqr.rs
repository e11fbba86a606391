//! Wind U = 15 m/s with and without the LQR (Sections 6.5–6.6, Figs. 17–19): a_v,max and the
//! mid-span acceleration against speed, compared with the no-wind runs (of [`super::no_wind`]),
//! and the LQR effort g_max/f0.

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::{max_y, mean, ratios, y_at};
use super::{
    COMFORT_MPS2, Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle,
    Verdict, comfort_line,
};
use crate::batch::PointResult;
use crate::figures::{Series, figure};
use crate::report::Figure;

/// Mean wind speed of the study [m/s].
pub const WIND_MPS: f64 = 15.0;
/// The paper's LQR weight χ [N/m].
pub const PAPER_CHI: f64 = 100.0;
/// Mean wind/no-wind a_v,max ratio above this: "aerodynamic forces amplify a_v,max".
pub const MIN_WIND_AMPLIFICATION: f64 = 1.05;
/// "Above 400 km/h" of the claim [km/h].
pub const HIGH_SPEED_KMH: f64 = 400.0;

/// The wind with/without LQR study.
pub struct WindLqr;

type Pair = [Vec<(f64, f64)>; 2];

/// The curves of the study, per vehicle (EMS-MG, EDS-MG).
struct Curves {
    no_wind: Pair,
    wind: Pair,
    lqr: Pair,
    mid_wind: Pair,
    mid_lqr: Pair,
    g_max: Pair,
}

impl Curves {
    fn of(runs: &ResultSet) -> Self {
        let c = |kind: RunKind, f: fn(&PointResult) -> f64| {
            Vehicle::COMPARED.map(|v| runs.curve(kind, v, f))
        };
        let a_v = |p: &PointResult| p.metrics.a_v_max_mps2;
        let a_mid = |p: &PointResult| p.metrics.a_mid_max_mps2;
        Self {
            no_wind: c(RunKind::NoWind, a_v),
            wind: c(RunKind::WindNoLqr, a_v),
            lqr: c(RunKind::WindLqr, a_v),
            mid_wind: c(RunKind::WindNoLqr, a_mid),
            mid_lqr: c(RunKind::WindLqr, a_mid),
            g_max: c(RunKind::WindLqr, |p| p.metrics.g_max_over_f0),
        }
    }

    fn figures(&self, out: &Path) -> Result<Vec<Figure>> {
        let s = |label: &str, c: &Vec<(f64, f64)>| Series::new(label, c.clone());
        let t17 = "a_v,max against speed, U = 15 m/s (cf. Fig. 17)";
        let s17 = [
            s("EMS-MG no wind", &self.no_wind[0]),
            s("EDS-MG no wind", &self.no_wind[1]),
            s("EMS-MG wind", &self.wind[0]),
            s("EDS-MG wind", &self.wind[1]),
            s("EMS-MG wind + LQR χ=100", &self.lqr[0]),
            s("EDS-MG wind + LQR χ=100", &self.lqr[1]),
        ];
        let comfort = comfort_line();
        let f17 = "fig17-av-v-wind.png";
        let f17 = figure(
            out,
            f17,
            t17,
            "v [km/h]",
            "a_v,max [m/s²]",
            &s17,
            Some(&comfort),
        )?;
        let t18 = "largest mid-span acceleration, U = 15 m/s (cf. Fig. 18)";
        let s18 = [
            s("EMS-MG wind", &self.mid_wind[0]),
            s("EDS-MG wind", &self.mid_wind[1]),
            s("EMS-MG wind + LQR", &self.mid_lqr[0]),
            s("EDS-MG wind + LQR", &self.mid_lqr[1]),
        ];
        let f18 = "fig18-amid-v-wind.png";
        let f18 = figure(out, f18, t18, "v [km/h]", "a_max [m/s²]", &s18, None)?;
        let t19 = "LQR effort g_max/f0, χ = 100, U = 15 m/s (cf. Fig. 19)";
        let s19 = [s("EMS-MG", &self.g_max[0]), s("EDS-MG", &self.g_max[1])];
        let f19 = "fig19-gmax.png";
        let f19 = figure(out, f19, t19, "v [km/h]", "g_max / f0 [-]", &s19, None)?;
        Ok(vec![f17, f18, f19])
    }

    /// The paragraph and the two Fig. 17 findings of vehicle `i` of [`Vehicle::COMPARED`].
    fn vehicle(&self, i: usize) -> (String, [Finding; 2]) {
        let name = Vehicle::COMPARED[i].name();
        let amp_pts = ratios(&self.wind[i], &self.no_wind[i]);
        let amp: Vec<f64> = amp_pts.iter().map(|p| p.1).collect();
        let amp_hi = amp_pts
            .iter()
            .filter(|p| p.0 >= HIGH_SPEED_KMH)
            .map(|p| p.1)
            .fold(0.0, f64::max);
        let red: Vec<f64> = ratios(&self.lqr[i], &self.wind[i])
            .iter()
            .map(|p| p.1)
            .collect();
        let lqr_max = max_y(&self.lqr[i]);
        let within = lqr_max <= COMFORT_MPS2;
        let text = format!(
            "{name}: wind/no-wind a_v,max ratio {:.2} on average, up to {:.2} at ≥ 400 km/h; with the LQR a_v,max is {:.0} % of the no-LQR value on average, \
             at most {:.3} m/s² ({} the 0.05 g limit); no-LQR a_v,max at 600 km/h {:.3} m/s²; g_max/f0 up to {:.4}.",
            mean(&amp),
            amp_hi,
            100.0 * mean(&red),
            lqr_max,
            if within { "within" } else { "above" },
            y_at(&self.wind[i], 600.0),
            max_y(&self.g_max[i])
        );
        let wind = Finding {
            figure: format!("Fig. 17 {name}"),
            claim: "aerodynamic forces amplify a_v,max, EDS-MG most above 400 km/h".into(),
            observed: format!(
                "wind/no-wind ratio mean {:.2}, max ≥ 400 km/h {:.2}",
                mean(&amp),
                amp_hi
            ),
            verdict: Verdict::from_bool(mean(&amp) > MIN_WIND_AMPLIFICATION),
        };
        let lqr = Finding {
            figure: format!("Fig. 17 LQR {name}"),
            claim: "the LQR (χ = 100) keeps a_v,max within 0.05 g".into(),
            observed: format!(
                "max a_v,max with LQR {:.3} m/s² (mean ratio to no-LQR {:.2})",
                lqr_max,
                mean(&red)
            ),
            verdict: Verdict::from_bool(within && mean(&red) < 1.0),
        };
        (text, [wind, lqr])
    }

    fn fig19(&self) -> Finding {
        let (ems, eds) = (max_y(&self.g_max[0]), max_y(&self.g_max[1]));
        Finding {
            figure: "Fig. 19".into(),
            claim: "EDS-MG needs a larger g_max/f0 than EMS-MG".into(),
            observed: format!("max g_max/f0: EMS-MG {ems:.4}, EDS-MG {eds:.4}"),
            verdict: Verdict::from_bool(eds > ems),
        }
    }
}

impl Study for WindLqr {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for &speed in &plan.speeds_kmh {
                for (kind, chi) in [(RunKind::WindNoLqr, 0.0), (RunKind::WindLqr, PAPER_CHI)] {
                    jobs.push(plan.job(kind, v, speed, |s| {
                        s.speed_kmh = speed;
                        s.wind.enabled = true;
                        s.wind.mean_speed_mps = WIND_MPS;
                        s.controller.lqr.chi = chi;
                    })?);
                }
            }
        }
        Ok(jobs)
    }

    fn evaluate(&self, _plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let c = Curves::of(runs);
        let mut section = Section::new(
            "Wind U = 15 m/s, with and without the LQR (Sections 6.5–6.6, Figs. 17–19)",
        );
        section.figures(c.figures(out)?);
        let mut findings = Vec::new();
        for i in 0..Vehicle::COMPARED.len() {
            let (text, f) = c.vehicle(i);
            section.paragraph(text);
            findings.extend(f);
        }
        findings.push(c.fig19());
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{curve, out_dir, plan, set, verdicts};

    /// Both vehicles: no wind 0.1, wind `wind`, LQR `lqr` (a_v,max, every speed); g_max/f0 of
    /// the EDS-MG `eds_g` against the EMS-MG's 0.01.
    fn with(wind: f64, lqr: f64, eds_g: f64) -> Vec<Verdict> {
        let speeds = plan().speeds_kmh;
        let flat = |y: f64| speeds.iter().map(|v| (*v, y)).collect::<Vec<_>>();
        let mut runs = Vec::new();
        for (v, g) in [(Vehicle::EmsMg, 0.01), (Vehicle::EdsMg, eds_g)] {
            let a_v = |m: &mut maglev_plant::Metrics, a: f64| m.a_v_max_mps2 = a;
            runs.extend(curve(RunKind::NoWind, v, &flat(0.1), a_v));
            runs.extend(curve(RunKind::WindNoLqr, v, &flat(wind), a_v));
            runs.extend(curve(RunKind::WindLqr, v, &flat(lqr), |m, a| {
                m.a_v_max_mps2 = a;
                m.g_max_over_f0 = g;
            }));
        }
        let o = WindLqr
            .evaluate(&plan(), &set(runs), &out_dir("wind-lqr"))
            .unwrap();
        verdicts(&o)
    }

    #[test]
    fn verdicts_flip_at_amplification_comfort_and_effort() {
        use Verdict::*;
        let all = vec![Agrees; 5];
        assert_eq!(with(0.2, 0.15, 0.02), all);
        let weak = 0.1 * MIN_WIND_AMPLIFICATION - 1e-3;
        assert_eq!(
            with(weak, 0.09, 0.02),
            vec![Differs, Agrees, Differs, Agrees, Agrees]
        );
        let over = COMFORT_MPS2 + 0.01;
        assert_eq!(
            with(over + 0.1, over, 0.02),
            vec![Agrees, Differs, Agrees, Differs, Agrees]
        );
        assert_eq!(with(0.2, 0.15, 0.005)[4], Differs);
    }
}
