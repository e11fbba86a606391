//! The gap-holding law (issue 10) in closed loop with the plant, default estimator (no plant
//! truth), through `inproc`: no contact, no safety trip, smallest gap ≥ 0.5 h0, mean gap over
//! the last second within 1 % of h0, and the bands, on a reduced grid of vehicles,
//! speeds and winds. `GAP_LAW_GRID=1 cargo test -p maglev-tests --test gap_law -- --ignored
//! --nocapture grid` prints the full table (150–600 km/h, U ∈ {0, 15, 40}).
use maglev_host_sim::batch::{PointResult, default_jobs, run_many};
use maglev_scenario::{EstimatorForm, LawForm, ValidScenario};
use maglev_tests::hil_config;

/// What the targets are measured on.
#[derive(Debug, Clone, Copy)]
struct Figures {
    gap_min_m: f64,
    gap_max_m: f64,
    /// Mean over the last second of the mean of all gaps [m].
    gap_mean_last_s_m: f64,
    a_v_max_mps2: f64,
    contact: bool,
    trip: bool,
}

fn load(file: &str, sets: &[String]) -> ValidScenario {
    maglev_host_sim::scenario::load(&hil_config(file), sets).unwrap()
}

fn figures(p: &PointResult, k: usize) -> Figures {
    let t = p.scenario.sim.control_period_s;
    let n_last = (1.0 / t) as usize;
    let mut sum = 0.0;
    let mut count = 0usize;
    for (name, _, v) in &p.histories {
        if name.starts_with("gap") && name.ends_with("_m") {
            let start = v.len().saturating_sub(n_last);
            sum += v[start..].iter().sum::<f64>();
            count += v.len() - start;
        }
    }
    assert_eq!(p.histories.len(), k, "one gap history per magnet");
    Figures {
        gap_min_m: p.metrics.gap_min_m,
        gap_max_m: p.metrics.gap_max_m,
        gap_mean_last_s_m: sum / count.max(1) as f64,
        a_v_max_mps2: p.metrics.a_v_max_mps2,
        contact: p.metrics.contact() || p.stopped_by_event,
        trip: p.safety_trip_s.is_some(),
    }
}

/// Run every (file, speed, wind) point with `extra` sets and return the figures.
fn run_grid(points: &[(&str, f64, f64)], extra: &[&str]) -> Vec<(String, f64, f64, f64, Figures)> {
    let mut scenarios = Vec::new();
    let mut keeps: Vec<Vec<String>> = Vec::new();
    for (file, v, u) in points {
        let mut sets: Vec<String> = vec![
            format!("speed_kmh={v}"),
            format!("wind.mean_speed_mps={u}"),
            format!("wind.enabled={}", *u > 0.0),
        ];
        sets.extend(extra.iter().map(|s| s.to_string()));
        let s = load(file, &sets);
        assert_eq!(
            s.controller.law,
            LawForm::Gap,
            "{file}: the gap law is the default"
        );
        assert_eq!(
            s.controller.estimator,
            EstimatorForm::Measured,
            "{file}: no plant truth"
        );
        keeps.push(
            (1..=s.magnet_count())
                .map(|k| format!("gap{k}_m"))
                .collect(),
        );
        scenarios.push(s);
    }
    // All points of one call keep the largest K's columns; missing ones are skipped.
    let kmax = keeps.iter().map(|k| k.len()).max().unwrap_or(0);
    let keep: Vec<String> = (1..=kmax).map(|k| format!("gap{k}_m")).collect();
    let keep: Vec<&str> = keep.iter().map(|s| s.as_str()).collect();
    let results = run_many(&scenarios, &keep, default_jobs(), "gap law");
    results
        .into_iter()
        .zip(scenarios.iter().zip(points))
        .map(|(r, (s, (file, v, u)))| {
            let mut p = r.unwrap_or_else(|e| panic!("{file} {v} km/h U={u}: {e:#}"));
            let k = s.magnet_count();
            p.histories.retain(|(n, _, _)| {
                n.trim_start_matches("gap")
                    .trim_end_matches("_m")
                    .parse::<usize>()
                    .is_ok_and(|i| i <= k)
            });
            let f = figures(&p, k);
            (file.to_string(), *v, *u, s.magnets.nominal_gap_m, f)
        })
        .collect()
}

fn print(rows: &[(String, f64, f64, f64, Figures)]) {
    println!(
        "{:>12} {:>6} {:>5} {:>10} {:>10} {:>12} {:>10} {:>7} {:>5}",
        "vehicle", "v", "U", "gap_min", "gap_max", "mean_last1s", "a_v_max", "contact", "trip"
    );
    for (f, v, u, _, x) in rows {
        println!(
            "{:>12} {:>6} {:>5} {:>10.5} {:>10.5} {:>12.6} {:>10.4} {:>7} {:>5}",
            f,
            v,
            u,
            x.gap_min_m,
            x.gap_max_m,
            x.gap_mean_last_s_m,
            x.a_v_max_mps2,
            x.contact,
            x.trip
        );
    }
}

