//! TR06 verification (Section 5, Figs. 7–8): one crossing at 400 km/h; the mid-span deflection
//! against the car's weight as a static uniform load over its length.

use crate::studies::JobError;
use std::ops::Range;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;
use maglev_scenario::Scenario;
use maglev_scenario::VehicleDerived;

use super::{
    Finding, History, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    history,
};
use crate::figures::{Series, figure};
use crate::report::Figure;

/// Dynamic factor (largest deflection / static deflection) accepted as "the model simulates the
/// crossing": 400 km/h is well below the critical speed, so near 1.
pub const DYNAMIC_FACTOR: Range<f64> = 0.8..1.6;

const FIG07: &str = "fig07-tr06-midspan.png";
const FIG08: &str = "fig08-tr06-accel.png";

/// The TR06 study.
pub struct Tr06;

/// Static mid-span deflection [m] of a simply supported span under the car's weight spread
/// uniformly over its length (centred on the span).
pub fn static_deflection_m(s: &Scenario) -> f64 {
    let d = VehicleDerived::from_scenario(s);
    let g = &s.guideway;
    let q = d.weight_n / s.vehicle.length_m;
    let (l, c) = (g.span_length_m, s.vehicle.length_m.min(g.span_length_m));
    q * c * (8.0 * l.powi(3) - 4.0 * l * c * c + c.powi(3)) / (384.0 * g.flexural_rigidity_nm2)
}

impl Study for Tr06 {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        Ok(vec![plan.job(
            RunKind::Tr06,
            Vehicle::Tr06,
            plan.tr06.speed_kmh,
            |_| {},
        )?])
    }

    fn histories(&self) -> Vec<History> {
        vec![History::CarAccel, History::Span1MidDisp]
    }

    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new("TR06 verification (Section 5, Figs. 7–8, 400 km/h)");
        let points = runs.points(RunKind::Tr06, Vehicle::Tr06);
        let Some((_, p)) = points.first() else {
            return Ok(Outcome {
                section,
                findings: Vec::new(),
            });
        };
        let fig07 = "TR06: mid-span deflection (cf. Fig. 7)";
        if let Some((t, y)) = history::of(p, History::Span1MidDisp) {
            let pts: Vec<(f64, f64)> = t.iter().zip(y).map(|(a, b)| (*a, b * 1e3)).collect();
            let s = [Series::line("this model", pts)];
            figure(out, FIG07, fig07, "t [s]", "u(L/2) [mm] (+ up)", &s, None)?;
        }
        let fig08 = "TR06: car midpoint acceleration (cf. Fig. 8)";
        if let Some((t, y)) = history::of(p, History::CarAccel) {
            let pts: Vec<(f64, f64)> = t.iter().copied().zip(y.iter().copied()).collect();
            let s = [Series::line("this model", pts)];
            figure(out, FIG08, fig08, "t [s]", "ü_v [m/s²]", &s, None)?;
        }
        section.figures(vec![Figure::new(FIG07, fig07), Figure::new(FIG08, fig08)]);
        let tr06 = &plan.tr06;
        let static_m = static_deflection_m(tr06);
        let dyn_m = p.metrics.mid_disp_max_m;
        let crossing_s =
            (tr06.guideway.span_length_m + tr06.vehicle.length_m) / (tr06.speed_kmh / 3.6);
        section.paragraph(format!(
            "Largest mid-span deflection {:.2} mm; the car's weight as a static uniform load over its length gives {:.2} mm \
             (dynamic factor {:.2}); largest car acceleration a_v,max = {:.3} m/s², gap range {:.2}–{:.2} mm. \
             The paper's Figs. 7–8 are not in the text, so only their shape can be compared by eye: \
             a single deflection bowl lasting the crossing time ({:.2} s) and car accelerations of order 0.1 m/s².",
            dyn_m * 1e3,
            static_m * 1e3,
            dyn_m / static_m,
            p.metrics.a_v_max_mps2,
            p.metrics.gap_min_m * 1e3,
            p.metrics.gap_max_m * 1e3,
            crossing_s
        ));
        let finding = Finding {
            figure: "Figs. 7–8 TR06".into(),
            claim: "the model simulates the TR06 crossing".into(),
            observed: format!(
                "max deflection {:.2} mm vs static {:.2} mm (×{:.2}); a_v,max {:.3} m/s²",
                dyn_m * 1e3,
                static_m * 1e3,
                dyn_m / static_m,
                p.metrics.a_v_max_mps2
            ),
            verdict: Verdict::from_bool(DYNAMIC_FACTOR.contains(&(dyn_m / static_m))),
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
    use crate::studies::testing::{out_dir, plan, point, set, verdicts};

    #[test]
    fn verdict_follows_the_dynamic_factor() {
        let plan = plan();
        let out = out_dir("tr06");
        let static_m = static_deflection_m(&plan.tr06);
        let with = |factor: f64| {
            let p = point(|m| m.mid_disp_max_m = factor * static_m);
            let runs = set(vec![(RunKind::Tr06, Vehicle::Tr06, 400.0, p)]);
            verdicts(&Tr06.evaluate(&plan, &runs, &out).unwrap())
        };
        assert_eq!(with(1.1), vec![Verdict::Agrees]);
        assert_eq!(with(DYNAMIC_FACTOR.end + 0.01), vec![Verdict::Differs]);
        assert_eq!(with(DYNAMIC_FACTOR.start - 0.01), vec![Verdict::Differs]);
        // no run, no finding (and no figure asked for)
        let none = Tr06.evaluate(&plan, &ResultSet::default(), &out).unwrap();
        assert!(none.findings.is_empty() && none.section.blocks.is_empty());
    }
}
