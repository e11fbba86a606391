//! The gap law on the speed grid: a_v,max (Eq. 31) against speed without wind and at U = 15 and
//! 40 m/s, beside the paper's law at the same points (its no-wind and U = 15 curves are the paper
//! studies' runs, U = 40 its own), and the targets: no contact or trip, the ride limit
//! for U ≤ 15 m/s, the EDS-MG and EMS-MG gap bands, the EDS-MG held where the Table 3 PID is
//! unstable (NOTES #19).

use crate::studies::JobError;
use std::path::Path;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::{
    ALL, EDS_ACCEL_MPS2, EMS_BAND_MAX_KMH, Extremes, GRID, RIDE_LIMIT_MPS2, RIDE_MAX_WIND_MPS,
    WINDS_MPS, band_m, gap_job,
};
use crate::analysis::{Gains, linear_stability};
use crate::batch::{PointError, PointResult};
use crate::commands::sweep::write_csv;
use crate::figures::{Series, figure};
use crate::report::Figure;
use crate::studies::stats::{mean, ratios};
use crate::studies::{
    Finding, Job, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict, comfort_line,
};

/// The ride study of the gap law.
pub struct Ride;

/// The paper-law runs beside each gap-law kind of [`GRID`].
const PAPER: [RunKind; 3] = [RunKind::NoWind, RunKind::WindNoLqr, RunKind::PaperWind40];

/// The wind of the grid kind `i` of [`GRID`] in a legend.
fn wind_label(i: usize) -> String {
    match i {
        0 => "no wind".into(),
        _ => format!("U = {} m/s", WINDS_MPS[i - 1]),
    }
}

/// The stem of a grid kind's sweep CSV.
const CSV_STEMS: [&str; 3] = ["nowind", "u15", "u40"];

/// One vehicle's figures: a_v,max against speed, both laws, every wind; and the gap law alone
/// (its curves sit under the paper law's at the first figure's scale).
fn figures_of(v: Vehicle, runs: &ResultSet, out: &Path) -> Result<[Figure; 2]> {
    let a_v = |p: &PointResult| p.metrics.a_v_max_mps2;
    let curves = |law: &str, kinds: [RunKind; 3]| {
        kinds
            .into_iter()
            .enumerate()
            .map(|(i, kind)| {
                Series::new(
                    format!("{law}, {}", wind_label(i)),
                    runs.curve(kind, v, a_v),
                )
            })
            .collect::<Vec<_>>()
    };
    let gap = curves("gap law", GRID);
    let both: Vec<Series> = curves("gap law", GRID)
        .into_iter()
        .chain(curves("paper law", PAPER))
        .collect();
    let comfort = comfort_line();
    let (y, x) = ("a_v,max [m/s²]", "v [km/h]");
    let file = format!("gaplaw-av-v-{}.png", v.stem());
    let title = format!("{}: a_v,max against speed, gap law and paper law", v.name());
    let f_both = figure(out, &file, &title, x, y, &both, Some(&comfort))?;
    let file = format!("gaplaw-av-v-{}-gap.png", v.stem());
    let title = format!("{}: a_v,max against speed, gap law", v.name());
    let f_gap = figure(out, &file, &title, x, y, &gap, Some(&comfort))?;
    Ok([f_both, f_gap])
}

/// Each vehicle's gap-law grid runs as sweep CSVs, `sweep-gaplaw-{nowind,u15,u40}-<vehicle>.csv`.
fn write_csvs(runs: &ResultSet, out: &Path) -> Result<()> {
    for v in Vehicle::COMPARED {
        for (kind, stem) in GRID.into_iter().zip(CSV_STEMS) {
            let pts = runs.points(kind, v);
            let xs: Vec<f64> = pts.iter().map(|(x, _)| *x).collect();
            let res: Vec<Result<PointResult, PointError>> =
                pts.iter().map(|(_, p)| Ok((*p).clone())).collect();
            let path = out.join(format!("sweep-gaplaw-{stem}-{}.csv", v.stem()));
            write_csv(&path, &xs, &res)?;
        }
    }
    Ok(())
}

