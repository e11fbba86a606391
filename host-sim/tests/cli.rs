//! Bad input on the command line: one clear message, a non-zero exit, no panic, and no output
//! that could be mistaken for a result.
use std::path::PathBuf;
use std::process::Command;

fn host_sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-sim"))
}

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run, expect failure; return stderr.
fn fails<S: AsRef<std::ffi::OsStr> + std::fmt::Debug>(args: &[S]) -> String {
    let out = host_sim().args(args).output().expect("spawn host-sim");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(
        !out.status.success(),
        "{args:?} should fail; stderr: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    stderr
}

#[test]
fn bad_set_key_range_and_file_are_clear_errors() {
    let ems = configs().join("ems-mg.toml");
    let ems = ems.to_str().unwrap();
    for sub in ["run", "sweep"] {
        let out = tmp(sub);
        let o = out.to_str().unwrap();
        let mut base: Vec<&str> = vec![sub, ems, "--out", o];
        if sub == "run" {
            base.extend(["--link", "inproc"]);
        }
        let with = |extra: &[&'static str]| -> Vec<String> {
            base.iter()
                .chain(extra.iter())
                .map(|s| s.to_string())
                .collect()
        };
        let e = fails(&with(&["--set", "controller.lqr.chii=100"]));
        assert!(e.contains("controller.lqr.chii"), "{e}");
        let e = fails(&with(&["--set", "guideway.spans=0"]));
        assert!(e.contains("guideway.spans"), "{e}");
        let e = fails(&with(&["--set", "speed_kmh"]));
        assert!(e.contains("key=value"), "{e}");
        assert!(
            !out.join("summary.json").exists() && !out.join("sweep.csv").exists(),
            "partial output left in {o}"
        );
    }
    let e = fails(&[
        "run",
        "no-such-scenario.toml",
        "--link",
        "inproc",
        "--out",
        tmp("missing").to_str().unwrap(),
    ]);
    assert!(e.contains("no-such-scenario.toml"), "{e}");
    let e = fails(&[
        "sweep",
        ems,
        "--speeds",
        "600:150:10",
        "--out",
        tmp("range").to_str().unwrap(),
    ]);
    assert!(e.contains("--speeds"), "{e}");
    let e = fails(&["check", ems, "--set", "wind.lift.alpha_deg=[1.0, 0.0, 2.0]"]);
    assert!(e.contains("wind.lift.alpha_deg[1]"), "{e}");
}

/// `check` names the TOML path of every bad value (issue 12 item 5), and rejects what `run`
/// would reject (the tick count) with the field and the limit.
#[test]
fn check_names_the_field_of_every_bad_value() {
    let ems = configs().join("ems-mg.toml");
    let ems = ems.to_str().unwrap();
    for (set, path) in [
        ("seed=abc", "`seed`"),
        ("controller.loop=bogus", "`controller.loop`"),
        ("speed_kmh=", "`speed_kmh`"),
        ("guideway.spans=5000000000", "`guideway.spans`"),
        ("speed_kmh=0.001", "`speed_kmh`"),
        ("controller.law=bogus", "`controller.law`"),
    ] {
        let e = fails(&["check", ems, "--set", set]);
        assert!(e.contains(path), "--set {set}: {e}");
        assert!(!e.contains("NaN"), "--set {set}: {e}");
    }
    let e = fails(&["check", ems, "--set", "speed_kmh=0.001"]);
    assert!(e.contains("100000000"), "the limit: {e}");
    let dir = tmp("long-name");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("long.toml");
    std::fs::write(&file, format!("name = \"{}\"\n", "n".repeat(65))).unwrap();
    let e = fails(&["check", file.to_str().unwrap()]);
    assert!(e.contains("`name`") && e.contains("64"), "{e}");
    std::fs::write(&file, "[magnets]\nnominal_gap_m = \"small\"\n").unwrap();
    let e = fails(&["check", file.to_str().unwrap()]);
    assert!(e.contains("`magnets.nominal_gap_m`"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn modal_prints_closed_form_frequencies() {
    let out = host_sim()
        .args(["modal", configs().join("ems-mg.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    // f1 = (π/2L²)√(EI/m) = 6.48 Hz for Table 1 (NOTES #13)
    assert!(text.contains("6.48"), "{text}");
}
