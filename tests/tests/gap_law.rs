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

#[test]
#[ignore = "issue 10 targets not met yet (EMS 300 km/h band 9.8-28 mm, TR06 150 km/h 1.9 mm, EDS 600 km/h 190 mm): the acceptance check for the tuning still to do"]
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
