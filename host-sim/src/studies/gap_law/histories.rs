//! The gaps of both laws at 350 km/h (the paper's history speed) and 600 km/h, U = 15 m/s: the
//! paper law regulates the force and drifts (NOTES #8), the gap law holds the gap. And the two
//! laws at 600 km/h, U = 15 m/s in one table (a_v,max, gap extremes, trips, contacts), the paper
//! law with and without the LQR actuator (χ = 100 N/m, from the paper study's run when the grid
//! holds 600 km/h).

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::{BOUND_SPEED_KMH, WINDS_MPS, gap_job, set_conditions};
use crate::batch::PointResult;
use crate::figures::{Series, figure};
use crate::report::{Figure, Table};
use crate::studies::histories::SPEED_KMH as PAPER_HISTORY_KMH;
use crate::studies::{
    Finding, History, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict,
    history,
};

/// The history study of the gap law.
pub struct Histories;

/// The speeds of the histories [km/h].
pub const SPEEDS_KMH: [f64; 2] = [PAPER_HISTORY_KMH, BOUND_SPEED_KMH];

/// The gaps of the first and last magnet of a run [mm] against t [s], labelled `law`.
fn end_gaps(law: &str, p: &PointResult) -> Vec<Series> {
    History::end_gaps(p)
        .into_iter()
        .filter_map(|h| history::of(p, h).map(|(t, g)| (h, t, g)))
        .map(|(h, t, g)| {
            let pts = t.iter().copied().zip(g.iter().map(|g| g * 1e3)).collect();
            Series::line(format!("{law}, {}", h.column()), pts)
        })
        .collect()
}

/// The run of `kind` for `v` at `speed_kmh`, if it succeeded.
fn run_at(runs: &ResultSet, kind: RunKind, v: Vehicle, speed_kmh: f64) -> Option<&PointResult> {
    runs.points(kind, v)
        .into_iter()
        .find(|(x, _)| (x - speed_kmh).abs() < 1e-9)
        .map(|(_, p)| p)
}

/// One figure: both laws' end gaps of `v` at `speed_kmh`.
fn figure_of(v: Vehicle, speed_kmh: f64, runs: &ResultSet, out: &Path) -> Result<Figure> {
    let mut series = Vec::new();
    for (law, kind) in [
        ("paper law", RunKind::PaperHistory),
        ("gap law", RunKind::GapHistory),
    ] {
        if let Some(p) = run_at(runs, kind, v, speed_kmh) {
            series.extend(end_gaps(law, p));
        }
    }
    let file = format!("gaplaw-gaps-{}-{speed_kmh:.0}.png", v.stem());
    let title = format!(
        "{}: gaps of the first and last magnet, {speed_kmh:.0} km/h, U = {} m/s",
        v.name(),
        WINDS_MPS[0]
    );
    Ok(figure(
        out, &file, &title, "t [s]", "h [mm]", &series, None,
    )?)
}

/// The 600 km/h table: per vehicle, the paper law (PID), the paper law + LQR χ = 100 (when
/// run) and the gap law.
fn table(runs: &ResultSet) -> Table {
    let mut t = Table::new([
        "vehicle",
        "law",
        "a_v,max [m/s²]",
        "gap min [mm]",
        "gap max [mm]",
        "safety trip",
        "contact",
    ]);
    let rows = [
        ("paper law (PID, Eq. 5)", RunKind::PaperHistory),
        ("paper law + LQR χ = 100 (Eq. 14)", RunKind::WindLqr),
        ("gap law", RunKind::GapHistory),
    ];
    for v in Vehicle::COMPARED {
        for (law, kind) in rows {
            let Some(p) = run_at(runs, kind, v, BOUND_SPEED_KMH) else {
                continue;
            };
            let m = &p.metrics;
            let trip = match p.safety_trip_s {
                Some(s) => format!("at {s:.2} s"),
                None => "no".into(),
            };
            t.row([
                v.name().to_string(),
                law.to_string(),
                format!("{:.3}", m.a_v_max_mps2),
                format!("{:.2}", m.gap_min_m * 1e3),
                format!("{:.2}", m.gap_max_m * 1e3),
                trip,
                if m.contact() { "**yes**" } else { "no" }.to_string(),
            ]);
        }
    }
    t
}

