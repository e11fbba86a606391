//! The issue 10 "Done when" bands, as a pure evaluation of one run's figures.

use std::sync::Arc;

use crate::runner::{RunError, StartError};

/// Ride-comfort limit 0.05 g [m/s²] (for U ≤ 15 m/s).
pub const RIDE_LIMIT_MPS2: f64 = 0.49;
/// EDS-MG: a_v,max limit at every speed, U ≤ 40 m/s [m/s²].
pub const EDS_ACCEL_MPS2: f64 = 0.15;
/// EMS-MG at 600 km/h, U = 15: half-band at most this multiple of the bound's.
pub const BOUND_FACTOR: f64 = 1.5;
/// The speed at which the half-band is held to [`BOUND_FACTOR`] × the bound (EMS-MG, U = 15) [km/h].
pub const BOUND_SPEED_KMH: f64 = 600.0;

/// The three vehicles of the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Vehicle {
    /// The paper's EMS vehicle, h0 = 20 mm, K = 4.
    EmsMg,
    /// The paper's EDS vehicle, h0 = 150 mm, K = 2.
    EdsMg,
    /// Transrapid TR06-like, h0 = 8 mm, K = 8.
    Tr06,
}

impl Vehicle {
    /// All, in table order.
    pub const ALL: [Vehicle; 3] = [Vehicle::EmsMg, Vehicle::EdsMg, Vehicle::Tr06];

    /// Its scenario file in `hil-configs/` (and its name).
    pub fn name(self) -> &'static str {
        match self {
            Vehicle::EmsMg => "ems-mg",
            Vehicle::EdsMg => "eds-mg",
            Vehicle::Tr06 => "tr06",
        }
    }
}

/// Why a run of the grid has no complete figures.
#[derive(Clone, Debug, thiserror::Error)]
pub enum RunFailure {
    /// It never finished (its worker did not report it).
    #[error("run did not complete")]
    NotRun,
    /// It could not start (the error with its causes).
    #[error("{}", crate::error_chain(.0.as_ref()))]
    Start(Arc<StartError>),
    /// It failed mid-way.
    #[error(transparent)]
    Run(RunError),
}

/// Two failures are the same when they say the same (their causes — I/O, links — have no
/// equality of their own).
impl PartialEq for RunFailure {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

/// The figures of one run that the bands are about.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Figures {
    /// Nominal gap h0 [m].
    pub h0_m: f64,
    /// Smallest gap of any magnet [m].
    pub gap_min_m: f64,
    /// Largest gap of any magnet [m].
    pub gap_max_m: f64,
    /// The per-magnet mean gap over the run's last second farthest from h0 [m].
    pub mean_last_s_m: f64,
    /// a_v,max (Eq. 31) [m/s²].
    pub a_v_max_mps2: f64,
    /// max |h_k − h0| [m].
    pub half_band_m: f64,
    /// A magnet touched the guideway.
    pub contact: bool,
    /// The controller's safety logic tripped (`status::command::TRIP`: a data fault or the safe
    /// ramp; a bridged hold over a lost frame is not a trip).
    pub trip: bool,
    /// The run failed (link, plant); the figures cover what was recorded.
    #[serde(serialize_with = "crate::output::serialize_display")]
    pub error: Option<RunFailure>,
    /// Where computed (U = 15, first seed): the bound's smallest half-band at the run's
    /// a_v,max [m].
    pub bound_half_band_m: Option<f64>,
    /// Where computed: the smallest worst last-second mean error |mean(h_k) − h0| any rigid car
    /// reaches on the run's track at the run's a_v,max ([`crate::bound::min_last_mean`]) [m].
    pub mean_floor_m: Option<f64>,
    /// The same, with every gap also held within the run's own half-band [m].
    pub mean_floor_band_m: Option<f64>,
}

