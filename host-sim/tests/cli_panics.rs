//! Issue 12, "Panics": every CLI value gets a clear error or a quiet exit, never a panic.
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn configs() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../hil-configs")
}

#[test]
fn connect_timeout_beyond_its_limit_is_an_error_naming_the_flag() {
    for bad in ["1e300", "inf", "-1", "0"] {
        let out = Command::new(env!("CARGO_BIN_EXE_maglev-ctl"))
            .args(["--link", "iceoryx2", "--service", "none", "--scenario"])
            .arg(configs().join("ems-mg.toml"))
            .args(["--connect-timeout-s", bad])
            .output()
            .expect("spawn maglev-ctl");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{bad}: should fail: {stderr}");
        assert!(!stderr.contains("panicked"), "{bad}: panicked: {stderr}");
        assert!(
            stderr.contains("--connect-timeout-s") && stderr.contains("86400"),
            "{bad}: the error must name the flag and its limit: {stderr}"
        );
    }
}

/// `host-sim modal … | head -1`: the reader goes away; the writer must end quietly.
#[test]
fn a_closed_stdout_ends_host_sim_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let mut child = Command::new(env!("CARGO_BIN_EXE_host-sim"))
        .arg("modal")
        .arg(configs().join("ems-mg.toml"))
        .args(["--set", "guideway.modes=200"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn host-sim");
    // Close the read end before anything is written: every write is a broken pipe.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "panicked: {stderr}");
    assert!(
        out.status.success() || out.status.signal() == Some(libc_sigpipe()),
        "expected a quiet end (exit 0 or SIGPIPE), got {:?}: {stderr}",
        out.status
    );
}

fn libc_sigpipe() -> i32 {
    13
}
