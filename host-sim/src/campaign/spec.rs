//! A campaign spec: base scenarios, fixed overrides and axes, expanded into numbered cases.
//!
//! ```toml
//! name = "speeds-seeds"
//! scenarios = ["../ems-mg.toml", "../eds-mg.toml"]   # the vehicle axis, relative to this file
//! set = ["wind.mean_speed_mps=15"]                    # applied to every case
//!
//! [[axes]]
//! key = "speed_kmh"                                   # any `--set` path
//! range = { start = 150, stop = 600, step = 10 }      # inclusive
//!
//! [[axes]]
//! key = "seed"
//! values = [1, 2, 3]                                  # or an explicit list of TOML values
//! ```
//!
//! Case order is fixed: the scenario list is the outermost axis, then `axes` in the order given,
//! the last one innermost (mixed radix). Case `k` is therefore a pure function of the spec and
//! `k`: its overrides, and so its seed, never depend on how the campaign is sharded.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};
use thiserror::Error;
use toml::Value;

/// At most this many cases per campaign (the case id is a u64, this keeps plans sane).
pub const MAX_CASES: u64 = 100_000_000;

/// Errors reading or expanding a campaign spec.
#[derive(Debug, Error)]
pub enum SpecError {
    /// The spec file could not be read.
    #[error("cannot read campaign spec `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The spec is not valid TOML or has a wrong field.
    #[error("campaign spec `{path}`: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The TOML error, naming the field.
        message: String,
    },
    /// A field has a value the spec cannot use.
    #[error("campaign spec `{path}`: field `{field}`: {problem}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The spec field, e.g. `axes[1].range.step`.
        field: String,
        /// What is wrong.
        problem: SpecProblem,
    },
    /// A base scenario file could not be read.
    #[error("campaign spec `{spec}`: cannot read scenario `{path}`: {source}")]
    Scenario {
        /// The spec file.
        spec: PathBuf,
        /// The scenario file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// What is wrong with a field of a spec ([`SpecError::Invalid`]).
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SpecProblem {
    /// `scenarios` is empty.
    #[error("needs at least one scenario file")]
    NoScenario,
    /// A `set` entry is not `key=value`.
    #[error("`{0}`: expected key=value")]
    NotASet(String),
    /// An axis key is empty or holds `=`.
    #[error("`{0}` is not a scenario field path")]
    NotAFieldPath(String),
    /// An axis's `values` is empty.
    #[error("is empty")]
    NoValues,
    /// A value is a table, an array or a date.
    #[error("`{0}`: only numbers, strings and booleans")]
    NotAScalar(String),
    /// An axis has both or neither of `values` and `range`.
    #[error("give exactly one of `values` or `range`")]
    ValuesOrRange,
    /// A range's ends are not finite or in order.
    #[error("needs finite start <= stop")]
    RangeBounds,
    /// A range's step is not a positive number.
    #[error("{0} must be > 0")]
    RangeStep(f64),
    /// A range has more than [`MAX_CASES`] values.
    #[error("{0} values, at most {MAX_CASES}")]
    RangeTooLong(f64),
    /// Two axes have the same key.
    #[error("`{0}` appears twice")]
    RepeatedKey(String),
    /// The axes make more than [`MAX_CASES`] cases.
    #[error("more than {MAX_CASES} cases")]
    TooManyCases,
    /// An axis has no values (no cases).
    #[error("an axis has no values")]
    EmptyAxis,
}

/// An inclusive numeric range of an axis.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// First value.
    pub start: f64,
    /// Last value (included when reached within 1e-9 of a step).
    pub stop: f64,
    /// Step (> 0).
    pub step: f64,
}

/// One axis as written in the spec.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// The scenario field it sets, by its TOML path (as `--set` takes it).
    pub key: String,
    /// Explicit values (TOML values: numbers, strings, booleans).
    #[serde(default)]
    pub values: Option<Vec<Value>>,
    /// A numeric range.
    #[serde(default)]
    pub range: Option<RangeSpec>,
}

/// The spec file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    name: String,
    scenarios: Vec<String>,
    #[serde(default)]
    set: Vec<String>,
    #[serde(default)]
    axes: Vec<AxisSpec>,
}

/// One base scenario of the campaign: its label (file stem) and TOML text.
#[derive(Clone, Debug, PartialEq)]
pub struct BaseScenario {
    /// Label used in tables (the file stem, e.g. `ems-mg`).
    pub label: String,
    /// Path as resolved from the spec's directory.
    pub path: PathBuf,
    /// The file's text (part of the digest, so editing it changes the campaign).
    pub text: String,
}

/// One expanded axis: its key and the values rendered as `--set` right-hand sides.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// TOML path of the scenario field.
    pub key: String,
    /// Values as TOML literals (`150`, `"gap"`, `true`).
    pub values: Vec<String>,
}

