//! Time histories at 350 km/h, U = 15 m/s, with and without the LQR (Figs. 20–21), the gaps of
//! the first and last magnet (not in the paper, NOTES #8), and the drift summary over every run.

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::stats::contacts;
use super::wind_lqr::{PAPER_CHI, WIND_MPS};
use super::{
    Finding, History, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    history,
};
use crate::batch::PointResult;
use crate::figures::{Series, figure};

/// Speed of the time histories [km/h].
pub const SPEED_KMH: f64 = 350.0;

/// The time-history study.
pub struct Histories;

/// The paper's figure number of a vehicle's time history.
fn fig_number(v: Vehicle) -> u32 {
    if v == Vehicle::EdsMg { 20 } else { 21 }
}

/// Largest |y|.
fn peak(y: &[f64]) -> f64 {
    y.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

/// The acceleration and gap curves of one vehicle's runs, and the acceleration peaks (in run
/// order: without, then with the LQR).
fn curves(runs: &[(f64, &PointResult)]) -> (Vec<Series>, Vec<Series>, Vec<f64>) {
    let (mut acc, mut gaps, mut peaks) = (Vec::new(), Vec::new(), Vec::new());
    for (chi, p) in runs {
        let label = if *chi > 0.0 {
            "PID + LQR χ=100"
        } else {
            "PID only"
        };
        if let Some((t, y)) = history::of(p, History::CarAccel) {
            acc.push(Series::line(
                label,
                t.iter().copied().zip(y.iter().copied()).collect(),
            ));
            peaks.push(peak(y));
        }
        for h in History::end_gaps(p) {
            if let Some((t, g)) = history::of(p, h) {
                let pts = t.iter().copied().zip(g.iter().map(|g| g * 1e3)).collect();
                gaps.push(Series::line(format!("{label}, {}", h.column()), pts));
            }
        }
    }
    (acc, gaps, peaks)
}

/// Figures, paragraph and finding of one vehicle.
fn vehicle(v: Vehicle, runs: &ResultSet, out: &Path, section: &mut Section) -> Result<Finding> {
    let (name, stem, n) = (v.name(), v.stem(), fig_number(v));
    let (acc, gaps, peaks) = curves(&runs.points(RunKind::History, v));
    let acc_file = format!("fig{n}-{stem}-accel.png");
    let acc_title = format!("{name}: car midpoint acceleration, 350 km/h (cf. Fig. {n})");
    let acc_fig = figure(
        out,
        &acc_file,
        &acc_title,
        "t [s]",
        "ü_v [m/s²]",
        &acc,
        None,
    )?;
    let gap_file = format!("gaps-{stem}.png");
    let gap_title = format!("{name}: gaps of the first and last magnet, 350 km/h");
    let gap_fig = figure(out, &gap_file, &gap_title, "t [s]", "h [mm]", &gaps, None)?;
    section.figures(vec![acc_fig, gap_fig]);
    let reduction = if let [without, with] = peaks[..] {
        section.paragraph(format!(
            "{name}: peak abs(ü_v) {without:.3} m/s² without, {with:.3} m/s² with the LQR ({:.0} %).",
            100.0 * with / without
        ));
        with / without
    } else {
        f64::NAN
    };
    Ok(Finding {
        figure: format!("Fig. {n} {name}"),
        claim: "the LQR suppresses the car's acceleration (more for EDS-MG)".into(),
        observed: format!("peak abs(ü_v) with/without LQR = {reduction:.2}"),
        verdict: Verdict::from_bool(reduction < 1.0),
    })
}

/// The drift summary over every run of the reproduction (NOTES #8).
fn drift(plan: &Plan, runs: &ResultSet) -> String {
    let gap_min_mm = |v: Vehicle| {
        runs.ok_of(v)
            .map(|p| p.metrics.gap_min_m)
            .fold(f64::INFINITY, f64::min)
            * 1e3
    };
    let all: Vec<&PointResult> = runs.ok().collect();
    format!(
        "The PID regulates γ = i/h, i.e. the force, not the gap (NOTES #8): a steady lift makes the car drift. \
         Smallest gap over all runs: EMS-MG {:.2} mm (h0 = {:.0} mm), EDS-MG {:.2} mm (h0 = {:.0} mm); \
         runs with a contact event: {} of {}; runs in which the controller's safety logic acted (implausible \
         gap or current: fault bits, hold, ramp to the safe voltage): {} of {}. A trip is the controller's defined \
         reaction to the drift, and the acceleration peaks it causes dominate a_v,max in those runs.",
        gap_min_mm(Vehicle::EmsMg),
        plan.ems.magnets.nominal_gap_m * 1e3,
        gap_min_mm(Vehicle::EdsMg),
        plan.eds.magnets.nominal_gap_m * 1e3,
        contacts(all.iter().copied()),
        all.len(),
        all.iter().filter(|p| p.safety_trip_s.is_some()).count(),
        all.len()
    )
}

impl Study for Histories {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for chi in [0.0, PAPER_CHI] {
                jobs.push(plan.job(RunKind::History, v, chi, |s| {
                    s.speed_kmh = SPEED_KMH;
                    s.wind.enabled = true;
                    s.wind.mean_speed_mps = WIND_MPS;
                    s.controller.lqr.chi = chi;
                })?);
            }
        }
        Ok(jobs)
    }

    fn histories(&self) -> Vec<History> {
        std::iter::once(History::CarAccel)
            .chain(History::gaps())
            .collect()
    }

    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new(
            "Time histories at 350 km/h, U = 15 m/s (Figs. 20–21) and the gaps (NOTES #8)",
        );
        let mut findings = Vec::new();
        for v in Vehicle::COMPARED {
            findings.push(vehicle(v, runs, out, &mut section)?);
        }
        section.paragraph(drift(plan, runs));
        Ok(Outcome { section, findings })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{out_dir, plan, point, set, verdicts};

    /// A run whose ü_v peaks at `peak` and whose four gaps are recorded.
    fn run(peak: f64) -> PointResult {
        let mut p = point(|_| {});
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = (0..10).map(|i| peak * i as f64 / 9.0).collect();
        p.histories.push((History::CarAccel.column(), t.clone(), y));
        for k in 1..=4 {
            p.histories
                .push((History::Gap(k).column(), t.clone(), vec![0.02; 10]));
        }
        p
    }

    fn with(ems_lqr_peak: f64) -> (Vec<Verdict>, Section) {
        let runs = set(vec![
            (RunKind::History, Vehicle::EmsMg, 0.0, run(1.0)),
            (RunKind::History, Vehicle::EmsMg, 100.0, run(ems_lqr_peak)),
            (RunKind::History, Vehicle::EdsMg, 0.0, run(1.0)),
            (RunKind::History, Vehicle::EdsMg, 100.0, run(0.5)),
        ]);
        let o = Histories
            .evaluate(&plan(), &runs, &out_dir("histories"))
            .unwrap();
        (verdicts(&o), o.section)
    }

    #[test]
    fn verdict_flips_when_the_lqr_stops_reducing_the_peak() {
        use Verdict::*;
        assert_eq!(with(0.9).0, vec![Agrees, Agrees]);
        assert_eq!(with(1.1).0, vec![Differs, Agrees]);
    }

    #[test]
    fn gap_figure_shows_the_first_and_last_magnet() {
        let runs = [(0.0, run(1.0))];
        let refs: Vec<(f64, &PointResult)> = runs.iter().map(|(x, p)| (*x, p)).collect();
        let (_, gaps, peaks) = curves(&refs);
        let labels: Vec<&str> = gaps.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["PID only, gap1_m", "PID only, gap4_m"]);
        assert_eq!(peaks, vec![1.0]);
        let (_, section) = with(0.9);
        assert!(
            matches!(&section.blocks[0], crate::report::Block::Figures(f) if f[0].file == "fig21-ems-mg-accel.png")
        );
    }
}