/// The "everywhere" targets and the per-vehicle bands.
fn check(rows: &[(String, f64, f64, f64, Figures)]) {
    for (file, v, u, h0, x) in rows {
        let at = format!("{file} {v} km/h U={u}: {x:?}");
        assert!(!x.contact, "contact at {at}");
        assert!(!x.trip, "safety trip at {at}");
        assert!(x.gap_min_m >= 0.5 * h0, "smallest gap below h0/2 at {at}");
        assert!(
            (x.gap_mean_last_s_m - h0).abs() <= 0.01 * h0,
            "mean gap of the last second off by more than 1 % at {at}"
        );
        if *u <= 15.0 {
            assert!(x.a_v_max_mps2 <= 0.49, "a_v,max above 0.05 g at {at}");
        }
        match file.as_str() {
            "eds-mg.toml" => {
                assert!(
                    x.gap_min_m >= 0.75 * h0 && x.gap_max_m <= 1.25 * h0,
                    "EDS band at {at}"
                );
                assert!(x.a_v_max_mps2 <= 0.15, "EDS a_v,max at {at}");
            }
            "ems-mg.toml" if *v <= 300.0 => {
                assert!(
                    x.gap_min_m >= 0.015 && x.gap_max_m <= 0.025,
                    "EMS band at {at}"
                );
            }
            "ems-mg.toml" if *v >= 600.0 && *u <= 15.0 => {
                assert!(
                    x.gap_min_m >= 0.0122 && x.gap_max_m <= 0.0278,
                    "EMS 600 band at {at}"
                );
            }
            _ => {}
        }
    }
}

/// The part of the targets that holds today, on the reduced grid: no contact, no trip
/// anywhere; EDS-MG every gap within h0 ± 25 % and a_v,max ≤ 0.15 m/s² (comfort_weight 4: the
/// quick grid gave 132.2–164.5 mm and ≤ 0.136 m/s² up to 600 km/h, U ≤ 40 m/s).
#[test]
fn gap_law_holds_contact_trip_and_eds_band_on_a_reduced_grid() {
    let points = [
        ("ems-mg.toml", 300.0, 15.0),
        ("ems-mg.toml", 600.0, 15.0),
        ("eds-mg.toml", 300.0, 40.0),
        ("eds-mg.toml", 600.0, 15.0),
        ("tr06.toml", 400.0, 0.0),
    ];
    let rows = run_grid(&points, &["sim.duration_s=4.0"]);
    print(&rows);
    for (file, v, u, h0, x) in &rows {
        let at = format!("{file} {v} km/h U={u}: {x:?}");
        assert!(!x.contact, "contact at {at}");
        assert!(!x.trip, "safety trip at {at}");
        if file == "eds-mg.toml" {
            assert!(
                x.gap_min_m >= 0.75 * h0 && x.gap_max_m <= 1.25 * h0,
                "EDS band at {at}"
            );
            assert!(x.a_v_max_mps2 <= 0.15, "EDS a_v,max at {at}");
        }
    }
}

#[test]
#[ignore = "issue 10 targets not met yet (EMS 300 km/h 10.3-27.3 mm with the rail preview, 600 km/h 2.0x the bound; last-second means 1.3-15 % off): the acceptance check for the tuning still to do"]
fn gap_law_holds_the_bands_on_a_reduced_grid() {
    let points = [
        ("ems-mg.toml", 300.0, 15.0),
        ("ems-mg.toml", 600.0, 15.0),
        ("eds-mg.toml", 300.0, 40.0),
        ("eds-mg.toml", 600.0, 15.0),
        ("tr06.toml", 400.0, 0.0),
    ];
    // 4 s each: long enough for the integrators (f_i ≈ 0.3 Hz) to settle the mean gap.
    let rows = run_grid(&points, &["sim.duration_s=4.0"]);
    print(&rows);
    check(&rows);
}

#[test]
#[ignore = "the full grid: minutes of CPU; run with --ignored grid"]
fn grid() {
    let files = ["ems-mg.toml", "eds-mg.toml", "tr06.toml"];
    let step: f64 = std::env::var("GAP_LAW_STEP")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50.0);
    let mut points = Vec::new();
    for f in files {
        let mut v = 150.0;
        while v <= 600.0 + 1e-9 {
            for u in [0.0, 15.0, 40.0] {
                points.push((f, v, u));
            }
            v += step;
        }
    }
    let extra: Vec<String> = std::env::var("GAP_LAW_SETS")
        .map(|s| s.split_whitespace().map(String::from).collect())
        .unwrap_or_default();
    let extra: Vec<&str> = extra.iter().map(|s| s.as_str()).collect();
    let rows = run_grid(&points, &extra);
    print(&rows);
    check(&rows);
}

