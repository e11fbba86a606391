//! `host-sim campaign` through the real binary: shardings give byte-identical merged tables, a
//! shard killed mid-run resumes with only its missing cases, and the merge refuses a missing,
//! duplicated or foreign shard with an error naming it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_host-sim")
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("maglev-campaign-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A spec of `seeds` × 2 speeds on one span (cases of a few ms each).
fn write_spec(dir: &Path, seeds: u32, extra_set: &str) -> PathBuf {
    let ems = repo().join("hil-configs/ems-mg.toml");
    let text = format!(
        "name = \"test\"\nscenarios = [{ems:?}]\nset = [\"guideway.spans=1\", \"wind.mean_speed_mps=15\"{extra_set}]\n\
         [[axes]]\nkey = \"speed_kmh\"\nvalues = [450, 600]\n[[axes]]\nkey = \"seed\"\nrange = {{ start = 1, stop = {seeds}, step = 1 }}\n"
    );
    let p = dir.join("spec.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn host_sim(args: &[&str]) -> Output {
    Command::new(bin()).args(args).output().unwrap()
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "stdout: {out}\nstderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

fn run_shard(spec: &Path, shard: &str, out: &Path, jobs: &str) -> String {
    ok(&host_sim(&[
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--shard",
        shard,
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        jobs,
    ]))
}

fn merge(out: &Path) -> Output {
    host_sim(&["campaign", "merge", out.to_str().unwrap()])
}

#[test]
fn sharding_does_not_change_the_merged_table() {
    let d = tmp("shards");
    let spec = write_spec(&d, 6, "");
    let one = d.join("one");
    run_shard(&spec, "0/1", &one, "2");
    ok(&merge(&one));
    let three = d.join("three");
    for i in 0..3 {
        run_shard(&spec, &format!("{i}/3"), &three, "1");
    }
    ok(&merge(&three));
    let a = std::fs::read(one.join("campaign.csv")).unwrap();
    let b = std::fs::read(three.join("campaign.csv")).unwrap();
    assert_eq!(a, b, "1-shard and 3-shard tables differ");
    assert_eq!(String::from_utf8_lossy(&a).lines().count(), 1 + 12);
    assert_eq!(
        std::fs::read(one.join("percentiles.csv")).unwrap(),
        std::fs::read(three.join("percentiles.csv")).unwrap()
    );
    // Seeds differ between cases, so the realisations do: the a_v,max column is not constant.
    let text = String::from_utf8_lossy(&a);
    let col = text
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "a_v_max_mps2")
        .unwrap();
    let vals: std::collections::BTreeSet<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap())
        .collect();
    assert!(vals.len() > 6, "{vals:?}");
    // Two groups (one per speed) of 6 seeds each.
    let pct = std::fs::read_to_string(one.join("percentiles.csv")).unwrap();
    assert_eq!(pct.lines().count(), 3, "{pct}");
    assert!(pct.lines().nth(1).unwrap().contains(",6,"), "{pct}");
    assert!(
        std::fs::read_to_string(one.join("report.html"))
            .unwrap()
            .contains("data:image/png;base64,")
    );
}

#[test]
fn a_killed_shard_resumes_with_only_its_missing_cases() {
    let d = tmp("resume");
    let spec = write_spec(&d, 40, "");
    let reference = d.join("reference");
    run_shard(&spec, "0/1", &reference, "2");
    ok(&merge(&reference));

    let out = d.join("killed");
    let mut child = Command::new(bin())
        .args([
            "campaign",
            "run",
            spec.to_str().unwrap(),
            "--shard",
            "0/1",
            "--jobs",
            "1",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let results = out.join("shards/shard-0000-of-0001/results.csv");
    let t0 = Instant::now();
    loop {
        let rows = std::fs::read_to_string(&results)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if rows > 8 || t0.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no chance to tidy up, as under preemption
    child.wait().unwrap();
    let before = std::fs::read_to_string(&results).unwrap().lines().count() - 1;
    assert!(before > 0 && before < 80, "{before} rows before the kill");
    // The merge of a partial campaign is refused, naming what is missing.
    let m = merge(&out);
    assert!(!m.status.success());
    assert!(
        String::from_utf8_lossy(&m.stderr).contains("have no result"),
        "{m:?}"
    );

    let text = run_shard(&spec, "0/1", &out, "2");
    let finished: usize = text
        .split(" finished earlier")
        .next()
        .unwrap()
        .rsplit(", ")
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let ran: usize = text
        .split(" run now")
        .next()
        .unwrap()
        .rsplit(", ")
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(finished >= before, "{text}");
    assert_eq!(finished + ran, 80, "{text}");
    ok(&merge(&out));
    assert_eq!(
        std::fs::read(out.join("campaign.csv")).unwrap(),
        std::fs::read(reference.join("campaign.csv")).unwrap(),
        "resumed campaign differs from the uninterrupted one"
    );
}

#[test]
fn merge_refuses_missing_duplicated_and_foreign_shards() {
    let d = tmp("refuse");
    let spec = write_spec(&d, 3, "");
    // Missing: one of two shards.
    let missing = d.join("missing");
    run_shard(&spec, "1/2", &missing, "1");
    let e = String::from_utf8_lossy(&merge(&missing).stderr).into_owned();
    assert!(
        e.contains("3 of 6 cases have no result") && e.contains("[0, 2, 4]"),
        "{e}"
    );
    // Duplicated: a 1-shard run beside a 2-shard run in one directory.
    run_shard(&spec, "0/2", &missing, "1");
    ok(&merge(&missing));
    run_shard(&spec, "0/1", &missing, "1");
    let e = String::from_utf8_lossy(&merge(&missing).stderr).into_owned();
    assert!(
        e.contains("case 0 appears twice") && e.contains("shard-0000-of-0001"),
        "{e}"
    );
    // Foreign: a shard of another spec (another fixed override) in the same directory.
    let foreign = d.join("foreign");
    run_shard(&spec, "0/2", &foreign, "1");
    let other = d.join("other");
    std::fs::create_dir_all(&other).unwrap();
    let spec2 = write_spec(&other, 3, ", \"wind.mean_speed_mps=20\"");
    run_shard(&spec2, "1/2", &foreign, "1");
    let e = String::from_utf8_lossy(&merge(&foreign).stderr).into_owned();
    assert!(
        e.contains("does not belong to this campaign") && e.contains("spec digest"),
        "{e}"
    );
    // And a run into a directory of another spec is refused before it runs a case.
    let o = host_sim(&[
        "campaign",
        "run",
        spec2.to_str().unwrap(),
        "--shard",
        "0/2",
        "--out",
        foreign.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("belongs to another campaign spec"),
        "{o:?}"
    );
}

/// `campaign run SPEC --shard auto` with `env` set and the other array variables removed.
fn run_auto(spec: &Path, out: &Path, env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(bin());
    c.args([
        "campaign",
        "run",
        spec.to_str().unwrap(),
        "--shard",
        "auto",
        "--out",
    ])
    .arg(out);
    for k in [
        "SLURM_ARRAY_TASK_ID",
        "SLURM_ARRAY_TASK_MIN",
        "SLURM_ARRAY_TASK_COUNT",
        "JOB_COMPLETION_INDEX",
    ] {
        c.env_remove(k);
    }
    c.envs(env.iter().copied());
    c.output().unwrap()
}

#[test]
fn shard_auto_reads_slurm_and_kubernetes_variables() {
    let d = tmp("auto");
    let spec = write_spec(&d, 2, "");
    let out = d.join("out");
    let slurm = [
        ("SLURM_ARRAY_TASK_ID", "5"),
        ("SLURM_ARRAY_TASK_MIN", "4"),
        ("SLURM_ARRAY_TASK_COUNT", "2"),
    ];
    ok(&run_auto(&spec, &out, &slurm));
    assert!(
        out.join("shards/shard-0001-of-0002/manifest.json")
            .is_file()
    );
    ok(&run_auto(
        &spec,
        &out,
        &[("JOB_COMPLETION_INDEX", "0"), ("MAGLEV_SHARD_COUNT", "2")],
    ));
    ok(&merge(&out));
    let o = run_auto(&spec, &out, &[]);
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr)
            .contains("neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX")
    );
}
