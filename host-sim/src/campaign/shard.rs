//! Running one shard of a campaign: the cases k with k mod N = I, written as they finish.
//!
//! A shard directory `DIR/shards/shard-IIII-of-NNNN/` holds
//! * `manifest.json` — spec digest, program version, shard, the case ids it owns;
//! * `results.csv` — one row per finished case, appended and flushed as each case ends, in
//!   completion order (the merge sorts); a rerun reads it, drops a torn last line and runs only
//!   the cases that are missing (resume after preemption);
//! * `timing.csv` — wall and CPU time per case (kept apart: the only non-reproducible figures).

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::row::{header, row};
use super::spec::{Campaign, Case};
use crate::batch::{PointError, run_point};
use crate::output::error::WriteError;

type Result<T, E = ShardError> = std::result::Result<T, E>;

/// Why `--shard` was refused or a shard could not run (its files, with their paths).
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// `--shard I/N` malformed or out of range.
    #[error("--shard `{0}`: expected I/N with 0 <= I < N, or `auto`")]
    Syntax(String),
    /// `--shard auto`: an environment variable is not a number.
    #[error("--shard auto: {key}=`{value}` is not a non-negative integer")]
    NotInteger {
        /// The variable.
        key: &'static str,
        /// Its value.
        value: String,
    },
    /// `--shard auto`: a Slurm array without its size.
    #[error("--shard auto: SLURM_ARRAY_TASK_ID without SLURM_ARRAY_TASK_COUNT")]
    SlurmCountMissing,
    /// `--shard auto`: a Slurm task id below the array's first.
    #[error("--shard auto: SLURM_ARRAY_TASK_ID < SLURM_ARRAY_TASK_MIN")]
    SlurmBelowMin,
    /// `--shard auto`: a Kubernetes Indexed Job without the count.
    #[error("--shard auto: JOB_COMPLETION_INDEX needs MAGLEV_SHARD_COUNT (the job's completions)")]
    JobCountMissing,
    /// `--shard auto` outside a Slurm array or Indexed Job.
    #[error("--shard auto: neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set")]
    NoEnvironment,
    /// `--shard auto`: the index is not below the count.
    #[error("--shard auto: shard {index} of {count} is out of range")]
    OutOfRange {
        /// The shard index.
        index: u64,
        /// The shard count.
        count: u64,
    },
    /// A shard file could not be created, read or written.
    #[error(transparent)]
    File(#[from] WriteError),
    /// An I/O error on a shard file already opened.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The manifest could not be serialised.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// `manifest.json` does not parse.
    #[error("`{}` is not a shard manifest", path.display())]
    NotManifest {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// The directory holds a shard of another spec.
    #[error(
        "`{}` belongs to another campaign spec (digest {there} there, {now} now): use another --out",
        path.display()
    )]
    OtherSpec {
        /// The manifest.
        path: PathBuf,
        /// Its digest.
        there: String,
        /// This spec's digest.
        now: String,
    },
    /// The directory holds another program's or shard's results.
    #[error(
        "`{}` was written by {} as shard {}/{}; this is {} as shard {}/{}",
        path.display(),
        old.program,
        old.shard.index,
        old.shard.count,
        new.program,
        new.shard.index,
        new.shard.count
    )]
    OtherWriter {
        /// The manifest.
        path: PathBuf,
        /// What it says.
        old: Box<Manifest>,
        /// This run's.
        new: Box<Manifest>,
    },
    /// `results.csv`'s header is not this campaign's.
    #[error("`{}` has another column layout than this campaign", .0.display())]
    Layout(PathBuf),
    /// A complete row of `results.csv` without a case id.
    #[error("`{}`: unreadable row `{row}`", path.display())]
    UnreadableRow {
        /// The file.
        path: PathBuf,
        /// The row.
        row: String,
    },
    /// A case of another shard, or twice.
    #[error("`{}`: case {id} does not belong here or appears twice", path.display())]
    ForeignCase {
        /// The file.
        path: PathBuf,
        /// The case.
        id: u64,
    },
    /// A finished case could not be appended.
    #[error("cannot record case {id}")]
    Record {
        /// The case.
        id: u64,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// Manifest format version.
pub const MANIFEST_FORMAT: u32 = 1;

/// Which part of a campaign a process runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// I, 0-based.
    pub index: u64,
    /// N ≥ 1.
    pub count: u64,
}