/// A loaded, expanded campaign.
#[derive(Clone, Debug, PartialEq)]
pub struct Campaign {
    /// Its name.
    pub name: String,
    /// The base scenarios (the outermost axis).
    pub scenarios: Vec<BaseScenario>,
    /// Overrides applied to every case before the axes.
    pub fixed_sets: Vec<String>,
    /// The axes, outermost first.
    pub axes: Vec<Axis>,
    /// SHA-256 over the spec's canonical content and every base scenario's text (hex).
    pub digest: String,
}

/// One case: its id, base scenario and the overrides that make it.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Case id k (0-based, fixed order).
    pub id: u64,
    /// Index into [`Campaign::scenarios`].
    pub scenario: usize,
    /// The axis values of this case, one per axis (TOML literals).
    pub values: Vec<String>,
}

impl Campaign {
    /// Read and expand a spec file.
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        let text = std::fs::read_to_string(path).map_err(|source| SpecError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let dir = path.parent().unwrap_or_else(|| Path::new("."));
        Self::from_str(&text, path, dir)
    }

    /// Parse spec text; `dir` resolves relative scenario paths.
    pub fn from_str(text: &str, path: &Path, dir: &Path) -> Result<Self, SpecError> {
        let de = toml::Deserializer::parse(text).map_err(|e| SpecError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let file: SpecFile =
            serde_path_to_error::deserialize(de).map_err(|e| SpecError::Parse {
                path: path.to_path_buf(),
                message: format!("field `{}`: {}", e.path(), e.inner().message()),
            })?;
        let invalid = |field: String, problem: SpecProblem| SpecError::Invalid {
            path: path.to_path_buf(),
            field,
            problem,
        };
        if file.scenarios.is_empty() {
            return Err(invalid("scenarios".into(), SpecProblem::NoScenario));
        }
        let mut scenarios = Vec::with_capacity(file.scenarios.len());
        for s in &file.scenarios {
            let p = dir.join(s);
            let text = std::fs::read_to_string(&p).map_err(|source| SpecError::Scenario {
                spec: path.to_path_buf(),
                path: p.clone(),
                source,
            })?;
            let label = p
                .file_stem()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_else(|| s.clone());
            scenarios.push(BaseScenario {
                label,
                path: p,
                text,
            });
        }
        for (i, s) in file.set.iter().enumerate() {
            if !s.contains('=') {
                return Err(invalid(
                    format!("set[{i}]"),
                    SpecProblem::NotASet(s.clone()),
                ));
            }
        }
        let axes = file
            .axes
            .iter()
            .enumerate()
            .map(|(i, a)| expand_axis(a).map_err(|(f, m)| invalid(format!("axes[{i}].{f}"), m)))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, a) in axes.iter().enumerate() {
            if axes[..i].iter().any(|b| b.key == a.key) {
                return Err(invalid(
                    format!("axes[{i}].key"),
                    SpecProblem::RepeatedKey(a.key.clone()),
                ));
            }
        }
        let mut c = Campaign {
            name: file.name,
            scenarios,
            fixed_sets: file.set,
            axes,
            digest: String::new(),
        };
        let n = c
            .count_checked()
            .ok_or_else(|| invalid("axes".into(), SpecProblem::TooManyCases))?;
        if n == 0 {
            return Err(invalid("axes".into(), SpecProblem::EmptyAxis));
        }
        c.digest = c.compute_digest();
        Ok(c)
    }

    fn count_checked(&self) -> Option<u64> {
        let mut n = self.scenarios.len() as u64;
        for a in &self.axes {
            n = n.checked_mul(a.values.len() as u64)?;
        }
        (n <= MAX_CASES).then_some(n)
    }

    /// Number of cases.
    pub fn case_count(&self) -> u64 {
        self.count_checked().unwrap_or(0)
    }

    /// Case `k` (None past the end). Mixed radix, the last axis innermost.
    pub fn case(&self, k: u64) -> Option<Case> {
        if k >= self.case_count() {
            return None;
        }
        let mut rest = k;
        let mut values = vec![String::new(); self.axes.len()];
        for (i, a) in self.axes.iter().enumerate().rev() {
            let n = a.values.len() as u64;
            values[i] = a.values[(rest % n) as usize].clone();
            rest /= n;
        }
        Some(Case {
            id: k,
            scenario: rest as usize,
            values,
        })
    }

    /// The `--set` list of a case: the fixed overrides, then one per axis.
    pub fn case_sets(&self, case: &Case) -> Vec<String> {
        let mut sets = self.fixed_sets.clone();
        for (a, v) in self.axes.iter().zip(&case.values) {
            sets.push(format!("{}={}", a.key, v));
        }
        sets
    }

