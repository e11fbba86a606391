//! Transition length (Section 6.3, Fig. 14): a_v,max at 600 km/h in calm air (U + w = 0, the
//! car's own speed only) against the length L_w of the wind's ramp, in spans.

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::y_at;
use super::{
    Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    compared_a_v_figure,
};

/// Transition lengths L_w/L run.
pub const TRANSITIONS: [f64; 8] = [0.0, 1.0, 3.0, 5.0, 7.0, 10.0, 11.0, 12.0];
/// a(L_w = 0)/a(12 L) above this: "L_w = 0 amplifies a_v,max".
pub const MIN_AMPLIFICATION: f64 = 1.1;
/// |a(11 L) − a(12 L)|/a(12 L) below this: "converged by 12 L".
pub const CONVERGED_WITHIN: f64 = 0.1;

const FIG14: &str = "fig14-transition.png";

/// The transition-length study.
pub struct Transition;

/// The finding for one vehicle from a_v,max at L_w = 0, 11 L and 12 L.
fn finding(v: Vehicle, a0: f64, a11: f64, a12: f64) -> Finding {
    Finding {
        figure: format!("Fig. 14 {}", v.name()),
        claim: "L_w = 0 amplifies a_v,max; it converges by L_w = 12 L".into(),
        observed: format!(
            "a(0)/a(12L) = {:.2}, abs(a(11L) − a(12L))/a(12L) = {:.1} %",
            a0 / a12,
            100.0 * (a11 - a12).abs() / a12
        ),
        verdict: Verdict::from_bool(
            a0 / a12 > MIN_AMPLIFICATION && (a11 - a12).abs() / a12 < CONVERGED_WITHIN,
        ),
    }
}

impl Study for Transition {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for lw in TRANSITIONS {
                jobs.push(plan.job(RunKind::Transition, v, lw, |s| {
                    s.speed_kmh = 600.0;
                    s.wind.enabled = true;
                    s.wind.mean_speed_mps = 0.0;
                    s.wind.turbulence = false;
                    s.wind.transition_length_spans = lw;
                    s.controller.lqr.chi = 0.0;
                })?);
            }
        }
        Ok(jobs)
    }

    fn evaluate(&self, _plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let curves = Vehicle::COMPARED
            .map(|v| runs.curve(RunKind::Transition, v, |p| p.metrics.a_v_max_mps2));
        let title = "a_v,max against L_w/L, 600 km/h, calm air (cf. Fig. 14)";
        let fig = compared_a_v_figure(out, FIG14, title, "L_w / L", &curves, false)?;
        let mut section = Section::new("Transition length (Section 6.3, Fig. 14)");
        section.figures(vec![fig]);
        let mut findings = Vec::new();
        for (v, c) in Vehicle::COMPARED.into_iter().zip(&curves) {
            let (a0, a11, a12) = (y_at(c, 0.0), y_at(c, 11.0), y_at(c, 12.0));
            section.paragraph(format!(
                "{}: a_v,max {a0:.3} m/s² at L_w = 0, {a11:.3} at 11 L, {a12:.3} at 12 L.",
                v.name()
            ));
            findings.push(finding(v, a0, a11, a12));
        }
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{curve, out_dir, plan, set, verdicts};

    /// EMS-MG: a(0) = `a0`, a(11 L) = `a11`, 0.1 elsewhere; EDS-MG always agreeing.
    fn with(a0: f64, a11: f64) -> Vec<Verdict> {
        let ems: Vec<(f64, f64)> = TRANSITIONS
            .iter()
            .map(|&x| {
                (
                    x,
                    if x == 0.0 {
                        a0
                    } else if x == 11.0 {
                        a11
                    } else {
                        0.1
                    },
                )
            })
            .collect();
        let eds: Vec<(f64, f64)> = TRANSITIONS
            .iter()
            .map(|&x| (x, if x == 0.0 { 0.3 } else { 0.1 }))
            .collect();
        let a_v = |m: &mut maglev_plant::Metrics, a: f64| m.a_v_max_mps2 = a;
        let mut runs = curve(RunKind::Transition, Vehicle::EmsMg, &ems, a_v);
        runs.extend(curve(RunKind::Transition, Vehicle::EdsMg, &eds, a_v));
        let o = Transition
            .evaluate(&plan(), &set(runs), &out_dir("transition"))
            .unwrap();
        verdicts(&o)
    }

    #[test]
    fn verdict_flips_at_amplification_and_convergence() {
        use Verdict::*;
        assert_eq!(with(0.2, 0.1), vec![Agrees, Agrees]);
        assert_eq!(
            with(0.1 * MIN_AMPLIFICATION - 1e-3, 0.1),
            vec![Differs, Agrees]
        );
        assert_eq!(
            with(0.2, 0.1 * (1.0 + CONVERGED_WITHIN) + 1e-3),
            vec![Differs, Agrees]
        );
    }
}