/// The targets of the issue, judged on the gap-law runs.
fn targets(plan: &Plan, runs: &ResultSet) -> Vec<Finding> {
    let all = Extremes::select(runs, &ALL, None, f64::INFINITY);
    let calm = [RunKind::GapNoWind, RunKind::GapWind15];
    let ride = Vehicle::COMPARED.map(|v| Extremes::select(runs, &calm, Some(v), f64::INFINITY));
    let ride_ok = ride.iter().all(|e| e.a_v_max_mps2 <= RIDE_LIMIT_MPS2);
    let eds = Extremes::select(runs, &ALL, Some(Vehicle::EdsMg), f64::INFINITY);
    let eds_band = band_m(plan.eds_gap.magnets.nominal_gap_m);
    let ems_low = Extremes::select(runs, &ALL, Some(Vehicle::EmsMg), EMS_BAND_MAX_KMH);
    let ems_all = Extremes::select(runs, &ALL, Some(Vehicle::EmsMg), f64::INFINITY);
    let ems_band = band_m(plan.ems_gap.magnets.nominal_gap_m);
    let mm = |(lo, hi): (f64, f64)| format!("{:.1}–{:.1} mm", lo * 1e3, hi * 1e3);
    vec![
        Finding {
            figure: "Gap law: safety".into(),
            claim: "no contact and no safety trip in any gap-law run".into(),
            observed: format!(
                "{} runs: {} contacts, {} trips, {} failed",
                all.runs, all.contacts, all.trips, all.errors
            ),
            verdict: Verdict::from_bool(all.runs > 0 && all.contacts + all.trips + all.errors == 0),
        },
        Finding {
            figure: "Gap law: ride".into(),
            claim: format!("a_v,max ≤ {RIDE_LIMIT_MPS2} m/s² for U ≤ {RIDE_MAX_WIND_MPS} m/s"),
            observed: format!(
                "max a_v,max EMS-MG {:.3} m/s² ({} km/h), EDS-MG {:.3} m/s² ({} km/h)",
                ride[0].a_v_max_mps2, ride[0].a_v_at_kmh, ride[1].a_v_max_mps2, ride[1].a_v_at_kmh
            ),
            verdict: Verdict::from_bool(ride_ok),
        },
        Finding {
            figure: "Gap law: EDS-MG".into(),
            claim: format!(
                "EDS-MG gaps within {} and a_v,max ≤ {EDS_ACCEL_MPS2} m/s² (U ≤ 40 m/s)",
                mm(eds_band)
            ),
            observed: format!(
                "gaps {}, max a_v,max {:.3} m/s² ({} km/h)",
                eds.gaps_mm(),
                eds.a_v_max_mps2,
                eds.a_v_at_kmh
            ),
            verdict: Verdict::from_bool(eds.within(eds_band) && eds.a_v_max_mps2 <= EDS_ACCEL_MPS2),
        },
        Finding {
            figure: "Gap law: EMS-MG".into(),
            claim: format!(
                "EMS-MG gaps within {} up to {EMS_BAND_MAX_KMH} km/h",
                mm(ems_band)
            ),
            observed: format!(
                "gaps {} up to {EMS_BAND_MAX_KMH} km/h ({} over the whole grid)",
                ems_low.gaps_mm(),
                ems_all.gaps_mm()
            ),
            verdict: Verdict::from_bool(ems_low.within(ems_band)),
        },
        stabilised(plan, runs),
    ]
}

/// The EDS-MG held: the Table 3 PID's linear loop (NOTES #19) and the paper-law runs beside the
/// gap law's band.
fn stabilised(plan: &Plan, runs: &ResultSet) -> Finding {
    let s = &plan.eds;
    let g = Gains {
        kp: s.controller.kp,
        ki: s.controller.ki,
        kd: s.controller.kd,
    };
    let paper_stable = linear_stability(s, g).is_stable();
    let paper_kinds = [PAPER[0], PAPER[1], PAPER[2], RunKind::PaperHistory];
    let paper = Extremes::select(runs, &paper_kinds, Some(Vehicle::EdsMg), f64::INFINITY);
    let gap = Extremes::select(runs, &ALL, Some(Vehicle::EdsMg), f64::INFINITY);
    let held = gap.within(band_m(plan.eds_gap.magnets.nominal_gap_m)) && gap.contacts == 0;
    Finding {
        figure: "Gap law: EDS-MG stabilised".into(),
        claim: "the gap law holds the EDS-MG in its band where the Table 3 PID does not".into(),
        observed: format!(
            "paper law: linear loop {}, gaps {}, {} of {} runs reach contact; gap law: gaps {}, {} contacts",
            if paper_stable {
                "stable"
            } else {
                "unstable (NOTES #19)"
            },
            paper.gaps_mm(),
            paper.contacts,
            paper.runs,
            gap.gaps_mm(),
            gap.contacts
        ),
        verdict: Verdict::from_bool(held),
    }
}

impl Study for Ride {
    fn jobs(&self, plan: &Plan) -> Result<Vec<Job>, JobError> {
        let mut jobs = Vec::new();
        for v in Vehicle::COMPARED {
            for &speed in &plan.speeds_kmh {
                jobs.push(gap_job(plan, RunKind::GapNoWind, v, speed)?);
                jobs.push(gap_job(plan, RunKind::GapWind40, v, speed)?);
                jobs.push(plan.job(RunKind::PaperWind40, v, speed, |s| {
                    super::set_conditions(s, speed, Some(WINDS_MPS[1]))
                })?);
            }
        }
        Ok(jobs)
    }