    /// The digest: every input that decides a case's result.
    fn compute_digest(&self) -> String {
        let mut h = Sha256::new();
        let mut field = |tag: &str, s: &str| {
            h.update(tag.as_bytes());
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        };
        field("name", &self.name);
        for s in &self.scenarios {
            field("scenario.label", &s.label);
            field("scenario.text", &s.text);
        }
        for s in &self.fixed_sets {
            field("set", s);
        }
        for a in &self.axes {
            field("axis", &a.key);
            for v in &a.values {
                field("value", v);
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Expand one axis into TOML literals; errors name the sub-field.
fn expand_axis(a: &AxisSpec) -> Result<Axis, (&'static str, SpecProblem)> {
    if a.key.trim().is_empty() || a.key.contains('=') {
        return Err(("key", SpecProblem::NotAFieldPath(a.key.clone())));
    }
    let values = match (&a.values, &a.range) {
        (Some(v), None) => {
            if v.is_empty() {
                return Err(("values", SpecProblem::NoValues));
            }
            v.iter().map(render_value).collect::<Result<Vec<_>, _>>()?
        }
        (None, Some(r)) => expand_range(r)?,
        _ => return Err(("values", SpecProblem::ValuesOrRange)),
    };
    Ok(Axis {
        key: a.key.trim().to_string(),
        values,
    })
}

fn render_value(v: &Value) -> Result<String, (&'static str, SpecProblem)> {
    match v {
        Value::Table(_) | Value::Array(_) | Value::Datetime(_) => {
            Err(("values", SpecProblem::NotAScalar(v.to_string())))
        }
        other => Ok(other.to_string()),
    }
}

fn expand_range(r: &RangeSpec) -> Result<Vec<String>, (&'static str, SpecProblem)> {
    if !(r.start.is_finite() && r.stop.is_finite()) || r.stop < r.start {
        return Err(("range", SpecProblem::RangeBounds));
    }
    if !(r.step.is_finite() && r.step > 0.0) {
        return Err(("range.step", SpecProblem::RangeStep(r.step)));
    }
    let n = ((r.stop - r.start) / r.step + 1e-9).floor() + 1.0;
    if n > MAX_CASES as f64 {
        return Err(("range", SpecProblem::RangeTooLong(n)));
    }
    let integral = [r.start, r.stop, r.step].iter().all(|x| x.fract() == 0.0);
    Ok((0..n as u64)
        .map(|i| {
            let x = r.start + i as f64 * r.step;
            if integral {
                format!("{}", x as i64)
            } else {
                format!("{x:?}")
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> Result<Campaign, SpecError> {
        let dir = std::env::temp_dir().join(format!("maglev-spec-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Tests run in parallel in one process and share `dir`: a plain rewrite could let
        // another test read (and hash) a truncated file, so each file is replaced atomically.
        for (file, text) in [("a.toml", "name = \"a\"\n"), ("b.toml", "name = \"b\"\n")] {
            let tmp = dir.join(format!("{file}.{:?}.tmp", std::thread::current().id()));
            std::fs::write(&tmp, text).unwrap();
            std::fs::rename(&tmp, dir.join(file)).unwrap();
        }
        Campaign::from_str(text, &dir.join("spec.toml"), &dir)
    }

    #[test]
    fn expansion_is_mixed_radix_last_axis_innermost() {
        let c = spec(
            r#"name = "t"
scenarios = ["a.toml", "b.toml"]
[[axes]]
key = "speed_kmh"
range = { start = 150, stop = 170, step = 10 }
[[axes]]
key = "seed"
values = [1, 2]"#,
        )
        .unwrap();
        assert_eq!(c.case_count(), 12);
        let k5 = c.case(5).unwrap();
        assert_eq!(
            (k5.scenario, k5.values.clone()),
            (0, vec!["170".into(), "2".into()])
        );
        let k6 = c.case(6).unwrap();
        assert_eq!(
            (k6.scenario, k6.values.clone()),
            (1, vec!["150".into(), "1".into()])
        );
        assert_eq!(c.case_sets(&k6), vec!["speed_kmh=150", "seed=1"]);
        assert!(c.case(12).is_none());
    }

    #[test]
    fn digest_changes_with_any_input() {
        let base =
            "name = \"t\"\nscenarios = [\"a.toml\"]\n[[axes]]\nkey = \"seed\"\nvalues = [1, 2]\n";
        let d0 = spec(base).unwrap().digest;
        assert_eq!(d0, spec(base).unwrap().digest);
        assert_ne!(d0, spec(&base.replace("[1, 2]", "[1, 3]")).unwrap().digest);
        assert_ne!(d0, spec(&base.replace("a.toml", "b.toml")).unwrap().digest);
    }

    #[test]
    fn errors_name_the_field() {
        let e = spec("name = \"t\"\nscenarios = [\"a.toml\"]\n[[axes]]\nkey = \"x\"\nrange = { start = 1, stop = 2, step = 0 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("axes[0].range.step"), "{e}");
        let e = spec("name = \"t\"\nscenarios = \"a.toml\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("scenarios"), "{e}");
        let e = spec("name = \"t\"\nscenarios = [\"missing.toml\"]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing.toml"), "{e}");
        let e =
            spec("name = \"t\"\nscenarios = [\"a.toml\"]\n[[axes]]\nkey = \"x\"\nvalues = []\n")
                .unwrap_err()
                .to_string();
        assert!(e.contains("axes[0].values"), "{e}");
        let e = spec("name = \"t\"\nscenarios = [\"a.toml\"]\nbogus = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
    }
}