/// One band a run missed.
#[derive(Clone, Debug, PartialEq)]
pub enum Failure {
    /// The run did not complete.
    RunFailed(RunFailure),
    /// A magnet touched the guideway.
    Contact,
    /// The safety logic acted.
    Trip,
    /// Smallest gap below 0.5 h0 [m].
    GapBelowHalf(f64),
    /// Mean gap over the last second off h0 by more than 1 % [m].
    MeanOff(f64),
    /// The same, where the LP proves that no rigid car reaches 1 % at the run's a_v,max:
    /// (mean − h0, the floor) [m].
    MeanOutOfReach(f64, f64),
    /// a_v,max above 0.49 m/s² with U ≤ 15 m/s.
    Ride(f64),
    /// A gap outside h0 ± 25 % (EDS-MG everywhere, EMS-MG up to 300 km/h): (min, max) [m].
    Band25(f64, f64),
    /// EDS-MG a_v,max above 0.15 m/s².
    EdsAccel(f64),
    /// EMS-MG 600 km/h, U = 15: half-band over 1.5× the bound's (ratio).
    OverBound(f64),
    /// EMS-MG 600 km/h, U = 15: no bound to compare with.
    NoBound,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::RunFailed(e) => write!(f, "run failed: {e}"),
            Failure::Contact => f.write_str("contact"),
            Failure::Trip => f.write_str("safety trip"),
            Failure::GapBelowHalf(g) => write!(f, "gap {:.2} mm < 0.5 h0", g * 1e3),
            Failure::MeanOff(m) => write!(f, "last-second mean {:.2} mm off 1 % of h0", m * 1e3),
            Failure::MeanOutOfReach(m, floor) => write!(
                f,
                "last-second mean {:.2} mm off 1 % of h0; out of reach for any rigid car (floor {:.2} mm)",
                m * 1e3,
                floor * 1e3
            ),
            Failure::Ride(a) => write!(f, "a_v,max {a:.3} > 0.49"),
            Failure::Band25(lo, hi) => {
                write!(
                    f,
                    "gaps {:.1}–{:.1} mm outside h0 ± 25 %",
                    lo * 1e3,
                    hi * 1e3
                )
            }
            Failure::EdsAccel(a) => write!(f, "a_v,max {a:.3} > 0.15"),
            Failure::OverBound(r) => write!(f, "half-band {r:.2}× the bound's > 1.5"),
            Failure::NoBound => f.write_str("no bound computed"),
        }
    }
}

/// Every band of the issue that applies to `vehicle` at `speed_kmh` and wind `wind_mps`,
/// checked on `fig`; empty = pass. `robustness` runs are held to "no contact, no trip" only.
/// The bands are written `!(figure <= limit)` on purpose: a NaN figure (a run that recorded
/// nothing) misses the band.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn check(
    vehicle: Vehicle,
    speed_kmh: f64,
    wind_mps: f64,
    fig: &Figures,
    robustness: bool,
) -> Vec<Failure> {
    let mut out = Vec::new();
    let h0 = fig.h0_m;
    if let Some(e) = &fig.error {
        out.push(Failure::RunFailed(e.clone()));
    }
    if fig.contact {
        out.push(Failure::Contact);
    }
    if fig.trip {
        out.push(Failure::Trip);
    }
    if robustness {
        return out;
    }
    if !(fig.gap_min_m >= 0.5 * h0) {
        out.push(Failure::GapBelowHalf(fig.gap_min_m));
    }
    if !((fig.mean_last_s_m - h0).abs() <= 0.01 * h0) {
        let off = fig.mean_last_s_m - h0;
        out.push(match fig.mean_floor_m {
            Some(floor) if floor > 0.01 * h0 => Failure::MeanOutOfReach(off, floor),
            _ => Failure::MeanOff(off),
        });
    }
    if wind_mps <= 15.0 && !(fig.a_v_max_mps2 <= RIDE_LIMIT_MPS2) {
        out.push(Failure::Ride(fig.a_v_max_mps2));
    }
    let in_25 = fig.gap_min_m >= 0.75 * h0 && fig.gap_max_m <= 1.25 * h0;
    match vehicle {
        Vehicle::EdsMg if wind_mps <= 40.0 => {
            if !in_25 {
                out.push(Failure::Band25(fig.gap_min_m, fig.gap_max_m));
            }
            if !(fig.a_v_max_mps2 <= EDS_ACCEL_MPS2) {
                out.push(Failure::EdsAccel(fig.a_v_max_mps2));
            }
        }
        Vehicle::EmsMg => {
            if speed_kmh <= 300.0 + 1e-9 && !in_25 {
                out.push(Failure::Band25(fig.gap_min_m, fig.gap_max_m));
            }
            if (speed_kmh - BOUND_SPEED_KMH).abs() < 1e-9 && (wind_mps - 15.0).abs() < 1e-9 {
                match fig.bound_half_band_m {
                    Some(b) if b > 0.0 => {
                        let r = fig.half_band_m / b;
                        if !(r <= BOUND_FACTOR) {
                            out.push(Failure::OverBound(r));
                        }
                    }
                    _ => out.push(Failure::NoBound),
                }
            }
        }
        _ => {}
    }
    out
}