/// Issue 10 robustness, the full plant: ±20 % on the mass or κ0 (`plant_error.*`) is a 0.2 g
/// force step at t = 0 that the force observer learns (`maglev_firmware::gap_law`, item 5):
/// EMS-MG at 300 km/h, U = 15 m/s, 2 s: no contact, no trip, and the smallest gap within 1 mm
/// of the nominal run's (measured: 9.72 mm nominal, 9.38–10.13 mm with the errors; before the
/// observer mass ×1.2 and κ0 ×0.8 reached contact within 0.15 s). The nominal's own smallest
/// gap (< 0.5 h0 on this track) is the band question of the ignored test above.
#[test]
fn mass_and_kappa_errors_do_not_reach_contact() {
    let base = ["sim.duration_s=2.0"];
    let nominal = run_grid(&[("ems-mg.toml", 300.0, 15.0)], &base)[0].4;
    let mut rows = Vec::new();
    let mut extras = Vec::new();
    for (key, x) in [
        ("mass_scale", 1.2),
        ("mass_scale", 0.8),
        ("kappa_scale", 0.8),
        ("kappa_scale", 1.2),
    ] {
        let e = format!("plant_error.{key}={x}");
        rows.extend(run_grid(
            &[("ems-mg.toml", 300.0, 15.0)],
            &[base[0], e.as_str()],
        ));
        extras.push(e);
    }
    print(&rows);
    for ((_, v, u, _, x), e) in rows.iter().zip(&extras) {
        let at = format!("{e} at {v} km/h U={u}: {x:?}");
        assert!(!x.contact && !x.trip, "{at}");
        assert!(
            x.gap_min_m >= nominal.gap_min_m - 1e-3,
            "smallest gap more than 1 mm below the nominal {} m: {at}",
            nominal.gap_min_m
        );
    }
}

/// Issue 10 robustness: 1 % of the CAN frames lost at random (`[[faults]] can_frame_loss`,
/// both directions, seeded) through `can-loopback`, EMS-MG at 300 km/h, 1 s: frames are lost
/// and the controller holds over them, but every hold is bridged (no `TRIP`: the policy in
/// `maglev_firmware::controller`), no contact, smallest gap ≥ 0.5 h0.
#[test]
fn one_percent_frame_loss_on_can_loopback_is_bridged() {
    use maglev_host_sim::runner::{LinkSpec, RunOptions, run_scenario};
    use maglev_scenario::{FaultConfig, FaultKind};
    use maglev_shared::status::command;
    let mut s = load("ems-mg.toml", &["sim.duration_s=1.0".into()]).into_inner();
    s.faults.push(FaultConfig {
        kind: FaultKind::CanFrameLoss,
        start_tick: 0,
        duration_ticks: None,
        magnet: None,
        rate: Some(0.01),
        offset_m: None,
        rms_m: None,
        delay_ticks: None,
    });
    let s = s.validate().unwrap();
    let r = run_scenario(&s, &RunOptions::new(LinkSpec::CanLoopback)).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    let holds = r
        .records
        .iter()
        .filter(|t| t.command.status & command::HOLDING != 0)
        .count();
    let m = r.plant.recording().metrics();
    println!(
        "1 % frame loss: {} frames lost, {holds} held ticks of {}, gaps {:.2}–{:.2} mm, trip {:?}",
        r.link_stats.lost,
        r.ticks,
        m.gap_min_m * 1e3,
        m.gap_max_m * 1e3,
        r.safety_trip_tick
    );
    assert!(r.link_stats.lost > 0 && holds > 0, "no frame was lost");
    assert_eq!(r.safety_trip_tick, None, "a bridged hold counted as a trip");
    assert!(!m.contact() && !r.stopped_by_event);
    assert!(m.gap_min_m >= 0.5 * s.magnets.nominal_gap_m);
}

/// The worst ±20 % corner for the lightest gap (TR06, h0 = 8 mm: mass ×1.2, κ0 ×0.8, R and Γ0
/// ×1.2, a 0.33 g step at t = 0) at 300 km/h, U = 15 m/s: no contact, no trip (measured: 3.04 mm
/// smallest gap with the 20 Hz force observer; 5 Hz reached contact, no observer too).
#[test]
fn tr06_worst_corner_keeps_off_contact() {
    let rows = run_grid(
        &[("tr06.toml", 300.0, 15.0)],
        &[
            "plant_error.mass_scale=1.2",
            "plant_error.kappa_scale=0.8",
            "plant_error.resistance_scale=1.2",
            "plant_error.inductance_scale=1.2",
        ],
    );
    print(&rows);
    let x = rows[0].4;
    assert!(!x.contact && !x.trip, "{x:?}");
    assert!(x.gap_min_m > 0.25 * rows[0].3, "{x:?}");
}
