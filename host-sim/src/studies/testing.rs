//! Synthetic result sets for the studies' unit tests: the shipped scenarios, runs whose metrics
//! a test sets by hand, and a scratch directory for the figures.

use std::path::PathBuf;

use maglev_plant::{Event, EventKind, Metrics};

use super::{Job, Outcome, Plan, ResultSet, Run, RunKind, Vehicle};
use crate::batch::PointResult;
use crate::report::Verdict;

/// The shipped scenarios on the quick grids.
pub fn plan() -> Plan {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs");
    let load_gap = |v: Vehicle| crate::scenario::load(&dir.join(v.config_file()), &[]).unwrap();
    let load = |v: Vehicle| load_gap(v).with_paper_law();
    Plan {
        ems: load(Vehicle::EmsMg),
        eds: load(Vehicle::EdsMg),
        tr06: load(Vehicle::Tr06),
        ems_gap: load_gap(Vehicle::EmsMg),
        eds_gap: load_gap(Vehicle::EdsMg),
        speeds_kmh: vec![150.0, 300.0, 450.0, 600.0],
        winds_mps: vec![0.0, 10.0, 20.0, 30.0, 40.0],
        quick: true,
        jobs: 2,
    }
}

/// A run with moderate figures, changed by `edit`.
pub fn point(edit: impl FnOnce(&mut Metrics)) -> PointResult {
    let mut metrics = Metrics {
        a_v_max_mps2: 0.1,
        a_mid_max_mps2: 1.0,
        a_mid_max_le100hz_mps2: 0.5,
        a_car_mid_max_mps2: 0.1,
        mid_disp_max_m: 0.005,
        gap_min_m: 0.018,
        gap_max_m: 0.022,
        lqr_force_max_n: 0.0,
        g_max_over_f0: 0.0,
        ticks: 1000,
        not_converged_steps: 0,
        events: Vec::new(),
    };
    edit(&mut metrics);
    PointResult {
        scenario: maglev_scenario::Scenario::default(),
        metrics,
        wall_s: 0.0,
        stopped_by_event: false,
        error: None,
        safety_trip_s: None,
        histories: Vec::new(),
        interrupted: false,
    }
}

/// A contact event (for `Metrics::events`).
pub fn contact() -> Event {
    Event {
        tick: 1,
        t_s: 0.001,
        kind: EventKind::Contact,
        magnet: Some(0),
        value: 0.0,
    }
}

/// A result set of successful runs `(kind, vehicle, x, run)`.
pub fn set(runs: Vec<(RunKind, Vehicle, f64, PointResult)>) -> ResultSet {
    ResultSet {
        runs: runs
            .into_iter()
            .map(|(kind, vehicle, x, p)| Run {
                job: Job {
                    kind,
                    vehicle,
                    x,
                    scenario: p
                        .scenario
                        .clone()
                        .validate()
                        .expect("a test run's scenario is valid"),
                },
                result: Ok(p),
            })
            .collect(),
    }
}

/// `(kind, vehicle, x, run)` for every (x, y) of `curve`, with `metric(y)` setting the figure.
pub fn curve(
    kind: RunKind,
    vehicle: Vehicle,
    curve: &[(f64, f64)],
    metric: impl Fn(&mut Metrics, f64),
) -> Vec<(RunKind, Vehicle, f64, PointResult)> {
    curve
        .iter()
        .map(|&(x, y)| (kind, vehicle, x, point(|m| metric(m, y))))
        .collect()
}

/// A scratch directory for a test's figures.
pub fn out_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("studies-{test}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The verdicts of an outcome, in order.
pub fn verdicts(o: &Outcome) -> Vec<Verdict> {
    o.findings.iter().map(|f| f.verdict).collect()
}
