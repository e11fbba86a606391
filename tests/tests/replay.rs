//! `host-sim replay` in-process: a recorded default run (inproc, lockstep) replays bit for bit;
//! a changed controller gain makes the replay fail at a named tick and field (negative control).

use maglev_host_sim::output::mcap_log;
use maglev_host_sim::replay::{ReplayError, replay};
use maglev_host_sim::runner::{LinkSpec, RunOptions, run_scenario};

fn recorded_run(dir: &std::path::Path) -> std::path::PathBuf {
    let scenario = maglev_host_sim::scenario::load(
        std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../hil-configs/ems-mg.toml"
        )),
        &["sim.duration_s=0.5".into()],
    )
    .unwrap();
    let r = run_scenario(&scenario, &RunOptions::new(LinkSpec::Inproc)).unwrap();
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.records.len(), 500);
    let toml = toml_text(&scenario);
    let path = dir.join("samples.mcap");
    mcap_log::write(
        &path,
        &r.records,
        scenario.sim.control_period_s,
        Some(&toml),
    )
    .unwrap();
    path
}

fn toml_text(s: &maglev_scenario::Scenario) -> String {
    maglev_host_sim::scenario::to_toml(s).unwrap()
}

#[test]
fn replay_reproduces_a_recorded_run_and_catches_a_changed_gain() {
    let dir = std::env::temp_dir().join(format!("replay-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = recorded_run(&dir);
    let ok = replay(&path, &[]).unwrap();
    assert_eq!(ok.ticks, 500);
    let err = replay(&path, &["controller.gap.flux_tau_s=0.02".into()]).unwrap_err();
    let _ = std::fs::remove_dir_all(&dir);
    match &err {
        ReplayError::Mismatch { tick, field, .. } => {
            assert!(*tick < 500, "{err}");
            assert!(!field.is_empty(), "{err}");
        }
        e => panic!("expected a mismatch, got {e}"),
    }
    assert!(err.to_string().contains("differs"), "{err}");
}
