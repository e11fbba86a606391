//! Helpers shared by the closed-loop tests in `tests/tests/`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, OnceLock};

/// The workspace root (the directory holding `hil-configs/`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(".."))
}

/// A scenario file of `hil-configs/`, e.g. `hil_config("ems-mg.toml")`.
pub fn hil_config(name: &str) -> PathBuf {
    workspace_root().join("hil-configs").join(name)
}

/// The directory of the test binary's profile (`target/<profile>/`), where cargo puts the
/// workspace's binaries.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap_or_default();
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(Path::parent)
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// Newest modification time of the Rust sources the binaries are built from.
fn newest_source() -> Option<std::time::SystemTime> {
    fn walk(dir: &Path, newest: &mut Option<std::time::SystemTime>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, newest);
            } else if p.extension().is_some_and(|x| x == "rs" || x == "toml")
                && let Ok(m) = e.metadata().and_then(|m| m.modified())
                && newest.is_none_or(|n| m > n)
            {
                *newest = Some(m);
            }
        }
    }
    let root = workspace_root();
    let mut newest = None;
    for d in [
        "shared",
        "firmware/src",
        "host-sim/src",
        "host-sim/plant",
        "host-sim/wind",
    ] {
        walk(&root.join(d), &mut newest);
    }
    newest
}

/// Why the test harness cannot give a test what it asked for.
#[derive(Clone, Debug, thiserror::Error)]
pub enum HarnessError {
    /// cargo could not be started.
    #[error("cannot run cargo to build the binaries: {0}")]
    Cargo(Arc<std::io::Error>),
    /// cargo failed to build the binaries.
    #[error("building host-sim/maglev-ctl failed: {0}")]
    Build(std::process::ExitStatus),
    /// The binaries are not where they were built.
    #[error("host-sim / maglev-ctl not found in {} after building", .0.display())]
    Missing(PathBuf),
    /// summary.json does not parse.
    #[error("summary.json is not JSON: {0}")]
    NotJson(Arc<serde_json::Error>),
    /// summary.json is not a JSON object.
    #[error("summary.json is not an object")]
    NotAnObject,
}

/// Paths of the `host-sim` and `maglev-ctl` binaries, building them (test profile) first when
/// they are missing or older than the sources (`cargo test --workspace` builds them itself;
/// `cargo test -p maglev-tests` does not). An error when they cannot be built.
pub fn host_sim_bins() -> Result<(PathBuf, PathBuf), HarnessError> {
    static BINS: OnceLock<Result<(PathBuf, PathBuf), HarnessError>> = OnceLock::new();
    BINS.get_or_init(|| {
        let dir = profile_dir();
        let host_sim = dir.join("host-sim");
        let ctl = dir.join("maglev-ctl");
        let built = |p: &Path| p.metadata().and_then(|m| m.modified()).ok();
        let stale = match (built(&host_sim), built(&ctl), newest_source()) {
            (Some(a), Some(b), Some(src)) => a.min(b) < src,
            (Some(_), Some(_), None) => false,
            _ => true,
        };
        if stale {
            let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
            let status = Command::new(cargo)
                .args([
                    "build",
                    "--profile",
                    "test",
                    "-p",
                    "maglev-host-sim",
                    "--bins",
                ])
                .current_dir(workspace_root())
                .status()
                .map_err(|e| HarnessError::Cargo(Arc::new(e)))?;
            if !status.success() {
                return Err(HarnessError::Build(status));
            }
        }
        if host_sim.is_file() && ctl.is_file() {
            Ok((host_sim, ctl))
        } else {
            Err(HarnessError::Missing(dir))
        }
    })
    .clone()
}

/// A fresh, empty temporary directory for one test.
pub fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir =
        std::env::temp_dir().join(format!("maglev-tests-{tag}-{}-{nanos}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// A summary.json as a JSON object without the keys that legitimately differ between links and
/// runs (wall time and what derives from it, the link's name, the service name).
pub fn comparable_summary(json: &str) -> Result<serde_json::Value, HarnessError> {
    let mut v: serde_json::Value =
        serde_json::from_str(json).map_err(|e| HarnessError::NotJson(Arc::new(e)))?;
    let obj = v.as_object_mut().ok_or(HarnessError::NotAnObject)?;
    for key in [
        "wall_s",
        "realtime_factor",
        "files_after_s",
        "link",
        "service",
    ] {
        obj.remove(key);
    }
    Ok(v)
}
