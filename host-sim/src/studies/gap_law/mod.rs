//! The gap-holding law (`controller.law = "gap"`, `maglev_firmware::gap_law`) beside the paper's
//! law on the paper's grids (issue 10 item 6). The paper studies stay on the paper's law; these
//! run the gap law with the shipped estimator (accelerometer + gaps, no plant truth) and the
//! designed gains, and judge it against the targets (named below, the same values as
//! `host-sim levitation`'s bands):
//!
//! - [`ride`]: a_v,max against speed without wind and at U = 15 and 40 m/s for both laws; no
//!   contact or trip, ride, EDS-MG and EMS-MG bands, EDS-MG stabilised;
//! - [`effort`]: the U = 15 m/s grid runs (their force and rail histories kept) and the force the
//!   law asks of the magnets beyond the weight, the analogue of the LQR's g_max/f0 (Fig. 19);
//! - [`bound`]: the EMS-MG's half-band at U = 15 m/s against the rigid-car bound
//!   (`crate::bound`) at the same a_v,max;
//! - [`histories`]: the gaps at 350 and 600 km/h, U = 15 m/s, for both laws, and the two laws
//!   at 600 km/h in one table.

pub mod bound;
pub mod effort;
pub mod histories;
pub mod ride;

use crate::studies::JobError;
use maglev_scenario::Scenario;

use super::{Job, Plan, ResultSet, RunKind, Study, Vehicle};
use crate::batch::PointResult;
pub use crate::commands::levitation::checks::{BOUND_FACTOR, EDS_ACCEL_MPS2, RIDE_LIMIT_MPS2};

/// The gap band of the targets: every gap within h0 ± this fraction of h0 (EDS-MG: 112.5–187.5
/// mm; EMS-MG: 15–25 mm).
pub const BAND_FRACTION: f64 = 0.25;
/// The EMS-MG is held to the band up to this speed [km/h].
pub const EMS_BAND_MAX_KMH: f64 = 300.0;
/// The ride limit applies up to this mean wind speed [m/s].
pub const RIDE_MAX_WIND_MPS: f64 = 15.0;
/// The mean wind speeds of the grid besides calm air [m/s].
pub const WINDS_MPS: [f64; 2] = [15.0, 40.0];
/// The speed at which the half-band is held to the bound [km/h] (at U = 15 m/s).
pub const BOUND_SPEED_KMH: f64 = 600.0;

/// The gap-law section's studies, in the order of the findings table.
pub fn studies() -> Vec<Box<dyn Study>> {
    vec![
        Box::new(ride::Ride),
        Box::new(effort::Effort),
        Box::new(bound::Bound),
        Box::new(histories::Histories),
    ]
}

/// The gap-law runs over the speed grid.
pub const GRID: [RunKind; 3] = [RunKind::GapNoWind, RunKind::GapWind15, RunKind::GapWind40];
/// Every gap-law run of the section.
pub const ALL: [RunKind; 4] = [
    RunKind::GapNoWind,
    RunKind::GapWind15,
    RunKind::GapWind40,
    RunKind::GapHistory,
];

/// The wind of a run: None = no wind at all (as the paper's no-wind study), else the mean speed
/// U [m/s] (as the paper's U = 15 study); the LQR actuator off (the law alone).
pub fn set_conditions(s: &mut Scenario, speed_kmh: f64, wind_mps: Option<f64>) {
    s.speed_kmh = speed_kmh;
    s.controller.lqr.chi = 0.0;
    match wind_mps {
        None => s.wind.enabled = false,
        Some(u) => {
            s.wind.enabled = true;
            s.wind.mean_speed_mps = u;
        }
    }
}

/// A gap-law job of `kind` on the speed grid at `speed_kmh`.
pub fn gap_job(plan: &Plan, kind: RunKind, v: Vehicle, speed_kmh: f64) -> Result<Job, JobError> {
    let wind = match kind {
        RunKind::GapWind15 | RunKind::GapHistory => Some(WINDS_MPS[0]),
        RunKind::GapWind40 => Some(WINDS_MPS[1]),
        _ => None,
    };
    Plan::job_on(plan.gap_scenario(v), kind, v, speed_kmh, |s| {
        set_conditions(s, speed_kmh, wind)
    })
}

/// The band of the targets [m]: h0 (1 ∓ [`BAND_FRACTION`]).
pub fn band_m(h0_m: f64) -> (f64, f64) {
    ((1.0 - BAND_FRACTION) * h0_m, (1.0 + BAND_FRACTION) * h0_m)
}

