//! The fault matrix (issue 12 item 6): a reduced `host-sim faults` over all three host links
//! through the real binary, its JUnit XML read back by Python's `xml.etree` (a JUnit reader),
//! its Markdown table, and the negative control — an expectation that must fail does fail.
use std::path::{Path, PathBuf};
use std::process::Command;

use maglev_host_sim::fault_matrix::{self, MatrixOptions, cases};
use maglev_host_sim::runner::LinkSpec;

fn ems() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs/ems-mg.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-faults-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `tests failures errors` of the whole report and `name:verdict` of each test case, as
/// Python's `xml.etree.ElementTree` reads `faults.xml`.
fn junit_by_python(xml: &Path) -> (String, Vec<String>) {
    let script = r#"
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
assert root.tag == "testsuites", root.tag
print(root.get("tests"), root.get("failures"), root.get("errors"))
for suite in root.findall("testsuite"):
    for case in suite.findall("testcase"):
        verdict = "failure" if case.find("failure") is not None else (
            "error" if case.find("error") is not None else "pass")
        print(f"{suite.get('name')}/{case.get('name')}:{verdict}")
"#;
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(xml)
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "xml.etree could not read {}: {}",
        xml.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut lines = text.lines();
    let head = lines.next().unwrap_or_default().to_string();
    (head, lines.map(str::to_string).collect())
}

