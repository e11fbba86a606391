//! Merging a campaign's shards: every case present exactly once, every manifest of one spec and
//! one program; then the campaign table, the percentiles per group and the report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use thiserror::Error;

use super::shard::{Manifest, parse_case_id};

/// Why a merge was refused.
#[derive(Debug, Error)]
pub enum MergeError {
    /// Reading a file failed.
    #[error("cannot read `{path}`: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// No shard directory under DIR/shards.
    #[error("no shard under `{0}` (expected shards/shard-IIII-of-NNNN/manifest.json)")]
    NoShards(PathBuf),
    /// A manifest that does not parse.
    #[error("`{path}` is not a shard manifest: {error}")]
    BadManifest {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        error: serde_json::Error,
    },
    /// A shard made from another spec or program.
    #[error(
        "shard `{shard}` does not belong to this campaign: {what} is `{theirs}` there but `{ours}` in `{first}`"
    )]
    Foreign {
        /// The odd shard.
        shard: PathBuf,
        /// The first shard read.
        first: PathBuf,
        /// Which item differs (digest, program, case count).
        what: &'static str,
        /// Its value in the odd shard.
        theirs: String,
        /// Its value in the first shard.
        ours: String,
    },
    /// A results file with another header or an unreadable row.
    #[error("`{path}`: {problem}")]
    BadResults {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: ResultsProblem,
    },
    /// A case found in two shards (or twice in one).
    #[error("case {case} appears twice: in `{a}` and in `{b}`")]
    Duplicate {
        /// The case id.
        case: u64,
        /// First place.
        a: PathBuf,
        /// Second place.
        b: PathBuf,
    },
    /// Cases without a result.
    #[error(
        "{count} of {total} cases have no result (first missing: {first:?}); rerun their shards"
    )]
    Missing {
        /// How many.
        count: u64,
        /// Cases in the campaign.
        total: u64,
        /// The first few missing ids.
        first: Vec<u64>,
    },
}

/// What is wrong with a shard's `results.csv` ([`MergeError::BadResults`]).
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum ResultsProblem {
    /// Its header is not the other shards'.
    #[error("its columns differ from the other shards'")]
    OtherColumns,
    /// A row without a case id.
    #[error("unreadable row `{0}`")]
    Unreadable(String),
    /// A case another shard owns (or past the campaign's end).
    #[error("case {0} does not belong to this shard")]
    NotThisShard(u64),
}

/// The merged table: header and one row per case in case order, as the shards wrote them.
#[derive(Clone, Debug, PartialEq)]
pub struct Merged {
    /// The manifest of the first shard (they all agree).
    pub manifest: Manifest,
    /// Shard directories merged.
    pub shards: Vec<PathBuf>,
    /// Column names.
    pub header: Vec<String>,
    /// Rows in case order (fields as written).
    pub rows: Vec<Vec<String>>,
    /// The rows' raw CSV lines, in case order (the campaign table is their concatenation).
    pub lines: Vec<String>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> MergeError + '_ {
    move |source| MergeError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Read and check every shard under `dir/shards`.
pub fn collect(dir: &Path) -> Result<Merged, MergeError> {
    let shards_dir = dir.join("shards");
    let mut shard_dirs: Vec<PathBuf> = match std::fs::read_dir(&shards_dir) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("manifest.json").is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    shard_dirs.sort();
    if shard_dirs.is_empty() {
        return Err(MergeError::NoShards(shards_dir));
    }
    let manifests = shard_dirs
        .iter()
        .map(|d| read_manifest(&d.join("manifest.json")))
        .collect::<Result<Vec<_>, _>>()?;
    let first = &manifests[0];
    for (m, d) in manifests.iter().zip(&shard_dirs).skip(1) {
        agree(first, m, &shard_dirs[0], d)?;
    }
    let mut header: Option<(Vec<String>, String)> = None;
    let mut by_case: BTreeMap<u64, (usize, Vec<String>, String)> = BTreeMap::new();
    for (si, d) in shard_dirs.iter().enumerate() {
        let path = d.join("results.csv");
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let mut lines = text.split_inclusive('\n');
        let head = lines.next().unwrap_or("").to_string();
        match &header {
            None => header = Some((split(&head), head.clone())),
            Some((_, h)) if *h != head => {
                return Err(MergeError::BadResults {
                    path,
                    problem: ResultsProblem::OtherColumns,
                });
            }
            Some(_) => {}
        }
        let cols = header.as_ref().map(|h| h.0.len()).unwrap_or(0);
        for line in lines.filter(|l| l.ends_with('\n')) {
            let id = parse_case_id(line, cols).ok_or_else(|| MergeError::BadResults {
                path: path.clone(),
                problem: ResultsProblem::Unreadable(line.trim_end().to_string()),
            })?;
            if !manifests[si].shard.owns(id) || id >= first.case_count {
                return Err(MergeError::BadResults {
                    path: path.clone(),
                    problem: ResultsProblem::NotThisShard(id),
                });
            }
            if let Some((other, _, _)) = by_case.get(&id) {
                return Err(MergeError::Duplicate {
                    case: id,
                    a: shard_dirs[*other].clone(),
                    b: d.clone(),
                });
            }
            by_case.insert(id, (si, split(line), line.to_string()));
        }
    }
    let total = first.case_count;
    if (by_case.len() as u64) < total {
        let first_missing: Vec<u64> = (0..total)
            .filter(|k| !by_case.contains_key(k))
            .take(10)
            .collect();
        return Err(MergeError::Missing {
            count: total - by_case.len() as u64,
            total,
            first: first_missing,
        });
    }
    let (header, _) = header.unwrap_or_default();
    let (rows, lines) = by_case.into_values().map(|(_, r, l)| (r, l)).unzip();
    Ok(Merged {
        manifest: first.clone(),
        shards: shard_dirs,
        header,
        rows,
        lines,
    })
}

fn read_manifest(path: &Path) -> Result<Manifest, MergeError> {
    let text = std::fs::read_to_string(path).map_err(io(path))?;
    serde_json::from_str(&text).map_err(|error| MergeError::BadManifest {
        path: path.to_path_buf(),
        error,
    })
}

fn agree(a: &Manifest, b: &Manifest, da: &Path, db: &Path) -> Result<(), MergeError> {
    let foreign = |what, theirs: String, ours: String| MergeError::Foreign {
        shard: db.to_path_buf(),
        first: da.to_path_buf(),
        what,
        theirs,
        ours,
    };
    if a.digest != b.digest {
        return Err(foreign(
            "the spec digest",
            b.digest.clone(),
            a.digest.clone(),
        ));
    }
    if a.program != b.program {
        return Err(foreign("the program", b.program.clone(), a.program.clone()));
    }
    if a.case_count != b.case_count {
        return Err(foreign(
            "the case count",
            b.case_count.to_string(),
            a.case_count.to_string(),
        ));
    }
    Ok(())
}

fn split(line: &str) -> Vec<String> {
    let mut r = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(line.as_bytes());
    r.records()
        .next()
        .and_then(|r| r.ok())
        .map(|rec| rec.iter().map(str::to_string).collect())
        .unwrap_or_default()
}

impl Merged {
    /// The campaign table's bytes: the header line and every row, in case order.
    pub fn table_bytes(&self) -> Vec<u8> {
        let mut out = format!("{}\n", self.header.join(",")).into_bytes();
        for l in &self.lines {
            out.extend_from_slice(l.as_bytes());
        }
        out
    }

    /// Column index by name.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}
