//! Outputs through the real binary (issue 12, "Why"): an unwritable or reused `--out`, symlinks
//! and inputs, contact reported to CI, and SIGINT/SIGTERM at several moments of `run` and
//! `sweep` — the directory's `summary.json` tells the truth and its files are complete.
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn host_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-sim"))
}

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs")
}

fn ems() -> String {
    configs().join("ems-mg.toml").to_string_lossy().into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-outputs-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json"))
        .unwrap_or_else(|e| panic!("summary.json in {}: {e}", dir.display()));
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// Rows of timeseries.csv below the header, each with as many cells as the header.
fn csv_rows(dir: &Path) -> u64 {
    let mut r = csv::Reader::from_path(dir.join("timeseries.csv")).expect("timeseries.csv");
    let width = r.headers().unwrap().len();
    let mut n = 0;
    for rec in r.records() {
        let rec = rec.expect("complete CSV row");
        assert_eq!(rec.len(), width, "row {n} is cut");
        n += 1;
    }
    n
}

/// `/sensor` and `/plant` messages of samples.mcap, read by the mcap crate's reader (summary
/// and footer must be intact).
fn mcap_messages(dir: &Path) -> (u64, u64) {
    let bytes = std::fs::read(dir.join("samples.mcap")).expect("samples.mcap");
    let summary = mcap::Summary::read(&bytes)
        .expect("mcap summary readable")
        .expect("mcap has a summary section");
    let mut n = (0, 0);
    for m in mcap::MessageStream::new(&bytes).expect("mcap readable") {
        let m = m.expect("mcap message");
        match m.channel.topic.as_str() {
            "/sensor" => n.0 += 1,
            "/plant" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON row");
                assert!(v.get("gap1_m").is_some_and(|g| g.is_number()), "{v}");
                n.1 += 1;
            }
            _ => {}
        }
    }
    assert!(summary.stats.is_some());
    n
}

/// Every file of a finished run directory agrees with its summary.json.
fn assert_complete(dir: &Path) -> serde_json::Value {
    let sm = summary(dir);
    let ticks = sm["ticks"].as_u64().expect("ticks");
    assert_eq!(csv_rows(dir), ticks + 1, "CSV rows = ticks + row 0 ({sm})");
    let (sensor, plant) = mcap_messages(dir);
    assert_eq!(sensor, ticks, "one /sensor message per tick");
    assert_eq!(plant, ticks + 1, "one /plant message per recorded row");
    let partial: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".partial."))
        .collect();
    assert!(partial.is_empty(), "temporary files left: {partial:?}");
    sm
}

fn spawn(args: &[&str]) -> Child {
    host_sim()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn host-sim")
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on the pid of our own child.
    let rc = unsafe { libc::kill(child.id() as i32, sig) };
    assert_eq!(rc, 0, "kill");
}