#[test]
fn reduced_matrix_passes_on_every_host_link_and_the_junit_parses() {
    let out = tmp("reduced");
    let run = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .arg("faults")
        .arg(ems())
        .args(["--out", out.to_str().unwrap()])
        .args([
            "--cases",
            "gap_dropout,plant_stall,can_loss_burst,can_babble",
        ])
        .args(["--links", "inproc,iceoryx2,can-loopback"])
        .args(["--controller-exe", env!("CARGO_BIN_EXE_maglev-ctl")])
        .arg("--negative-control")
        .output()
        .expect("host-sim runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        run.status.success(),
        "exit {:?}\n{stdout}\n{stderr}",
        run.status
    );
    // 2 plant-side cases × 3 links + 2 CAN cases on can-loopback + the control × 3 links.
    let (head, verdicts) = junit_by_python(&out.join("faults.xml"));
    assert_eq!(head, "11 3 0", "{verdicts:?}");
    for v in &verdicts {
        let want = if v.contains("/negative_control:") {
            "failure"
        } else {
            "pass"
        };
        assert!(v.ends_with(&format!(":{want}")), "{v}\n{stderr}");
    }
    for link in ["inproc", "iceoryx2", "can-loopback"] {
        assert!(
            verdicts
                .iter()
                .any(|v| v.starts_with(&format!("faults.{link}/gap_dropout:")))
        );
    }
    assert!(
        !verdicts.iter().any(|v| v.starts_with("faults.inproc/can_")),
        "{verdicts:?}"
    );
    let md = std::fs::read_to_string(out.join("faults.md")).unwrap();
    assert!(
        md.contains("| case | what | inproc | iceoryx2 | can-loopback |"),
        "{md}"
    );
    assert!(md.contains("| can_babble |"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn negative_control_fails_and_a_failing_case_exits_3() {
    let s = maglev_host_sim::scenario::load(&ems(), &["sim.duration_s=1.5".into()]).unwrap();
    let opts = MatrixOptions {
        links: vec![LinkSpec::Inproc],
        controller_exe: None,
    };
    let r = fault_matrix::run_case(&s, &cases::negative_control(), &LinkSpec::Inproc, &opts);
    assert!(r.error.is_none(), "{r:?}");
    assert!(!r.passed(), "the control's expectation must fail: {r:?}");
    let failing = r.checks.iter().find(|c| !c.passed).unwrap();
    assert!(failing.expected.contains("unnoticed"), "{failing:?}");
    // Through the binary: a case that fails (a run that ends while its fault still acts, so it
    // cannot have recovered) makes `faults` exit 3, and the table says FAIL.
    let out = tmp("exit3");
    let run = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .arg("faults")
        .arg(ems())
        .args(["--out", out.to_str().unwrap()])
        .args([
            "--cases",
            "gap_dropout",
            "--links",
            "inproc",
            "--duration-s",
            "1.005",
        ])
        .output()
        .expect("host-sim runs");
    assert_eq!(
        run.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let md = std::fs::read_to_string(out.join("faults.md")).unwrap();
    assert!(
        md.contains("| gap_dropout |") && md.contains("FAIL"),
        "{md}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

fn standard_case(name: &str) -> fault_matrix::Case {
    cases::standard()
        .into_iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

/// The controller killed and restarted mid-run on every host link (over iceoryx2 a real
/// `maglev-ctl` is SIGKILLed and a new one spawned): the death is counted, the amplifiers
/// hold, the handshake runs again, the resume stays within the bumpless bound. The same run
/// checked against a 1 V bound fails on its bumpless check alone (the check can fail).
#[test]
fn controller_restart_resumes_bumplessly_on_every_host_link() {
    let s = maglev_host_sim::scenario::load(&ems(), &["sim.duration_s=1.6".into()]).unwrap();
    let links = [LinkSpec::Inproc, LinkSpec::Iceoryx2, LinkSpec::CanLoopback];
    let opts = MatrixOptions {
        links: links.to_vec(),
        controller_exe: Some(env!("CARGO_BIN_EXE_maglev-ctl").into()),
    };
    let case = standard_case("controller_restart");
    for link in &links {
        let r = fault_matrix::run_case(&s, &case, link, &opts);
        assert!(r.passed(), "{link}: {r:#?}");
        let step = r
            .checks
            .iter()
            .find(|c| c.expected.starts_with("bumpless"))
            .expect("a bumpless check");
        eprintln!("{link}: {}", step.observed);
    }
    let mut tight = case.clone();
    if let Some(b) = tight.expect.bumpless.as_mut() {
        b.max_step_v = 1.0;
    }
    let r = fault_matrix::run_case(&s, &tight, &LinkSpec::Inproc, &opts);
    let failed: Vec<_> = r.checks.iter().filter(|c| !c.passed).collect();
    assert_eq!(failed.len(), 1, "{r:#?}");
    assert!(failed[0].expected.starts_with("bumpless"), "{failed:?}");
}

/// The accelerometer stuck for 200 ticks on every host link: rejected (`ACCEL_REJECTED`, the
/// firmware's `accel_guard`) without a hold or trip, taken back after the fault, no contact.
/// (Without the rejection the stuck reading put the car on the rail.) The same run checked
/// for the bit gone already at the fault's end fails on that check alone: the accelerometer
/// is taken back only once its reading has moved on 20 ticks (the check can fail).
#[test]
fn accel_stuck_is_rejected_and_the_car_stays_up_on_every_host_link() {
    let s = maglev_host_sim::scenario::load(&ems(), &["sim.duration_s=1.6".into()]).unwrap();
    let links = [LinkSpec::Inproc, LinkSpec::Iceoryx2, LinkSpec::CanLoopback];
    let opts = MatrixOptions {
        links: links.to_vec(),
        controller_exe: Some(env!("CARGO_BIN_EXE_maglev-ctl").into()),
    };
    let case = standard_case("accel_stuck");
    for link in &links {
        let r = fault_matrix::run_case(&s, &case, link, &opts);
        assert!(r.passed(), "{link}: {r:#?}");
    }
    let mut blind = case.clone();
    blind.expect.detect.clear();
    blind.expect.cleared = Some(fault_matrix::expect::Cleared {
        mask: maglev_shared::status::command::ACCEL_REJECTED,
        within_ticks: 0,
    });
    let r = fault_matrix::run_case(&s, &blind, &LinkSpec::Inproc, &opts);
    let failed: Vec<_> = r.checks.iter().filter(|c| !c.passed).collect();
    assert_eq!(failed.len(), 1, "{r:#?}");
    assert!(failed[0].expected.starts_with("cleared"), "{failed:?}");
}

/// Bus-off for 20 ticks on can-loopback: counted as bus errors, the amplifiers hold, the
/// controller holds and recovers; a bus-off that outlasts the run cannot recover (fails).
#[test]
fn bus_off_is_counted_held_and_recovered() {
    let s = maglev_host_sim::scenario::load(&ems(), &["sim.duration_s=1.6".into()]).unwrap();
    let opts = MatrixOptions {
        links: vec![LinkSpec::CanLoopback],
        controller_exe: None,
    };
    let case = standard_case("can_bus_off");
    let r = fault_matrix::run_case(&s, &case, &LinkSpec::CanLoopback, &opts);
    assert!(r.passed(), "{r:#?}");
    assert!(
        r.checks
            .iter()
            .any(|c| c.observed == "bus_errors = 20" && c.passed),
        "{r:#?}"
    );
    let mut forever = case.clone();
    forever.fault.duration_ticks = None;
    let r = fault_matrix::run_case(&s, &forever, &LinkSpec::CanLoopback, &opts);
    assert!(!r.passed(), "{r:#?}");
}

/// A gap-sensor offset on any magnet, the end ones included, on every host link (issue 10,
/// `docs/gap-law-measurements.md`, fourth and fifth sessions): the same +1 mm offset on an end
/// magnet used to reach contact (the pitch skyhook ran on a velocity estimated from the
/// measured forces, which the offset biases); with the front accelerometer the pitch mode's
/// velocity and its force observer come from the measured pitch acceleration. The standard
/// matrix has the case on every magnet; the same offset with the front accelerometer missing
/// (the force-model fallback, today's pitch path) still reaches contact on an end magnet — the
/// check can fail, and what keeps the car up is the new sensor.
#[test]
fn gap_offset_on_an_end_magnet_keeps_the_car_off_the_guideway() {
    let s = maglev_host_sim::scenario::load(&ems(), &["sim.duration_s=2.5".into()]).unwrap();
    let links = [LinkSpec::Inproc, LinkSpec::Iceoryx2, LinkSpec::CanLoopback];
    let opts = MatrixOptions {
        links: links.to_vec(),
        controller_exe: Some(env!("CARGO_BIN_EXE_maglev-ctl").into()),
    };
    for name in [
        "gap_offset_m0",
        "gap_offset",
        "gap_offset_m2",
        "gap_offset_m3",
    ] {
        let case = standard_case(name);
        for link in &links {
            let r = fault_matrix::run_case(&s, &case, link, &opts);
            assert!(r.passed(), "{name} on {link}: {r:#?}");
        }
    }
    let mut blind = s.clone().into_inner();
    let mut dropout = fault_matrix::cases::fault(maglev_scenario::FaultKind::AccelFrontDropout, 0);
    dropout.start_tick = 0;
    dropout.duration_ticks = None;
    blind.faults.push(dropout);
    let blind = blind.validate().unwrap();
    let case = standard_case("gap_offset_m0");
    let r = fault_matrix::run_case(&blind, &case, &LinkSpec::Inproc, &opts);
    assert!(!r.passed(), "without the front accelerometer: {r:#?}");
}
