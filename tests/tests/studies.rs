//! Closed-loop studies against bounds: the findings the reproduction report rests on.
//! Each test can fail: they compare the sampled firmware loop with the paper's continuous loop,
//! with static/closed-form estimates and with the linear analysis (NOTES #19).
use std::path::PathBuf;

use maglev_host_sim::analysis::{Gains, linear_stability};
use maglev_host_sim::batch::{run_many, run_point};
use maglev_scenario::VehicleDerived;
use maglev_scenario::{LoopForm, Scenario, ValidScenario};

fn load(name: &str, sets: &[&str]) -> ValidScenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../hil-configs")
        .join(name);
    // These studies are about the paper's law (issue 10 made the gap law the files' default).
    let pin = ["controller.law=paper", "controller.estimator=ideal"];
    let sets: Vec<String> = pin.iter().chain(sets).map(|s| s.to_string()).collect();
    maglev_host_sim::scenario::load(&path, &sets).unwrap()
}

/// TR06 (Section 5): the sampled firmware loop (with its 2 ms derivative filter) matches the
/// paper's continuous loop, and the mid-span deflection is the static one times a dynamic factor
/// near 1 (v = 400 km/h is well below the critical speed 2 f1 L = 1160 km/h).
#[test]
fn tr06_sampled_matches_paper_loop_and_statics() {
    let sampled = run_point(&load("tr06.toml", &[]), &[]).unwrap();
    let mut s = load("tr06.toml", &[]).into_inner();
    s.controller.loop_form = LoopForm::Paper;
    let s = s.validate().unwrap();
    let paper = run_point(&s, &[]).unwrap();
    for p in [&sampled, &paper] {
        assert!(p.error.is_none() && !p.stopped_by_event, "{:?}", p.error);
        assert!(p.metrics.gap_min_m > 0.005, "gap {}", p.metrics.gap_min_m);
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(rel(sampled.metrics.mid_disp_max_m, paper.metrics.mid_disp_max_m) < 0.01);
    assert!(rel(sampled.metrics.a_v_max_mps2, paper.metrics.a_v_max_mps2) < 0.15);
    let d = VehicleDerived::from_scenario(&s);
    let (l, c) = (s.guideway.span_length_m, s.vehicle.length_m);
    let q = d.weight_n / c;
    let static_m = q * c * (8.0 * l.powi(3) - 4.0 * l * c * c + c.powi(3))
        / (384.0 * s.guideway.flexural_rigidity_nm2);
    let daf = sampled.metrics.mid_disp_max_m / static_m;
    assert!((0.95..1.3).contains(&daf), "dynamic factor {daf}");
}

/// The unfiltered sampled D term with K_d > Γ0 is unstable (TR06: 0.04 vs 0.0089): the run
/// reaches contact, while the paper's continuous law, which adds K_d to Γ0 (Eq. 6), does not.
#[test]
fn unfiltered_sampled_derivative_fails_when_kd_exceeds_inductance() {
    let s = load("tr06.toml", &["controller.derivative_filter_s=0"]);
    let p = run_point(&s, &[]).unwrap();
    assert!(
        p.stopped_by_event && p.metrics.gap_min_m <= 0.0,
        "expected contact, gap {}",
        p.metrics.gap_min_m
    );
}

/// NOTES #19 in the time domain: with Table 3 gains the EDS-MG diverges slowly and a long run
/// (150 km/h, 15 s) reaches contact, the EMS-MG does not; relay-tuned gains hold the EDS-MG.
#[test]
fn eds_mg_diverges_with_table3_gains_and_relay_gains_hold_it() {
    let base = [
        "speed_kmh=150",
        "wind.enabled=false",
        "irregularity.enabled=false",
    ];
    let eds = load("eds-mg.toml", &base);
    let ems = load("ems-mg.toml", &base);
    let relay = load(
        "eds-mg.toml",
        &[
            &base[..],
            &[
                "controller.kp=1384",
                "controller.ki=53307",
                "controller.kd=14.98",
            ],
        ]
        .concat(),
    );
    let r = run_many(&[eds.clone(), ems, relay.clone()], &[], 2, "test");
    let (eds_r, ems_r, relay_r) = (
        r[0].as_ref().unwrap(),
        r[1].as_ref().unwrap(),
        r[2].as_ref().unwrap(),
    );
    assert!(
        eds_r.metrics.gap_min_m <= 0.0,
        "EDS-MG Table 3 should reach contact: {}",
        eds_r.metrics.gap_min_m
    );
    assert!(ems_r.metrics.gap_min_m > 0.0 && !ems_r.stopped_by_event);
    assert!(
        relay_r.metrics.gap_min_m > 0.1 && !relay_r.stopped_by_event,
        "relay gains: {}",
        relay_r.metrics.gap_min_m
    );
    let g = |s: &Scenario| Gains {
        kp: s.controller.kp,
        ki: s.controller.ki,
        kd: s.controller.kd,
    };
    assert!(!linear_stability(&eds, g(&eds)).is_stable());
    assert!(linear_stability(&relay, g(&relay)).is_stable());
}

/// The LQR is a spring χ and a damper √(2 M0 χ) on the heave (Eq. 15): at 600 km/h in the
/// U = 15 m/s wind, χ = 100 N/m changes almost nothing, χ = 1e6 N/m keeps the EMS-MG's
/// a_v,max within 0.05 g and cuts the heave drift of the gap (NOTES #8) to under a quarter.
/// (The LQR acts on heave only: the pitch drift remains.)
#[test]
fn lqr_weight_needed_for_ride_comfort() {
    let runs: Vec<ValidScenario> = [0.0, 100.0, 1.0e6]
        .iter()
        .map(|chi| {
            load(
                "ems-mg.toml",
                &["speed_kmh=600", &format!("controller.lqr.chi={chi}")],
            )
        })
        .collect();
    let r = run_many(&runs, &[], 2, "test");
    let a: Vec<f64> = r
        .iter()
        .map(|p| p.as_ref().unwrap().metrics.a_v_max_mps2)
        .collect();
    assert!(
        (a[1] - a[0]).abs() / a[0] < 0.2,
        "chi 100 should barely matter: {a:?}"
    );
    assert!(a[2] < 0.05 * 9.81, "chi 1e6 should keep 0.05 g: {a:?}");
    let drift = |i: usize| r[i].as_ref().unwrap().metrics.gap_max_m - 0.02;
    assert!(
        drift(2) < 0.25 * drift(0),
        "gap drift: chi 0 {} m, chi 1e6 {} m",
        drift(0),
        drift(2)
    );
}

/// Without wind, the mid-span acceleration grows with speed and the PID-only EMS-MG keeps
/// its gap (no contact) over the whole speed range.
#[test]
fn no_wind_speed_trend() {
    let runs: Vec<ValidScenario> = [150.0, 300.0, 450.0, 600.0]
        .iter()
        .map(|v| {
            load(
                "ems-mg.toml",
                &[&format!("speed_kmh={v}"), "wind.enabled=false"],
            )
        })
        .collect();
    let r = run_many(&runs, &[], 2, "test");
    let amid: Vec<f64> = r
        .iter()
        .map(|p| p.as_ref().unwrap().metrics.a_mid_max_le100hz_mps2)
        .collect();
    assert!(amid[3] > amid[1] && amid[1] > 0.0, "{amid:?}");
    for p in &r {
        let p = p.as_ref().unwrap();
        assert!(
            p.metrics.gap_min_m > 0.0 && p.safety_trip_s.is_none(),
            "{:?}",
            p.metrics
        );
    }
}