/// The speed band a speed falls in, for the table: 150–300, 310–450, 460–600 km/h (others
/// by the nearest 150 km/h).
pub fn speed_band(speed_kmh: f64) -> (f64, f64) {
    match speed_kmh {
        v if v <= 300.0 + 1e-9 => (150.0, 300.0),
        v if v <= 450.0 + 1e-9 => (310.0, 450.0),
        _ => (460.0, 600.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn good(h0: f64) -> Figures {
        Figures {
            h0_m: h0,
            gap_min_m: 0.9 * h0,
            gap_max_m: 1.1 * h0,
            mean_last_s_m: 1.005 * h0,
            a_v_max_mps2: 0.1,
            half_band_m: 0.1 * h0,
            bound_half_band_m: Some(0.08 * h0),
            ..Figures::default()
        }
    }

    #[test]
    fn a_run_inside_every_band_passes() {
        for v in Vehicle::ALL {
            for speed in [150.0, 300.0, 600.0] {
                for u in [0.0, 15.0, 40.0] {
                    let f = check(v, speed, u, &good(0.02), false);
                    assert!(f.is_empty(), "{v:?} {speed} {u}: {f:?}");
                }
            }
        }
    }

    #[test]
    fn each_band_fails_on_its_own() {
        let h0 = 0.02;
        let mut f = good(h0);
        f.contact = true;
        f.trip = true;
        assert_eq!(
            check(Vehicle::Tr06, 400.0, 0.0, &f, false),
            vec![Failure::Contact, Failure::Trip]
        );
        // robustness runs: only contact and trip count
        let mut f = good(h0);
        f.gap_min_m = 0.1 * h0;
        assert!(check(Vehicle::EmsMg, 300.0, 15.0, &f, true).is_empty());
        assert_eq!(
            check(Vehicle::Tr06, 300.0, 15.0, &f, false),
            vec![Failure::GapBelowHalf(0.1 * h0)]
        );
        // EMS-MG ≤ 300 also needs ±25 %; above 300 it does not
        let mut f = good(h0);
        f.gap_max_m = 1.3 * h0;
        assert_eq!(
            check(Vehicle::EmsMg, 300.0, 15.0, &f, false),
            vec![Failure::Band25(0.9 * h0, 1.3 * h0)]
        );
        assert!(check(Vehicle::EmsMg, 310.0, 15.0, &f, false).is_empty());
        // mean off by 1.5 %
        let mut f = good(h0);
        f.mean_last_s_m = 0.985 * h0;
        assert_eq!(
            check(Vehicle::Tr06, 200.0, 0.0, &f, false),
            vec![Failure::MeanOff(0.985 * h0 - h0)]
        );
        // … out of reach only where the floor says so
        f.mean_floor_m = Some(0.005 * h0);
        assert_eq!(
            check(Vehicle::Tr06, 200.0, 0.0, &f, false),
            vec![Failure::MeanOff(0.985 * h0 - h0)]
        );
        f.mean_floor_m = Some(0.012 * h0);
        assert_eq!(
            check(Vehicle::Tr06, 200.0, 0.0, &f, false),
            vec![Failure::MeanOutOfReach(0.985 * h0 - h0, 0.012 * h0)]
        );
        // the ride limit applies for U ≤ 15 only
        let mut f = good(h0);
        f.a_v_max_mps2 = 0.6;
        assert_eq!(
            check(Vehicle::Tr06, 200.0, 15.0, &f, false),
            vec![Failure::Ride(0.6)]
        );
        assert!(check(Vehicle::Tr06, 200.0, 40.0, &f, false).is_empty());
        // EDS-MG: 0.15 at every U ≤ 40
        let mut f = good(0.15);
        f.a_v_max_mps2 = 0.2;
        assert_eq!(
            check(Vehicle::EdsMg, 500.0, 40.0, &f, false),
            vec![Failure::EdsAccel(0.2)]
        );
    }

    #[test]
    fn ems_600_at_15_is_held_to_the_bound() {
        let mut f = good(0.02);
        f.half_band_m = 0.0077;
        f.bound_half_band_m = Some(0.0052);
        assert!(check(Vehicle::EmsMg, 600.0, 15.0, &f, false).is_empty()); // 1.48×
        f.half_band_m = 0.0080;
        match check(Vehicle::EmsMg, 600.0, 15.0, &f, false).as_slice() {
            [Failure::OverBound(r)] => assert!((r - 0.008 / 0.0052).abs() < 1e-12),
            other => panic!("{other:?}"),
        }
        // only at 600 km/h and U = 15
        assert!(check(Vehicle::EmsMg, 600.0, 40.0, &f, false).is_empty());
        f.bound_half_band_m = None;
        assert_eq!(
            check(Vehicle::EmsMg, 600.0, 15.0, &f, false),
            vec![Failure::NoBound]
        );
        // NaN figures fail rather than pass
        let mut f = good(0.02);
        f.gap_min_m = f64::NAN;
        f.a_v_max_mps2 = f64::NAN;
        assert_eq!(check(Vehicle::Tr06, 200.0, 0.0, &f, false).len(), 2);
    }

    #[test]
    fn speed_bands() {
        assert_eq!(speed_band(150.0), (150.0, 300.0));
        assert_eq!(speed_band(300.0), (150.0, 300.0));
        assert_eq!(speed_band(310.0), (310.0, 450.0));
        assert_eq!(speed_band(600.0), (460.0, 600.0));
    }
}
