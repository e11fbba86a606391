//! The link must not change the physics (issue 5): lockstep runs of one scenario and seed
//! through `inproc` and `iceoryx2` give bit-identical records, summaries and time series; and a
//! controller process killed mid-run is reported as an error within a bounded time, with what
//! was recorded on disk.
//!
//! TODO(can-loopback): extend `inproc_and_iceoryx2_are_bit_identical` to `can-loopback` with
//! the CAN quantisation bound once that link lands.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use maglev_host_sim::link::iceoryx::WakeUp;
use maglev_host_sim::output;
use maglev_host_sim::runner::{LinkSpec, RunOptions, RunResult, run_scenario};
use maglev_scenario::ValidScenario;
use maglev_tests::{comparable_summary, hil_config, host_sim_bins, temp_dir};

mod can_common;

// The controller in-process, but every sample and command rounded exactly as the CAN codec
// rounds it: if `can-loopback` changes nothing but the quantisation, it must equal this bit
// for bit — the "exact reason" for its difference from `inproc`.
use can_common::QuantisedInproc;

/// EMS-MG at 300 km/h, 0.4 s (400 ticks) with wind and irregularity as in the file.
fn short_scenario() -> (ValidScenario, Vec<String>) {
    let sets = vec!["sim.duration_s=0.4".to_string(), "seed=7".to_string()];
    let path = hil_config("ems-mg.toml");
    let s = maglev_host_sim::scenario::load(&path, &sets).expect("ems-mg.toml loads");
    (s, sets)
}

fn run(
    link: LinkSpec,
    wakeup: Option<WakeUp>,
    s: &ValidScenario,
    sets: &[String],
    ctl: &std::path::Path,
) -> RunResult {
    let mut opts = RunOptions::new(link);
    opts.wakeup = wakeup;
    opts.scenario_path = Some(hil_config("ems-mg.toml"));
    opts.sets = sets.to_vec();
    opts.controller_exe = Some(ctl.to_path_buf());
    // Generous on a shared CI machine; the 100 ms default is exercised by the kill test.
    opts.peer_timeout = Duration::from_millis(2000);
    run_scenario(s, &opts).expect("run starts")
}

#[test]
fn inproc_and_iceoryx2_are_bit_identical() {
    let (_, ctl) = host_sim_bins().expect("binaries");
    let (s, sets) = short_scenario();
    let a = run(LinkSpec::Inproc, None, &s, &sets, &ctl);
    let b = run(LinkSpec::Iceoryx2, Some(WakeUp::BusyPoll), &s, &sets, &ctl);
    // The event wake-up moves the same bytes: identical records too.
    let e = run(LinkSpec::Iceoryx2, Some(WakeUp::Event), &s, &sets, &ctl);
    assert_eq!(e.error, None, "iceoryx2 (event) failed");
    assert!(
        b.records == e.records,
        "iceoryx2 poll and event wake-ups gave different records"
    );
    assert_eq!(a.error, None, "inproc failed");
    assert_eq!(b.error, None, "iceoryx2 failed");
    assert_eq!(a.ticks, 400);
    assert_eq!(a.ticks, b.ticks);

    // The controller must actually have done something, or identity proves nothing.
    let active = a
        .records
        .iter()
        .filter(|r| r.command.voltage_v[0] != 0.0)
        .count();
    assert!(
        active > 300,
        "controller commanded 0 V in {active} of 400 ticks"
    );

    // Every sample and command, bit for bit.
    for (i, (ra, rb)) in a.records.iter().zip(&b.records).enumerate() {
        assert_eq!(
            bytes_of_record(ra),
            bytes_of_record(rb),
            "tick {i}: inproc {ra:?} vs iceoryx2 {rb:?}"
        );
    }
    // Every recorded plant column, bit for bit.
    let (ca, cb) = (a.plant.recording(), b.plant.recording());
    assert_eq!(ca.names(), cb.names());
    for (name, (x, y)) in ca.names().iter().zip(ca.columns().iter().zip(cb.columns())) {
        let xb: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        let yb: Vec<u64> = y.iter().map(|v| v.to_bits()).collect();
        assert!(
            xb == yb,
            "column {name} differs between inproc and iceoryx2"
        );
    }
    assert_eq!(a.link_stats.commands_received, 400);
    assert_eq!(b.link_stats.commands_received, 400);
    assert_eq!(b.link_stats.commands_late, 0);

    // And the files: summary.json (without wall time and link name) and timeseries.csv.
    let (da, db) = (temp_dir("ident-inproc"), temp_dir("ident-iox"));
    output::write_run(&da, &s, &a).expect("write inproc");
    output::write_run(&db, &s, &b).expect("write iceoryx2");
    let read = |d: &std::path::Path, f: &str| std::fs::read_to_string(d.join(f)).expect("read");
    assert_eq!(
        comparable_summary(&read(&da, "summary.json")).expect("json"),
        comparable_summary(&read(&db, "summary.json")).expect("json")
    );
    let (ta, tb) = (read(&da, "timeseries.csv"), read(&db, "timeseries.csv"));
    assert_eq!(ta.lines().count(), 402, "header + 401 rows");
    assert!(
        ta == tb,
        "timeseries.csv differs between inproc and iceoryx2"
    );
    let _ = std::fs::remove_dir_all(&da);
    let _ = std::fs::remove_dir_all(&db);
}

