//! The gap-holding law on a small grid of the reproduction's gap-law section (issue 10 item 6),
//! with the section's own conditions (`studies::gap_law::set_conditions`): the bands the law
//! holds today, and the rigid-car bound (`maglev_host_sim::bound`) as a physical lower limit
//! that no run may beat. Each assertion fails when the law stops holding the gap.
use std::path::PathBuf;

use maglev_host_sim::batch::{PointResult, run_many};
use maglev_host_sim::bound::{BoundOptions, min_half_band};
use maglev_host_sim::studies::History;
use maglev_host_sim::studies::gap_law::bound::{BOUND_STEP_TICKS, track};
use maglev_host_sim::studies::gap_law::{band_m, set_conditions};
use maglev_scenario::{LawForm, ValidScenario};

/// A shipped scenario as the gap-law section runs it: its own law (the gap law), estimator
/// and designed gains, at `speed_kmh` in a U = 15 m/s wind.
fn gap_law(name: &str, speed_kmh: f64) -> ValidScenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../hil-configs")
        .join(name);
    let mut s = maglev_host_sim::scenario::load(&path, &[])
        .unwrap()
        .into_inner();
    assert_eq!(s.controller.law, LawForm::Gap, "{name} ships the gap law");
    set_conditions(&mut s, speed_kmh, Some(15.0));
    s.validate().unwrap()
}

fn half_band_m(p: &PointResult, h0: f64) -> f64 {
    (p.metrics.gap_max_m - h0)
        .abs()
        .max((p.metrics.gap_min_m - h0).abs())
}

/// EDS-MG at 300 km/h within h0 ± 25 % and a_v,max ≤ 0.15 m/s² (the Table 3 PID drifts to
/// contact, NOTES #19); EMS-MG at 300 and 600 km/h without contact or trip, its smallest gap
/// above h0/4 and a_v,max within 0.05 g; at 600 km/h its half-band is at least the bound's at
/// its own a_v,max (no causal law beats perfect preview) and within 4× it (2.4× today; the
/// issue's target is 1.5×, which the report judges).
#[test]
fn gap_law_holds_the_gaps_of_a_small_grid_and_respects_the_bound() {
    let scenarios = [
        gap_law("eds-mg.toml", 300.0),
        gap_law("ems-mg.toml", 300.0),
        gap_law("ems-mg.toml", 600.0),
    ];
    let keep: Vec<String> = History::gaps()
        .chain(History::magnet_disps())
        .map(|h| h.column())
        .collect();
    let keep: Vec<&str> = keep.iter().map(String::as_str).collect();
    let r = run_many(&scenarios, &keep, 2, "test");
    let runs: Vec<&PointResult> = r.iter().map(|p| p.as_ref().unwrap()).collect();
    for p in &runs {
        assert!(p.error.is_none() && !p.stopped_by_event, "{:?}", p.error);
        assert!(
            !p.metrics.contact(),
            "contact at {} km/h",
            p.scenario.speed_kmh
        );
        assert!(p.safety_trip_s.is_none(), "trip at {:?} s", p.safety_trip_s);
    }
    let (eds, ems300, ems600) = (runs[0], runs[1], runs[2]);
    let (lo, hi) = band_m(0.15);
    let m = &eds.metrics;
    assert!(
        m.gap_min_m >= lo && m.gap_max_m <= hi,
        "EDS-MG gaps {}–{} m",
        m.gap_min_m,
        m.gap_max_m
    );
    assert!(m.a_v_max_mps2 <= 0.15, "EDS-MG a_v,max {}", m.a_v_max_mps2);
    for p in [ems300, ems600] {
        assert!(
            p.metrics.gap_min_m > 0.005,
            "EMS-MG gap {}",
            p.metrics.gap_min_m
        );
        assert!(
            p.metrics.a_v_max_mps2 <= 0.05 * 9.81,
            "EMS-MG a_v,max {}",
            p.metrics.a_v_max_mps2
        );
    }
    let opts = BoundOptions {
        step_ticks: BOUND_STEP_TICKS,
        start_at_rest: true,
    };
    let law = half_band_m(ems600, 0.02);
    let bound = min_half_band(&track(ems600).unwrap(), ems600.metrics.a_v_max_mps2, opts)
        .unwrap()
        .half_band_m;
    let ratio = law / bound;
    assert!(
        (1.0 - 1e-3..4.0).contains(&ratio),
        "law {law} m, bound {bound} m: {ratio}"
    );
}
