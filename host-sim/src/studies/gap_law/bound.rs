//! The bound beside the law: at each speed of the EMS-MG's U = 15 m/s gap-law runs, the law's
//! gap half-band max |h_k − h0| against the smallest half-band any rigid car reaches on the same
//! track with no larger a_v,max (`crate::bound`, perfect preview), and the target: at
//! most [`BOUND_FACTOR`]× the bound at 600 km/h. The LPs are solved on every
//! [`BOUND_STEP_TICKS`]-th tick (as `host-sim levitation`), in parallel, and on
//! [`QUICK_SPEEDS_KMH`] only under `--quick`; their CPU time is reported.

use std::path::Path;
use std::sync::Arc;

use crate::studies::StudyError;

type Result<T, E = StudyError> = std::result::Result<T, E>;

use super::{BOUND_FACTOR, BOUND_SPEED_KMH, WINDS_MPS};
use crate::batch::PointResult;
use crate::bound::{BoundError, BoundOptions, Track, min_half_band};
use crate::campaign::cpu::thread_cpu_s;
use crate::figures::{Series, figure};
use crate::report::Table;
use crate::studies::{
    Finding, History, Outcome, Plan, ResultSet, RunKind, Section, Study, Vehicle, Verdict, history,
};

/// The bound study of the gap law.
pub struct Bound;

/// The LP's step, in control periods (`host-sim levitation --bound-step-ticks` default).
pub const BOUND_STEP_TICKS: usize = 5;
/// The speeds the bound is solved at under `--quick` [km/h] (all of the grid otherwise).
pub const QUICK_SPEEDS_KMH: [f64; 4] = [150.0, 300.0, 450.0, 600.0];

const FIGURE: &str = "gaplaw-bound-ems-mg.png";

/// Why a speed has no bound beside the law.
#[derive(Clone, Debug, thiserror::Error)]
pub enum NoBound {
    /// The run did not keep a magnet's gap or displacement history.
    #[error("magnet {magnet}: gap or displacement history not kept")]
    HistoryMissing {
        /// The magnet, from 1.
        magnet: usize,
    },
    /// The run's a_v,max is not a positive number.
    #[error("a_v,max {0}")]
    NoAcceleration(f64),
    /// The LP failed.
    #[error(transparent)]
    Lp(Arc<BoundError>),
}

/// One speed: the law's figures and the bound's half-band at the law's a_v,max.
#[derive(Clone, Debug)]
pub struct Point {
    /// Speed [km/h].
    pub speed_kmh: f64,
    /// The run's a_v,max [m/s²].
    pub a_v_max_mps2: f64,
    /// The run's half-band [m].
    pub law_m: f64,
    /// The bound's half-band at a_v,max ≤ the run's [m], or why there is none.
    pub bound_m: Result<f64, NoBound>,
    /// CPU time of the LP [s].
    pub cpu_s: f64,
}

impl Point {
    /// Law over bound (NaN without a bound).
    pub fn ratio(&self) -> f64 {
        match self.bound_m {
            Ok(b) if b > 0.0 => self.law_m / b,
            _ => f64::NAN,
        }
    }
}

/// The track under each magnet of a run from its gap and magnet-displacement histories:
/// z_k = (u_v + d_k θ_v) + h0 − h_k (Eq. 2, as [`Track::from_recording`]).
pub fn track(p: &PointResult) -> Result<Track, NoBound> {
    let s = &p.scenario;
    let h0 = s.magnets.nominal_gap_m;
    let k = s.vehicle.magnet_positions_m.len();
    let rail_m = (1..=k)
        .map(|i| {
            let disp = history::of(p, History::MagnetDisp(i)).map(|h| h.1);
            let gap = history::of(p, History::Gap(i)).map(|h| h.1);
            match (disp, gap) {
                (Some(d), Some(g)) => Ok(d.iter().zip(g).map(|(d, g)| d + h0 - g).collect()),
                _ => Err(NoBound::HistoryMissing { magnet: i }),
            }
        })
        .collect::<Result<Vec<Vec<f64>>, NoBound>>()?;
    Ok(Track {
        step_s: s.sim.control_period_s,
        positions_m: s.vehicle.magnet_positions_m.to_vec(),
        rail_m,
    })
}

/// The law's half-band max |h − h0| of a run [m].
fn half_band_m(p: &PointResult) -> f64 {
    let h0 = p.scenario.magnets.nominal_gap_m;
    (p.metrics.gap_max_m - h0)
        .abs()
        .max((p.metrics.gap_min_m - h0).abs())
}