/// The extremes of a group of runs: smallest and largest gap [m], largest a_v,max [m/s²] and
/// the speed [km/h] of that run, contacts, safety trips and runs that failed, and how many.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremes {
    /// Smallest gap of any magnet in any run [m].
    pub gap_min_m: f64,
    /// Largest gap [m].
    pub gap_max_m: f64,
    /// Largest a_v,max [m/s²].
    pub a_v_max_mps2: f64,
    /// The speed of the run with the largest a_v,max [km/h].
    pub a_v_at_kmh: f64,
    /// Runs with a contact event.
    pub contacts: usize,
    /// Runs in which the safety logic tripped.
    pub trips: usize,
    /// Runs that ended in an error.
    pub errors: usize,
    /// Runs counted.
    pub runs: usize,
}

impl Extremes {
    /// Over `runs` (speed, result).
    pub fn of<'a>(runs: impl IntoIterator<Item = (f64, &'a PointResult)>) -> Self {
        let mut e = Extremes {
            gap_min_m: f64::INFINITY,
            gap_max_m: f64::NEG_INFINITY,
            a_v_max_mps2: f64::NEG_INFINITY,
            a_v_at_kmh: f64::NAN,
            contacts: 0,
            trips: 0,
            errors: 0,
            runs: 0,
        };
        for (v, p) in runs {
            let m = &p.metrics;
            e.gap_min_m = e.gap_min_m.min(m.gap_min_m);
            e.gap_max_m = e.gap_max_m.max(m.gap_max_m);
            // a NaN figure (a run that did not compute it) is the worst and stays
            if m.a_v_max_mps2.is_nan() || m.a_v_max_mps2 > e.a_v_max_mps2 {
                e.a_v_max_mps2 = m.a_v_max_mps2;
                e.a_v_at_kmh = v;
            }
            e.contacts += usize::from(m.contact());
            e.trips += usize::from(p.safety_trip_s.is_some());
            e.errors += usize::from(p.error.is_some());
            e.runs += 1;
        }
        if e.runs == 0 {
            e.a_v_max_mps2 = f64::NAN;
        }
        e
    }

    /// Of the runs of `kinds` for `vehicle` (None: both) at speeds (their x) ≤ `max_kmh`.
    pub fn select(
        runs: &ResultSet,
        kinds: &[RunKind],
        vehicle: Option<Vehicle>,
        max_kmh: f64,
    ) -> Self {
        Self::of(
            runs.ok_in(kinds, vehicle)
                .map(|(j, p)| (j.x, p))
                .filter(|(v, _)| *v <= max_kmh + 1e-9),
        )
    }

    /// Every gap within [lo, hi] (false when there were no runs).
    pub fn within(&self, (lo, hi): (f64, f64)) -> bool {
        self.runs > 0 && self.gap_min_m >= lo && self.gap_max_m <= hi
    }

    /// "a–b mm".
    pub fn gaps_mm(&self) -> String {
        format!("{:.2}–{:.2} mm", self.gap_min_m * 1e3, self.gap_max_m * 1e3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::studies::testing::{contact, point};

    #[test]
    fn extremes_count_and_keep_the_worst() {
        let a = point(|m| {
            m.gap_min_m = 0.016;
            m.a_v_max_mps2 = 0.3;
        });
        let mut b = point(|m| {
            m.gap_max_m = 0.027;
            m.events.push(contact());
        });
        b.safety_trip_s = Some(1.0);
        let e = Extremes::of([(150.0, &a), (300.0, &b)]);
        assert_eq!((e.gap_min_m, e.gap_max_m), (0.016, 0.027));
        assert_eq!((e.a_v_max_mps2, e.a_v_at_kmh), (0.3, 150.0));
        assert_eq!((e.contacts, e.trips, e.errors, e.runs), (1, 1, 0, 2));
        assert!(!e.within(band_m(0.02)), "27 mm is outside 15–25 mm");
        assert!(!Extremes::of([]).within(band_m(0.02)), "no runs: not held");
        assert!(Extremes::of([]).a_v_max_mps2.is_nan());
        let nan = point(|m| m.a_v_max_mps2 = f64::NAN);
        let e = Extremes::of([(150.0, &nan), (300.0, &a)]);
        assert!(
            e.a_v_max_mps2.is_nan(),
            "a run without the figure fails the limit"
        );
        let (lo, hi) = band_m(0.15);
        assert!((lo - 0.1125).abs() < 1e-12 && (hi - 0.1875).abs() < 1e-12);
    }
}