impl Shard {
    /// `I/N`, or `auto`: Slurm array (`SLURM_ARRAY_TASK_ID`/`SLURM_ARRAY_TASK_COUNT`, with
    /// `SLURM_ARRAY_TASK_MIN` subtracted) or a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`
    /// with the count in `MAGLEV_SHARD_COUNT`).
    pub fn parse(s: &str) -> Result<Self> {
        if s == "auto" {
            return Self::from_env(|k| std::env::var(k).ok());
        }
        let bad = || ShardError::Syntax(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = i.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// `auto` from an environment lookup (a function so tests need not touch the process env).
    pub fn from_env(get: impl Fn(&str) -> Option<String>) -> Result<Self> {
        let num = |k: &'static str| -> Result<Option<u64>> {
            match get(k) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| ShardError::NotInteger {
                        key: k,
                        value: v.clone(),
                    }),
            }
        };
        let (index, count) = if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let count = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(ShardError::SlurmCountMissing)?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            (id.checked_sub(min).ok_or(ShardError::SlurmBelowMin)?, count)
        } else if let Some(id) = num("JOB_COMPLETION_INDEX")? {
            let count = num("MAGLEV_SHARD_COUNT")?.ok_or(ShardError::JobCountMissing)?;
            (id, count)
        } else {
            return Err(ShardError::NoEnvironment);
        };
        if count == 0 || index >= count {
            return Err(ShardError::OutOfRange { index, count });
        }
        Ok(Self { index, count })
    }

    /// Whether case `k` belongs to this shard.
    pub fn owns(&self, k: u64) -> bool {
        k % self.count == self.index
    }

    /// The shard's directory name.
    pub fn dir_name(&self) -> String {
        format!("shard-{:04}-of-{:04}", self.index, self.count)
    }
}

/// What a shard directory says about itself.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// The campaign's name.
    pub campaign: String,
    /// The spec digest (spec + base scenario texts).
    pub digest: String,
    /// The program that ran it (`host-sim <version>`).
    pub program: String,
    /// The shard.
    pub shard: Shard,
    /// Cases in the whole campaign.
    pub case_count: u64,
    /// The case ids this shard owns (k mod N = I), ascending.
    pub cases: Vec<u64>,
}

/// This program's identity as recorded in manifests.
pub fn program_id() -> String {
    format!("host-sim {}", env!("CARGO_PKG_VERSION"))
}

/// What a shard run did.
#[derive(Clone, Debug, PartialEq)]
pub struct ShardReport {
    /// The shard directory.
    pub dir: PathBuf,
    /// Cases the shard owns.
    pub owned: usize,
    /// Cases found finished from an earlier run.
    pub resumed: usize,
    /// Cases run now.
    pub ran: usize,
    /// Wall time of this run [s].
    pub wall_s: f64,
    /// CPU time of the whole process during this run, every thread [s].
    pub process_cpu_s: f64,
    /// Sum of the cases' own CPU times (scenario parse + simulation) [s]; the rest of
    /// `process_cpu_s` is the campaign machinery (threads, channel, writing rows, progress).
    pub case_cpu_s: f64,
}

impl ShardReport {
    /// Cases run per CPU-second (= per second per fully used core).
    pub fn cases_per_cpu_s(&self) -> f64 {
        self.ran as f64 / self.process_cpu_s.max(1e-9)
    }

    /// The machinery's share of the process's CPU time, 0–1.
    pub fn overhead(&self) -> f64 {
        if self.process_cpu_s > 0.0 {
            (1.0 - self.case_cpu_s / self.process_cpu_s).max(0.0)
        } else {
            0.0
        }
    }
}