fn wait_for(what: &str, timeout: Duration, mut f: impl FnMut() -> bool) {
    let start = Instant::now();
    while !f() {
        assert!(start.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn finish(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!stderr.contains("panicked"), "{stderr}");
    (out.status.code(), stderr)
}

/// The number of ticks the run has streamed so far (CSV rows on disk, may lag).
fn streamed_bytes(dir: &Path) -> u64 {
    std::fs::metadata(dir.join(".partial.timeseries.csv"))
        .map(|m| m.len())
        .unwrap_or(0)
}

#[test]
fn unwritable_out_fails_before_the_first_tick() {
    // 10⁵ s of lockstep would take hours: the test finishing at all shows it failed at once.
    let out = host_sim()
        .args([
            "run",
            &ems(),
            "--out",
            "/proc/x",
            "--set",
            "sim.duration_s=100000",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("/proc/x"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
}

#[test]
fn reused_out_is_refused_and_force_clears_only_own_files() {
    let d = tmp("reuse");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("gaps.png"), "stale").unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    let args = [
        "run",
        &ems(),
        "--out",
        s(&d),
        "--quiet",
        "--set",
        "sim.duration_s=0.2",
    ];
    let out = host_sim().args(args).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("not empty"), "{e}");
    assert!(!d.join("summary.json").exists());
    // --force: a symlinked summary.json is replaced, never followed; foreign files stay.
    let precious = tmp("precious.txt");
    std::fs::write(&precious, "precious").unwrap();
    std::os::unix::fs::symlink(&precious, d.join("summary.json")).unwrap();
    let out = host_sim().args(args).arg("--force").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "precious");
    assert_eq!(
        std::fs::read_to_string(d.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_ne!(std::fs::read(d.join("gaps.png")).unwrap(), b"stale");
    assert!(
        !std::fs::symlink_metadata(d.join("summary.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(assert_complete(&d)["status"], "ok");
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_file(&precious);
}

#[test]
fn can_log_onto_the_scenario_is_refused() {
    let d = tmp("canlog");
    std::fs::create_dir_all(&d).unwrap();
    let scenario = d.join("scenario.toml");
    std::fs::copy(ems(), &scenario).unwrap();
    let before = std::fs::read(&scenario).unwrap();
    let out_dir = d.join("out");
    let out = host_sim()
        .args([
            "run",
            s(&scenario),
            "--link",
            "can-loopback",
            "--out",
            s(&out_dir),
        ])
        .args([
            "--can-log",
            s(&scenario),
            "--set",
            "sim.duration_s=0.2",
            "--quiet",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("--can-log") && e.contains("input"), "{e}");
    assert_eq!(
        std::fs::read(&scenario).unwrap(),
        before,
        "scenario overwritten"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn contact_is_recorded_and_fail_on_exits_nonzero() {
    // NOTES #19: the literal EDS-MG paper loop reaches contact at 150 km/h.
    let eds = configs().join("eds-mg.toml");
    let run = |d: &Path, extra: &[&str]| {
        host_sim()
            .args(["run", s(&eds), "--out", s(d), "--quiet"])
            .args([
                "--set",
                "controller.loop=paper",
                "--set",
                "controller.law=paper",
            ])
            .args(["--set", "speed_kmh=150"])
            .args(extra)
            .output()
            .unwrap()
    };
    let d = tmp("contact");
    let out = run(&d, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sm = assert_complete(&d);
    assert!(
        sm["outcomes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|o| o == "contact"),
        "{sm}"
    );
    let d2 = tmp("contact-fail");
    let out = run(&d2, &["--fail-on", "contact,missed-ticks"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{e}");
    assert!(e.contains("--fail-on") && e.contains("contact"), "{e}");
    let sm = assert_complete(&d2);
    assert_eq!(sm["status"], "failed", "{sm}");
    assert_eq!(sm["failed_on"], serde_json::json!(["contact"]));
    for d in [d, d2] {
        let _ = std::fs::remove_dir_all(&d);
    }
}

fn realtime_run(d: &Path, link: &str) -> Child {
    spawn(&[
        "run",
        &ems(),
        "--mode",
        "realtime",
        "--link",
        link,
        "--out",
        s(d),
        "--quiet",
        "--set",
        "sim.duration_s=20",
    ])
}

#[test]
fn sigint_early_and_mid_run_writes_an_interrupted_summary() {
    for (name, sig, link, after_bytes) in [
        ("early", libc::SIGINT, "inproc", 1u64),
        ("mid", libc::SIGTERM, "inproc", 2_000_000),
        ("mid-iceoryx2", libc::SIGINT, "iceoryx2", 1_000_000),
    ] {
        let d = tmp(name);
        let child = realtime_run(&d, link);
        wait_for("streamed rows", Duration::from_secs(30), || {
            streamed_bytes(&d) >= after_bytes
        });
        signal(&child, sig);
        let (code, stderr) = finish(child);
        assert_eq!(code, Some(130), "{name}: {stderr}");
        assert!(stderr.contains("interrupted"), "{name}: {stderr}");
        let sm = assert_complete(&d);
        assert_eq!(sm["status"], "interrupted", "{name}: {sm}");
        let ticks = sm["ticks"].as_u64().unwrap();
        assert!(
            ticks > 0 && ticks < sm["ticks_planned"].as_u64().unwrap(),
            "{name}: {sm}"
        );
        assert!(
            sm["error"].is_null(),
            "{name}: the controller stopped cleanly: {sm}"
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn signal_while_outputs_are_written_leaves_a_true_summary() {
    let d = tmp("writing");
    let child = spawn(&[
        "run",
        &ems(),
        "--out",
        s(&d),
        "--quiet",
        "--set",
        "sim.duration_s=3",
    ]);
    // The data files are renamed into place before the plots and the summary.
    wait_for("timeseries.csv in place", Duration::from_secs(120), || {
        d.join("timeseries.csv").exists()
    });
    signal(&child, libc::SIGINT);
    let (code, stderr) = finish(child);
    let sm = assert_complete(&d);
    // All ticks had run: the summary says so, whatever the exit code of the late signal.
    assert_eq!(sm["ticks"], sm["ticks_planned"], "{sm}");
    assert_eq!(sm["status"], "ok", "{sm}");
    assert!(code == Some(0) || code == Some(130), "{code:?}: {stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
#[ignore = "racy: two signals sent back to back may coalesce into one pending signal before the \
            handler runs, and a gap between them may arrive after the graceful exit; checked by hand"]
fn a_second_signal_aborts_at_once() {
    let d = tmp("twice");
    let child = realtime_run(&d, "inproc");
    wait_for("streamed rows", Duration::from_secs(30), || {
        streamed_bytes(&d) > 0
    });
    signal(&child, libc::SIGTERM);
    signal(&child, libc::SIGTERM);
    let (code, stderr) = finish(child);
    // 128 + SIGTERM from the second signal's immediate exit (a graceful stop exits 130).
    assert_eq!(code, Some(143), "{stderr}");
    let _ = std::fs::remove_dir_all(&d);
}

fn sweep_rows(d: &Path) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_path(d.join("sweep.csv")).expect("sweep.csv");
    r.records()
        .map(|x| x.expect("complete sweep row"))
        .collect()
}

#[test]
fn interrupted_sweep_keeps_finished_points_and_resumes() {
    let d = tmp("sweep");
    let args = [
        "sweep",
        &ems(),
        "--speeds",
        "150:600:50",
        "--jobs",
        "2",
        "--out",
        s(&d),
        "--set",
        "sim.duration_s=1.5",
        "--set",
        "wind.enabled=false",
    ];
    let child = spawn(&args);
    wait_for("a finished point", Duration::from_secs(300), || {
        std::fs::read_to_string(d.join("sweep.csv")).is_ok_and(|t| t.lines().count() >= 2)
    });
    signal(&child, libc::SIGINT);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    let sm = summary(&d);
    assert_eq!(sm["status"], "interrupted", "{sm}");
    let rows = sweep_rows(&d);
    assert_eq!(
        sm["points_done"].as_u64().unwrap(),
        rows.len() as u64,
        "{sm}"
    );
    assert!(!rows.is_empty() && rows.len() < 10, "{} rows", rows.len());
    assert!(
        rows.iter().all(|r| r.get(r.len() - 1) == Some("")),
        "no error rows"
    );
    let first: Vec<String> = rows
        .iter()
        .map(|r| r.iter().collect::<Vec<_>>().join(","))
        .collect();
    // --resume runs only the missing speeds and keeps the finished rows as they were.
    let out = host_sim().args(args).arg("--resume").output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sm = summary(&d);
    assert_eq!(sm["status"], "ok", "{sm}");
    assert_eq!(
        sm["points_resumed"].as_u64().unwrap(),
        first.len() as u64,
        "{sm}"
    );
    let rows = sweep_rows(&d);
    assert_eq!(rows.len(), 10);
    let all: Vec<String> = rows
        .iter()
        .map(|r| r.iter().collect::<Vec<_>>().join(","))
        .collect();
    for r in &first {
        assert!(all.contains(r), "resumed row changed: {r}");
    }
    let speeds: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(speeds.windows(2).all(|w| w[0] < w[1]), "{speeds:?}");
    let _ = std::fs::remove_dir_all(&d);
}

/// The files of a reproduction directory that are not complete (`.partial.*`).
fn partial_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(".partial."))
                .collect()
        })
        .unwrap_or_default()
}

fn reproduce_args(d: &Path) -> Vec<String> {
    let c = configs();
    // The full study list on a fine speed grid (~1 600 runs, tens of CPU-seconds): long enough
    // that a signal after a second or two lands while runs are in progress.
    [
        "reproduce",
        "--speeds",
        "150:600:2",
        "--jobs",
        "2",
        "--configs",
        s(&c),
        "--out",
        s(d),
    ]
    .map(String::from)
    .to_vec()
}

#[test]
fn interrupted_reproduce_writes_an_interrupted_summary_and_no_report() {
    // Two moments while the runs are in progress (0.3 s and 1.5 s after the output directory
    // appears).
    for (label, after) in [("early", 300u64), ("mid", 1500)] {
        let d = tmp(&format!("reproduce-{label}"));
        let args = reproduce_args(&d);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let child = spawn(&args);
        wait_for("the output directory", Duration::from_secs(120), || {
            d.is_dir()
        });
        std::thread::sleep(Duration::from_millis(after));
        signal(&child, libc::SIGINT);
        let (code, stderr) = finish(child);
        assert_eq!(code, Some(130), "{label}: {stderr}");
        assert!(stderr.contains("interrupted after"), "{label}: {stderr}");
        let sm = summary(&d);
        assert_eq!(sm["status"], "interrupted", "{label}: {sm}");
        assert_eq!(sm["report_written"], false, "{label}: {sm}");
        let done = sm["runs_done"].as_u64().unwrap();
        let planned = sm["runs_planned"].as_u64().unwrap();
        assert!(done < planned, "{label}: {sm}");
        assert!(
            !d.join("REPORT.md").exists() && !d.join("report.html").exists(),
            "{label}: a report of a part of the grid was written"
        );
        assert!(
            partial_files(&d).is_empty(),
            "{label}: {:?}",
            partial_files(&d)
        );
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn reproduce_refuses_a_non_empty_out_and_force_clears_only_its_files() {
    let d = tmp("reproduce-reuse");
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("notes.txt"), "mine").unwrap();
    std::fs::write(d.join("REPORT.md"), "stale").unwrap();
    let args = reproduce_args(&d);
    let out = host_sim().args(&args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a non-empty --out was used");
    assert!(stderr.contains("is not empty"), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(d.join("REPORT.md")).unwrap(),
        "stale"
    );
    // --force: the stale report goes, the user's file stays; SIGINT at once leaves an
    // interrupted summary and no stale report beside it.
    let mut forced = args.clone();
    forced.push("--force".into());
    let forced: Vec<&str> = forced.iter().map(String::as_str).collect();
    let child = spawn(&forced);
    wait_for("the stale report removed", Duration::from_secs(120), || {
        !d.join("REPORT.md").exists()
    });
    std::thread::sleep(Duration::from_millis(300));
    signal(&child, libc::SIGINT);
    let (code, stderr) = finish(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert_eq!(summary(&d)["status"], "interrupted");
    assert_eq!(
        std::fs::read_to_string(d.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(!d.join("REPORT.md").exists());
    let _ = std::fs::remove_dir_all(&d);
}