/// The bound beside one run (its LP timed in CPU seconds of the solving thread).
fn point(speed_kmh: f64, p: &PointResult) -> Point {
    let start = thread_cpu_s();
    let a = p.metrics.a_v_max_mps2;
    let opts = BoundOptions {
        step_ticks: BOUND_STEP_TICKS,
        start_at_rest: true,
    };
    let bound_m = if a.is_finite() && a > 0.0 {
        track(p).and_then(|t| {
            min_half_band(&t, a, opts)
                .map(|b| b.half_band_m)
                .map_err(|e| NoBound::Lp(Arc::new(e)))
        })
    } else {
        Err(NoBound::NoAcceleration(a))
    };
    Point {
        speed_kmh,
        a_v_max_mps2: a,
        law_m: half_band_m(p),
        bound_m,
        cpu_s: thread_cpu_s() - start,
    }
}

/// The bound at each speed of the EMS-MG's U = 15 runs (`quick`: [`QUICK_SPEEDS_KMH`] only),
/// solved on up to `jobs` threads, in speed order.
pub fn points(runs: &ResultSet, quick: bool, jobs: usize) -> Vec<Point> {
    let mut todo: Vec<(f64, &PointResult)> = runs
        .points(RunKind::GapWind15, Vehicle::EmsMg)
        .into_iter()
        .filter(|(x, _)| !quick || QUICK_SPEEDS_KMH.iter().any(|q| (q - x).abs() < 1e-9))
        .collect();
    todo.sort_by(|a, b| a.0.total_cmp(&b.0));
    let chunk = todo.len().div_ceil(jobs.max(1)).max(1);
    std::thread::scope(|scope| {
        let handles: Vec<_> = todo
            .chunks(chunk)
            .map(|c| scope.spawn(move || c.iter().map(|(x, p)| point(*x, p)).collect::<Vec<_>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_default())
            .collect()
    })
}

/// The table: one row per speed.
fn table(points: &[Point]) -> Table {
    let mut t = Table::new([
        "v [km/h]",
        "a_v,max [m/s²]",
        "law half-band [mm]",
        "bound half-band [mm]",
        "law / bound",
    ]);
    for p in points {
        t.row([
            format!("{:.0}", p.speed_kmh),
            format!("{:.3}", p.a_v_max_mps2),
            format!("{:.2}", p.law_m * 1e3),
            match &p.bound_m {
                Ok(b) => format!("{:.2}", b * 1e3),
                Err(e) => format!("— ({e})"),
            },
            format!("{:.2}", p.ratio()),
        ]);
    }
    t
}

/// The target at [`BOUND_SPEED_KMH`].
fn finding(points: &[Point]) -> Finding {
    let at = points
        .iter()
        .find(|p| (p.speed_kmh - BOUND_SPEED_KMH).abs() < 1e-9);
    let (observed, verdict) = match at {
        Some(p) => (
            format!(
                "law {:.2} mm, bound {} at a_v,max {:.3} m/s²: {:.2}×",
                p.law_m * 1e3,
                p.bound_m
                    .as_ref()
                    .map(|b| format!("{:.2} mm", b * 1e3))
                    .unwrap_or_else(|e| e.to_string()),
                p.a_v_max_mps2,
                p.ratio()
            ),
            Verdict::from_bool(p.ratio() <= BOUND_FACTOR),
        ),
        None => (
            format!("no EMS-MG run at {BOUND_SPEED_KMH} km/h on this grid"),
            Verdict::Informative,
        ),
    };
    Finding {
        figure: "Gap law: bound".into(),
        claim: format!(
            "EMS-MG half-band ≤ {BOUND_FACTOR}× the rigid-car bound at {BOUND_SPEED_KMH} km/h, U = {} m/s",
            WINDS_MPS[0]
        ),
        observed,
        verdict,
    }
}

impl Study for Bound {
    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome> {
        let mut section = Section::new(format!(
            "Gap-holding law: the EMS-MG's gap half-band against the rigid-car bound, U = {} m/s",
            WINDS_MPS[0]
        ));
        let pts = points(runs, plan.quick, plan.jobs);
        let law: Vec<(f64, f64)> = pts.iter().map(|p| (p.speed_kmh, p.law_m * 1e3)).collect();
        let bound: Vec<(f64, f64)> = pts
            .iter()
            .filter_map(|p| p.bound_m.as_ref().ok().map(|b| (p.speed_kmh, b * 1e3)))
            .collect();
        let series = [
            Series::new("gap law", law),
            Series::new("bound at the law's a_v,max", bound),
        ];
        let title = "EMS-MG: gap half-band, gap law and rigid-car bound, U = 15 m/s";
        let fig = figure(
            out,
            FIGURE,
            title,
            "v [km/h]",
            "max |h − h0| [mm]",
            &series,
            None,
        )?;
        section.figures(vec![fig]);
        section.table(table(&pts));
        let cpu: f64 = pts.iter().map(|p| p.cpu_s).sum();
        section.paragraph(format!(
            "The bound (`crate::bound`): the smallest max |h_k − h0| of any rigid heave + pitch trajectory \
             with perfect preview of the track the run met and no larger a_v,max, an LP solved by Clarabel \
             on every {BOUND_STEP_TICKS}th tick ({} ms steps){}. {} LPs took {:.1} CPU-s ({:.2} CPU-s each).",
            BOUND_STEP_TICKS,
            if plan.quick {
                ", at 150, 300, 450 and 600 km/h (`--quick`)"
            } else {
                ", at every speed of the grid"
            },
            pts.len(),
            cpu,
            cpu / pts.len().max(1) as f64
        ));
        Ok(Outcome {
            section,
            findings: vec![finding(&pts)],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{out_dir, plan, point as run_with, set, verdicts};

    /// An EMS-MG run that stays still over a rail heaving by `amp_m`·sin(2π t) for 2 s: its
    /// half-band is `amp_m`, its a_v,max set to `a_v`.
    fn still_over_sine(amp_m: f64, a_v: f64) -> PointResult {
        let s = plan().ems_gap;
        let h0 = s.magnets.nominal_gap_m;
        let mut p = run_with(|m| {
            m.a_v_max_mps2 = a_v;
            m.gap_min_m = h0 - amp_m;
            m.gap_max_m = h0 + amp_m;
        });
        p.scenario = s.into_inner();
        let t: Vec<f64> = (0..2000).map(|i| i as f64 * 1e-3).collect();
        let rail: Vec<f64> = t
            .iter()
            .map(|t| amp_m * (2.0 * std::f64::consts::PI * t).sin())
            .collect();
        for k in 1..=4 {
            let gap = rail.iter().map(|z| h0 - z).collect();
            p.histories.push((History::Gap(k).column(), t.clone(), gap));
            p.histories.push((
                History::MagnetDisp(k).column(),
                t.clone(),
                vec![0.0; t.len()],
            ));
        }
        p
    }

    #[test]
    fn track_from_histories_is_the_rail() {
        let p = still_over_sine(0.005, 0.1);
        let t = track(&p).unwrap();
        assert_eq!(t.rail_m.len(), 4);
        assert!((t.rail_m[2][250] - 0.005).abs() < 1e-12, "quarter period");
        assert!(track(&run_with(|_| {})).is_err());
    }

    #[test]
    fn verdict_follows_the_ratio_to_the_bound() {
        // a_v,max far below what following the rail needs (0.005·(2π)² = 0.2 m/s²): the bound
        // can hardly move either, its half-band near the law's (ratio ≈ 1, within 1.5)
        let runs = |a_v: f64| {
            set(vec![(
                RunKind::GapWind15,
                Vehicle::EmsMg,
                600.0,
                still_over_sine(0.005, a_v),
            )])
        };
        let o = Bound
            .evaluate(&plan(), &runs(0.002), &out_dir("gap-bound"))
            .unwrap();
        assert_eq!(
            verdicts(&o),
            vec![Verdict::Agrees],
            "{}",
            o.findings[0].observed
        );
        // a_v,max well above 0.2 m/s²: a rigid car follows the rail, the bound's band ≈ 0 and
        // the still car is far more than 1.5× it
        let o = Bound
            .evaluate(&plan(), &runs(2.0), &out_dir("gap-bound"))
            .unwrap();
        assert_eq!(
            verdicts(&o),
            vec![Verdict::Differs],
            "{}",
            o.findings[0].observed
        );
        // no run at 600 km/h: nothing to judge
        let other = set(vec![(
            RunKind::GapWind15,
            Vehicle::EmsMg,
            300.0,
            still_over_sine(0.005, 0.1),
        )]);
        let o = Bound
            .evaluate(&plan(), &other, &out_dir("gap-bound"))
            .unwrap();
        assert_eq!(verdicts(&o), vec![Verdict::Informative]);
    }
}
