//! The gap law's own-deflection preview riding level over the car's own bowl
//! (`controller.gap.bowl_preview_scale = 1`, `bowl_follow = 0`; `maglev_firmware::span_bowl`) in
//! closed loop with the full plant through `inproc` (the links are bit-identical by
//! construction), default estimator: it lifts the smallest gap over a bound the shipped law
//! (off) does not reach, without contact or trip.
//!
//! Measured (release, full runs, U = 15 m/s on EMS-MG, no wind on TR06), against the shipped law
//! with the rail preview on: EMS-MG 300 km/h 10.34 → 12.25 mm, TR06 150 km/h 4.51 → 6.90 mm
//! (without the rail preview 9.72 and 3.11 mm; docs/gap-law-measurements.md, sixth session).
use maglev_host_sim::batch::{default_jobs, run_many};
use maglev_tests::hil_config;

const RIDE_LEVEL: [&str; 2] = [
    "controller.gap.bowl_preview_scale=1",
    "controller.gap.bowl_follow=0",
];

/// Smallest gap [m], contact, trip of each (file, speed) with and without the preview.
fn smallest_gaps(points: &[(&str, f64)]) -> Vec<(f64, f64)> {
    let mut scenarios = Vec::new();
    for (file, v) in points {
        for on in [false, true] {
            let mut sets = vec![format!("speed_kmh={v}")];
            if on {
                sets.extend(RIDE_LEVEL.iter().map(|s| s.to_string()));
            }
            scenarios.push(maglev_host_sim::scenario::load(&hil_config(file), &sets).unwrap());
        }
    }
    let results = run_many(&scenarios, &["gap1_m"], default_jobs(), "span bowl");
    let mut out = Vec::new();
    let mut gaps = Vec::new();
    for (r, s) in results.into_iter().zip(&scenarios) {
        let p = r.unwrap_or_else(|e| panic!("{}: {e:#}", s.name));
        assert!(
            !p.metrics.contact() && !p.stopped_by_event,
            "{}: contact",
            s.name
        );
        assert!(p.safety_trip_s.is_none(), "{}: safety trip", s.name);
        gaps.push(p.metrics.gap_min_m);
    }
    for pair in gaps.chunks(2) {
        out.push((pair[0], pair[1]));
    }
    out
}

/// EMS-MG at 300 km/h (the default scenario, U = 15 m/s): smallest gap ≥ 11 mm with the
/// bowl, which the shipped law (rail preview on, bowl off) misses (10.34 mm); TR06 at 150 km/h:
/// ≥ 6 mm = 0.75 h0, which the shipped law misses (4.51 mm).
#[test]
fn riding_level_over_the_own_bowl_lifts_the_smallest_gap() {
    let rows = smallest_gaps(&[("ems-mg.toml", 300.0), ("tr06.toml", 150.0)]);
    eprintln!("smallest gap (off, on) [m]: {rows:?}");
    let [(ems_off, ems_on), (tr_off, tr_on)] = [rows[0], rows[1]];
    assert!(
        ems_off < 11.0e-3 && ems_on >= 11.0e-3,
        "EMS-MG: {ems_off} -> {ems_on}"
    );
    assert!(
        tr_off < 6.0e-3 && tr_on >= 6.0e-3,
        "TR06: {tr_off} -> {tr_on}"
    );
}