/// The drift of each law at the history speeds: the largest |h − h0| [mm] per law, vehicle.
fn drift_finding(plan: &Plan, runs: &ResultSet) -> Finding {
    let worst = |kind: RunKind, v: Vehicle| {
        let h0 = plan.gap_scenario(v).magnets.nominal_gap_m;
        runs.points(kind, v)
            .into_iter()
            .map(|(_, p)| {
                (p.metrics.gap_max_m - h0)
                    .abs()
                    .max((p.metrics.gap_min_m - h0).abs())
            })
            .fold(f64::NAN, f64::max)
    };
    let text = |kind: RunKind| {
        Vehicle::COMPARED
            .map(|v| format!("{} {:.2} mm", v.name(), worst(kind, v) * 1e3))
            .join(", ")
    };
    let smaller = Vehicle::COMPARED
        .iter()
        .all(|&v| worst(RunKind::GapHistory, v) < worst(RunKind::PaperHistory, v));
    Finding {
        figure: "Gap law: histories".into(),
        claim: format!(
            "at {PAPER_HISTORY_KMH:.0} and {BOUND_SPEED_KMH:.0} km/h, U = 15 m/s the gap law holds the gap the paper law lets drift"
        ),
        observed: format!(
            "largest |h − h0|: paper law {}; gap law {}",
            text(RunKind::PaperHistory),
            text(RunKind::GapHistory)
        ),
        verdict: Verdict::from_bool(smaller),
    }
}

impl Study for Histories {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for speed in SPEEDS_KMH {
                jobs.push(plan.job(RunKind::PaperHistory, v, speed, |s| {
                    set_conditions(s, speed, Some(WINDS_MPS[0]))
                })?);
                jobs.push(gap_job(plan, RunKind::GapHistory, v, speed)?);
            }
        }
        Ok(jobs)
    }

    fn histories(&self) -> Vec<History> {
        History::gaps().collect()
    }

    fn own_batch(&self) -> bool {
        true
    }

    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new(format!(
            "Gap-holding law beside the paper's law: gap histories and {BOUND_SPEED_KMH:.0} km/h, U = {} m/s",
            WINDS_MPS[0]
        ));
        let mut figs = Vec::new();
        for v in Vehicle::COMPARED {
            for speed in SPEEDS_KMH {
                figs.push(figure_of(v, speed, runs, out)?);
            }
        }
        section.figures(figs);
        section.paragraph(format!(
            "The paper law at {BOUND_SPEED_KMH:.0} km/h, U = {} m/s against the gap law (PID only and with \
             the paper's LQR actuator; the gap law without one):",
            WINDS_MPS[0]
        ));
        section.table(table(runs));
        Ok(Outcome {
            section,
            findings: vec![drift_finding(plan, runs)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{out_dir, plan, point, set, verdicts};

    /// A run whose K gaps sit at h0 + `off_m` all along.
    fn run(k: usize, h0: f64, off_m: f64) -> PointResult {
        let mut p = point(|m| {
            m.gap_min_m = h0;
            m.gap_max_m = h0 + off_m;
        });
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 1e-3).collect();
        for i in 1..=k {
            p.histories
                .push((History::Gap(i).column(), t.clone(), vec![h0 + off_m; 10]));
        }
        p
    }

    fn with(gap_off_m: f64) -> (Vec<Verdict>, Outcome) {
        let mut runs = Vec::new();
        for (v, k, h0) in [(Vehicle::EmsMg, 4, 0.02), (Vehicle::EdsMg, 2, 0.15)] {
            for speed in SPEEDS_KMH {
                runs.push((RunKind::PaperHistory, v, speed, run(k, h0, 0.01)));
                runs.push((RunKind::GapHistory, v, speed, run(k, h0, gap_off_m)));
            }
        }
        let o = Histories
            .evaluate(&plan(), &set(runs), &out_dir("gap-histories"))
            .unwrap();
        (verdicts(&o), o)
    }

    #[test]
    fn the_gap_law_must_drift_less_than_the_paper_law() {
        let (v, o) = with(0.002);
        assert_eq!(v, vec![Verdict::Agrees]);
        let crate::report::Block::Figures(f) = &o.section.blocks[0] else {
            panic!("figures first");
        };
        let files: Vec<&str> = f.iter().map(|f| f.file.as_str()).collect();
        assert_eq!(
            files,
            [
                "gaplaw-gaps-ems-mg-350.png",
                "gaplaw-gaps-ems-mg-600.png",
                "gaplaw-gaps-eds-mg-350.png",
                "gaplaw-gaps-eds-mg-600.png"
            ]
        );
        let crate::report::Block::Table(t) = &o.section.blocks[2] else {
            panic!("table third");
        };
        assert_eq!(
            t.rows.len(),
            4,
            "paper and gap law per vehicle (no LQR run)"
        );
        assert_eq!(t.rows[1][1], "gap law");
        assert_eq!(t.rows[1][4], "22.00");
        assert_eq!(with(0.02).0, vec![Verdict::Differs]);
    }

    #[test]
    fn end_gaps_are_the_first_and_last_magnet() {
        let labels: Vec<String> = end_gaps("gap law", &run(4, 0.02, 0.0))
            .into_iter()
            .map(|s| s.label)
            .collect();
        assert_eq!(labels, ["gap law, gap1_m", "gap law, gap4_m"]);
    }
}