    fn own_batch(&self) -> bool {
        true
    }

    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new(
            "Gap-holding law beside the paper's law: a_v,max and the gaps over the speed grid (issue 10)",
        );
        section.paragraph(
            "Every run of this section and the three below it uses the gap-holding law \
             (`controller.law = gap`: heave/pitch gap feedback with integral and skyhook terms through \
             an exact flux loop, gains designed by `host-sim design`) with the shipped estimator \
             (accelerometer and gaps, no plant truth) and no LQR actuator; the paper-law curves are the \
             paper studies' runs (PID of Eq. 5, plant-truth state) at the same points, U = 40 m/s \
             run here. \"No wind\" is the paper's: no aerodynamic force at all. The runs are in \
             `sweep-gaplaw-{nowind,u15,u40}-<vehicle>.csv`.",
        );
        let mut figs = Vec::new();
        for v in Vehicle::COMPARED {
            figs.extend(figures_of(v, runs, out)?);
        }
        section.figures(figs);
        write_csvs(runs, out)?;
        for v in Vehicle::COMPARED {
            let gap = Extremes::select(runs, &GRID, Some(v), f64::INFINITY);
            let paper = Extremes::select(runs, &PAPER, Some(v), f64::INFINITY);
            let a_v = |kind| runs.curve(kind, v, |p| p.metrics.a_v_max_mps2);
            let calm = a_v(RunKind::GapNoWind);
            let wind_ratio = |kind| {
                mean(
                    &ratios(&a_v(kind), &calm)
                        .iter()
                        .map(|r| r.1)
                        .collect::<Vec<_>>(),
                )
            };
            section.paragraph(format!(
                "{}: gap law gaps {}, a_v,max up to {:.3} m/s², {} contacts, {} trips in {} runs; \
                 its a_v,max at U = 15 / 40 m/s is {:.3} / {:.3} × the calm one on average. \
                 Paper law gaps {}, a_v,max up to {:.3} m/s², {} contacts, {} trips in {} runs.",
                v.name(),
                gap.gaps_mm(),
                gap.a_v_max_mps2,
                gap.contacts,
                gap.trips,
                gap.runs,
                wind_ratio(RunKind::GapWind15),
                wind_ratio(RunKind::GapWind40),
                paper.gaps_mm(),
                paper.a_v_max_mps2,
                paper.contacts,
                paper.trips,
                paper.runs
            ));
        }
        Ok(Outcome {
            section,
            findings: targets(plan, runs),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{contact, out_dir, plan, point, set, verdicts};

    /// Gap-law runs of both vehicles at 150 and 450 km/h for each wind; `ems_gap_max` is the
    /// EMS-MG's largest gap at 150 km/h, `eds_a_v` the EDS-MG's a_v,max.
    fn with(ems_gap_max: f64, eds_a_v: f64, contact_at_40: bool) -> Vec<Verdict> {
        let mut runs = Vec::new();
        for kind in GRID {
            for speed in [150.0, 450.0] {
                let ems = point(|m| {
                    m.gap_min_m = 0.017;
                    m.gap_max_m = if speed <= 300.0 { ems_gap_max } else { 0.03 };
                    m.a_v_max_mps2 = 0.3;
                    if contact_at_40 && kind == RunKind::GapWind40 {
                        m.events.push(contact());
                    }
                });
                let eds = point(|m| {
                    m.gap_min_m = 0.14;
                    m.gap_max_m = 0.16;
                    m.a_v_max_mps2 = eds_a_v;
                });
                runs.push((kind, Vehicle::EmsMg, speed, ems));
                runs.push((kind, Vehicle::EdsMg, speed, eds));
            }
        }
        // the paper law drifts the EDS-MG to contact
        runs.push((
            RunKind::NoWind,
            Vehicle::EdsMg,
            150.0,
            point(|m| {
                m.gap_min_m = 0.0;
                m.events.push(contact());
            }),
        ));
        let o = Ride
            .evaluate(&plan(), &set(runs), &out_dir("gap-ride"))
            .unwrap();
        assert!(
            o.findings[4].observed.contains("1 of 1 runs reach contact"),
            "{}",
            o.findings[4].observed
        );
        verdicts(&o)
    }

    #[test]
    fn targets_pass_and_fail_on_their_own() {
        use Verdict::*;
        assert_eq!(with(0.023, 0.1, false), vec![Agrees; 5]);
        // EMS-MG 27 mm at 150 km/h: outside 15–25 mm (what the shipped law gives today)
        assert_eq!(
            with(0.027, 0.1, false),
            vec![Agrees, Agrees, Agrees, Differs, Agrees]
        );
        // EDS-MG a_v,max 0.2 > 0.15 (and within the ride limit)
        assert_eq!(
            with(0.023, 0.2, false),
            vec![Agrees, Agrees, Differs, Agrees, Agrees]
        );
        // a contact at U = 40 fails the safety target only
        assert_eq!(
            with(0.023, 0.1, true),
            vec![Differs, Agrees, Agrees, Agrees, Agrees]
        );
    }

    #[test]
    fn jobs_run_the_gap_law_on_the_grid() {
        let p = plan();
        let jobs = Ride.jobs(&p).unwrap();
        assert_eq!(jobs.len(), 2 * 3 * p.speeds_kmh.len());
        for j in &jobs {
            let law = j.scenario.controller.law;
            let gap = j.kind != RunKind::PaperWind40;
            assert_eq!(law == maglev_scenario::LawForm::Gap, gap, "{:?}", j.kind);
            assert_eq!(j.scenario.speed_kmh, j.x);
        }
    }
}
