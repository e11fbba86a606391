//! Every shipped scenario in `hil-configs/` loads and validates; bad ones fail with the field named.
use std::path::PathBuf;

use maglev_host_sim::scenario;

fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs")
}

#[test]
fn shipped_scenarios_validate() {
    let mut n = 0;
    for entry in std::fs::read_dir(configs_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            scenario::load(&path, &[]).unwrap_or_else(|e| {
                panic!("{}: {}", path.display(), maglev_host_sim::error_chain(&e))
            });
            n += 1;
        }
    }
    assert!(
        n >= 5,
        "expected ems-mg, eds-mg, tr06, rig-vcan, rig-can0; found {n}"
    );
}

#[test]
fn paper_numbers_in_shipped_scenarios() {
    let ems = scenario::load(&configs_dir().join("ems-mg.toml"), &[]).unwrap();
    let eds = scenario::load(&configs_dir().join("eds-mg.toml"), &[]).unwrap();
    let tr06 = scenario::load(&configs_dir().join("tr06.toml"), &[]).unwrap();
    assert_eq!(ems.magnet_count(), 4);
    assert_eq!(eds.magnet_count(), 2);
    assert_eq!(tr06.magnet_count(), 8);
    assert_eq!(
        (ems.controller.kp, ems.controller.ki, ems.controller.kd),
        (1.2, 15.0, 0.040)
    );
    assert_eq!(
        (eds.controller.kp, eds.controller.ki, eds.controller.kd),
        (1.2, 16.0, 0.036)
    );
    assert_eq!(eds.magnets.nominal_gap_m, 0.15);
    // Table 1 guideway: N L = 600 m, the length of the wind field (NOTES #4).
    assert_eq!(
        ems.guideway.spans as f64 * ems.guideway.span_length_m,
        600.0
    );
    assert_eq!(
        (ems.wind.points - 1) as f64 * ems.wind.point_spacing_m,
        600.0
    );
    // t_end = (N L + l)/v at 300 km/h
    assert!((ems.duration_s() - 625.0 / (300.0 / 3.6)).abs() < 1e-12);
}

#[test]
fn missing_and_malformed_files_are_clear_errors() {
    let e = scenario::load(&configs_dir().join("no-such.toml"), &[]).unwrap_err();
    assert!(maglev_host_sim::error_chain(&e).contains("no-such.toml"));
    let dir = std::env::temp_dir().join(format!("maglev-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[vehicle]\nmagnet_positions_m = [30.0]\n").unwrap();
    let e = maglev_host_sim::error_chain(&scenario::load(&bad, &[]).unwrap_err());
    assert!(
        e.contains("vehicle.magnet_positions_m[0]") && e.contains("30"),
        "{e}"
    );
    std::fs::write(&bad, "speed_kmh = = 3").unwrap();
    let e = maglev_host_sim::error_chain(&scenario::load(&bad, &[]).unwrap_err());
    assert!(e.contains("malformed TOML"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}