fn bytes_of_record(r: &maglev_host_sim::runner::TickRecord) -> Vec<u32> {
    let s = &r.sample;
    let c = &r.command;
    let mut v = vec![s.version, s.tick, s.magnet_count, s.status];
    v.extend(s.gap_m.iter().chain(&s.current_a).map(|x| x.to_bits()));
    v.extend(
        [
            s.accel_mps2,
            s.truth_disp_m,
            s.truth_vel_mps,
            s.accel_front_mps2,
        ]
        .map(f32::to_bits),
    );
    v.extend([c.version, c.tick, c.magnet_count, c.status]);
    v.extend(c.voltage_v.iter().map(|x| x.to_bits()));
    v.push(c.lqr_force_n.to_bits());
    v
}

#[test]
fn killed_controller_is_reported_and_data_kept() {
    let (host_sim, ctl) = host_sim_bins().expect("binaries");
    let scenario = hil_config("ems-mg.toml");
    let service = format!("kill-test-{}", std::process::id());
    let out = temp_dir("killed");
    // An external controller we can kill; realtime pacing so the kill lands mid-run.
    let mut controller = Command::new(&ctl)
        .args(["--link", "iceoryx2", "--service", &service, "--scenario"])
        .arg(&scenario)
        .args(["--set", "sim.duration_s=5"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start maglev-ctl");
    let mut runner = Command::new(&host_sim)
        .arg("run")
        .arg(&scenario)
        .args([
            "--set",
            "sim.duration_s=5",
            "--link",
            "iceoryx2",
            "--mode",
            "realtime",
        ])
        .args([
            "--external-controller",
            "--service",
            &service,
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start host-sim");
    std::thread::sleep(Duration::from_millis(1200));
    let _ = controller.kill(); // SIGKILL: no chance to say goodbye
    let _ = controller.wait();
    let killed_at = Instant::now();
    // Bounded: the run must end on its own long before the 5 s scenario would.
    let status = loop {
        if let Ok(Some(st)) = runner.try_wait() {
            break st;
        }
        if killed_at.elapsed() > Duration::from_secs(3) {
            let _ = runner.kill();
            panic!("host-sim did not notice the dead controller within 3 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let noticed_after = killed_at.elapsed();
    let output = runner.wait_with_output().expect("output");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !status.success(),
        "host-sim must exit non-zero; stderr: {stderr}"
    );
    assert!(
        stderr.contains("dead or silent"),
        "error must name the dead peer; stderr: {stderr}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json written"),
    )
    .expect("summary is JSON");
    assert_eq!(summary["status"], "failed");
    assert!(
        summary["error"]
            .as_str()
            .is_some_and(|e| e.contains("iceoryx2"))
    );
    let ticks = summary["ticks"].as_u64().expect("ticks");
    assert!(
        (300..4900).contains(&ticks),
        "{ticks} ticks recorded before the failure (killed after ~1.2 s of a 5 s run)"
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("timeseries.csv");
    assert_eq!(
        csv.lines().count() as u64,
        ticks + 2,
        "header + t=0 + one row per tick"
    );
    eprintln!("dead controller noticed {noticed_after:?} after the kill, {ticks} ticks kept");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn can_loopback_is_inproc_plus_exactly_the_can_quantisation() {
    let (s, _) = short_scenario();
    let opts = RunOptions::new(LinkSpec::CanLoopback);
    let can = run_scenario(&s, &opts).expect("can-loopback starts");
    assert_eq!(can.error, None, "can-loopback failed");
    let quantised = maglev_host_sim::runner::run_scenario_with_link(
        &s,
        &opts,
        Box::new(QuantisedInproc::new(&s)),
    )
    .expect("quantised inproc starts");
    let exact = run_scenario(&s, &RunOptions::new(LinkSpec::Inproc)).expect("inproc");
    assert_eq!(can.ticks, 400);
    assert_eq!(can.ticks, quantised.ticks);
    let (rc, rq, ri) = (
        can.plant.recording(),
        quantised.plant.recording(),
        exact.plant.recording(),
    );
    for (name, (x, y)) in rc.names().iter().zip(rc.columns().iter().zip(rq.columns())) {
        let xb: Vec<u64> = x.iter().map(|v| v.to_bits()).collect();
        let yb: Vec<u64> = y.iter().map(|v| v.to_bits()).collect();
        assert!(
            xb == yb,
            "column {name}: can-loopback differs from inproc with CAN quantisation"
        );
    }
    // For the record: how far the quantisation moves the gaps from the unquantised run.
    let c = &rc.cols;
    let mut worst = 0.0f64;
    for k in 0..c.magnets {
        for (a, b) in rc.col(c.gap + k).iter().zip(ri.col(c.gap + k)) {
            worst = worst.max((a - b).abs());
        }
    }
    eprintln!("can-loopback vs inproc over 0.4 s: largest gap difference {worst:.3e} m");
}

#[test]
fn controller_notices_a_killed_runner() {
    let (host_sim, ctl) = host_sim_bins().expect("binaries");
    let scenario = hil_config("ems-mg.toml");
    let service = format!("runner-kill-test-{}", std::process::id());
    let out = temp_dir("runner-killed");
    let mut controller = Command::new(&ctl)
        .args(["--link", "iceoryx2", "--service", &service, "--scenario"])
        .arg(&scenario)
        .args(["--set", "sim.duration_s=5"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start maglev-ctl");
    let mut runner = Command::new(&host_sim)
        .arg("run")
        .arg(&scenario)
        .args([
            "--set",
            "sim.duration_s=5",
            "--link",
            "iceoryx2",
            "--mode",
            "realtime",
        ])
        .args([
            "--external-controller",
            "--service",
            &service,
            "--quiet",
            "--out",
        ])
        .arg(&out)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start host-sim");
    std::thread::sleep(Duration::from_millis(1000));
    let _ = runner.kill();
    let _ = runner.wait();
    let killed_at = Instant::now();
    let status = loop {
        if let Ok(Some(st)) = controller.try_wait() {
            break st;
        }
        if killed_at.elapsed() > Duration::from_secs(3) {
            let _ = controller.kill();
            panic!("maglev-ctl did not notice the dead runner within 3 s");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = controller
        .wait_with_output()
        .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
        .unwrap_or_default();
    assert!(!status.success(), "maglev-ctl must exit non-zero: {stderr}");
    assert!(stderr.contains("runner silent"), "stderr: {stderr}");
    eprintln!(
        "dead runner noticed {:?} after the kill",
        killed_at.elapsed()
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 12 item 4: an external `maglev-ctl` started with another scenario fails at start with
/// one error naming the first differing item — on both sides, before any tick — instead of
/// running to the end with bad commands. Two cases: another vehicle (2 magnets against the
/// plant's 4) and other gains (`controller.kp`).
#[test]
fn mismatched_external_controller_fails_before_the_first_tick() {
    let (host_sim, ctl) = host_sim_bins().expect("binaries");
    let plant = hil_config("ems-mg.toml");
    let cases: [(std::path::PathBuf, Vec<&str>, &str); 2] = [
        (
            hil_config("eds-mg.toml"),
            vec![],
            "magnet_count: plant 4, controller 2",
        ),
        (
            hil_config("ems-mg.toml"),
            vec!["--set", "controller.kp=2.5"],
            "controller.kp: plant 1.2, controller 2.5",
        ),
    ];
    for (n, (ctl_scenario, ctl_sets, want)) in cases.iter().enumerate() {
        let service = format!("mismatch-test-{}-{n}", std::process::id());
        let out = temp_dir("mismatch");
        let controller = Command::new(&ctl)
            .args(["--link", "iceoryx2", "--service", &service, "--scenario"])
            .arg(ctl_scenario)
            .args(ctl_sets)
            .args(["--connect-timeout-s", "20"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start maglev-ctl");
        let t0 = Instant::now();
        let runner = Command::new(&host_sim)
            .arg("run")
            .arg(&plant)
            .args(["--set", "sim.duration_s=0.9", "--link", "iceoryx2"])
            .args(["--external-controller", "--service", &service, "--quiet"])
            .arg("--out")
            .arg(&out)
            .output()
            .expect("run host-sim");
        let ctl_out = controller.wait_with_output().expect("maglev-ctl ends");
        let stderr = String::from_utf8_lossy(&runner.stderr);
        let ctl_err = String::from_utf8_lossy(&ctl_out.stderr);
        eprintln!("host-sim: {stderr}\nmaglev-ctl: {ctl_err}");
        assert!(!runner.status.success(), "host-sim must fail: {stderr}");
        assert!(
            stderr.contains("link iceoryx2: the controller's configuration differs")
                && stderr.contains(want),
            "host-sim's error must name `{want}`: {stderr}"
        );
        assert!(!ctl_out.status.success(), "maglev-ctl must fail: {ctl_err}");
        assert!(
            ctl_err.contains(want),
            "maglev-ctl's error must name `{want}`: {ctl_err}"
        );
        assert!(
            !out.join("timeseries.csv").exists(),
            "no tick may run against a mismatched controller"
        );
        assert!(t0.elapsed() < Duration::from_secs(15), "fails at start");
        let _ = std::fs::remove_dir_all(&out);
    }
}