/// Run (or resume) shard `shard` of `campaign` into `out/shards/…` on `jobs` threads.
pub fn run_shard(
    campaign: &Campaign,
    shard: Shard,
    out: &Path,
    jobs: usize,
) -> Result<ShardReport> {
    let start = Instant::now();
    let cpu_start = super::cpu::process_cpu_s();
    let dir = out.join("shards").join(shard.dir_name());
    std::fs::create_dir_all(&dir).map_err(|e| WriteError::io("cannot create", &dir, e))?;
    let owned: Vec<u64> = (0..campaign.case_count())
        .filter(|k| shard.owns(*k))
        .collect();
    let manifest = Manifest {
        format: MANIFEST_FORMAT,
        campaign: campaign.name.clone(),
        digest: campaign.digest.clone(),
        program: program_id(),
        shard,
        case_count: campaign.case_count(),
        cases: owned.clone(),
    };
    check_or_write_manifest(&dir.join("manifest.json"), &manifest)?;
    let results_path = dir.join("results.csv");
    let hdr = header(campaign);
    let done = recover_results(&results_path, &hdr, &shard)?;
    let todo: Vec<Case> = owned
        .iter()
        .filter(|k| !done.contains(k))
        .filter_map(|k| campaign.case(*k))
        .collect();
    let mut results = OpenOptions::new()
        .append(true)
        .open(&results_path)
        .map_err(|e| WriteError::io("cannot append to", &results_path, e))?;
    let mut timing = open_timing(&dir.join("timing.csv"))?;
    let label = format!("{} {}", campaign.name, shard.dir_name());
    let case_cpu_s = run_cases(campaign, &todo, jobs, &label, |line, id, time| {
        results.write_all(line.as_bytes())?;
        results.flush()?;
        writeln!(timing, "{id},{:.6},{:.6}", time.wall_s, time.cpu_s)?;
        Ok(())
    })?;
    timing.flush()?;
    Ok(ShardReport {
        dir,
        owned: owned.len(),
        resumed: done.len(),
        ran: todo.len(),
        wall_s: start.elapsed().as_secs_f64(),
        process_cpu_s: super::cpu::process_cpu_s() - cpu_start,
        case_cpu_s,
    })
}

/// A fresh manifest is written; an existing one must be this shard of this spec.
fn check_or_write_manifest(path: &Path, m: &Manifest) -> Result<()> {
    if path.exists() {
        let text =
            std::fs::read_to_string(path).map_err(|e| WriteError::io("cannot read", path, e))?;
        let old: Manifest =
            serde_json::from_str(&text).map_err(|source| ShardError::NotManifest {
                path: path.to_path_buf(),
                source,
            })?;
        if old.digest != m.digest {
            return Err(ShardError::OtherSpec {
                path: path.to_path_buf(),
                there: old.digest,
                now: m.digest.clone(),
            });
        }
        if old.program != m.program || old.shard != m.shard || old.format != m.format {
            return Err(ShardError::OtherWriter {
                path: path.to_path_buf(),
                old: Box::new(old),
                new: Box::new(m.clone()),
            });
        }
        return Ok(());
    }
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, serde_json::to_vec_pretty(m)?)
        .map_err(|e| WriteError::io("cannot write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| WriteError::io("cannot write", path, e))?;
    Ok(())
}

/// Read the finished case ids of an earlier run and cut a torn last line; creates the file
/// with its header when absent.
fn recover_results(path: &Path, hdr: &[String], shard: &Shard) -> Result<BTreeSet<u64>> {
    let header_line = format!("{}\n", hdr.join(","));
    if !path.exists() {
        std::fs::write(path, &header_line).map_err(|e| WriteError::io("cannot write", path, e))?;
        return Ok(BTreeSet::new());
    }
    let f = File::open(path).map_err(|e| WriteError::io("cannot read", path, e))?;
    let mut reader = BufReader::new(f);
    let mut done = BTreeSet::new();
    let mut good_len = 0u64;
    let mut line = String::new();
    let mut first = true;
    loop {
        line.clear();
        let n = reader.read_line(&mut line)?;
        if n == 0 || !line.ends_with('\n') {
            break; // end, or a torn last line: dropped
        }
        if first {
            if line != header_line {
                return Err(ShardError::Layout(path.to_path_buf()));
            }
            first = false;
        } else {
            let id = parse_case_id(&line, hdr.len()).ok_or_else(|| ShardError::UnreadableRow {
                path: path.to_path_buf(),
                row: line.trim_end().to_string(),
            })?;
            if !shard.owns(id) || !done.insert(id) {
                return Err(ShardError::ForeignCase {
                    path: path.to_path_buf(),
                    id,
                });
            }
        }
        good_len += n as u64;
    }
    if first {
        std::fs::write(path, &header_line)?;
        return Ok(done);
    }
    let f = OpenOptions::new().write(true).open(path)?;
    f.set_len(good_len)?;
    Ok(done)
}

/// The case id of a complete CSV row with `columns` fields.
pub fn parse_case_id(line: &str, columns: usize) -> Option<u64> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(line.as_bytes());
    let rec = r.records().next()?.ok()?;
    if rec.len() != columns {
        return None;
    }
    rec.get(0)?.parse().ok()
}

fn open_timing(path: &Path) -> Result<File> {
    let fresh = !path.exists();
    let mut f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(|e| WriteError::io("cannot write", path, e))?;
    if fresh {
        writeln!(f, "case,wall_s,cpu_s")?;
    } else {
        f.seek(SeekFrom::End(0))?;
    }
    Ok(f)
}

/// Run `cases` on `jobs` threads; `sink(csv_line, id, time)` is called on this thread as
/// each case finishes. Returns the cases' summed CPU time.
fn run_cases(
    campaign: &Campaign,
    cases: &[Case],
    jobs: usize,
    label: &str,
    mut sink: impl FnMut(&str, u64, CaseTime) -> std::io::Result<()>,
) -> Result<f64> {
    let n = cases.len();
    let jobs = jobs.clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::sync_channel::<(u64, String, CaseTime)>(jobs * 4);
    let progress = crate::progress::Progress::new(label, "cases", n);
    let mut case_cpu_s = 0.0;
    std::thread::scope(|scope| -> Result<()> {
        for _ in 0..jobs {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = cases.get(i) else { break };
                    let (line, time) = run_case(campaign, case);
                    if tx.send((case.id, line, time)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(tx);
        for (id, line, time) in rx {
            case_cpu_s += time.cpu_s;
            if let Err(e) = sink(&line, id, time) {
                next.store(usize::MAX / 2, Ordering::Relaxed); // stop the workers
                return Err(ShardError::Record { id, source: e });
            }
            progress.inc();
        }
        Ok(())
    })?;
    progress.finish();
    Ok(case_cpu_s)
}

/// What one case cost.
#[derive(Clone, Copy, Debug)]
pub struct CaseTime {
    /// Wall time [s] (includes time the thread was not scheduled).
    pub wall_s: f64,
    /// CPU time of the thread that ran it [s].
    pub cpu_s: f64,
}

/// One case → (CSV line with newline, what it cost).
pub fn run_case(campaign: &Campaign, case: &Case) -> (String, CaseTime) {
    let start = Instant::now();
    let cpu_start = super::cpu::thread_cpu_s();
    let base = &campaign.scenarios[case.scenario.min(campaign.scenarios.len() - 1)];
    let result = crate::scenario::from_toml_str(&base.text, &campaign.case_sets(case))
        .map_err(PointError::Scenario)
        .and_then(|s| run_point(&s, &[]));
    let time = CaseTime {
        wall_s: start.elapsed().as_secs_f64(),
        cpu_s: super::cpu::thread_cpu_s() - cpu_start,
    };
    (row(campaign, case, &result), time)
}
