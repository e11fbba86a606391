//! Loading a scenario: TOML text → `--set key=value` overrides → [`Scenario`] (every serde
//! failure named by its TOML path) → [`ValidScenario`].

use std::path::{Path as FsPath, PathBuf};

use toml::{Table, Value};

use crate::error::{ConfigError, Path, Problem, SerdeProblem};
use crate::scenario::{Scenario, ValidScenario};

/// Optional fields that do not appear in a serialised default scenario but may be set.
const OPTIONAL_KEYS: &[&str] = &[
    "magnets.inductance_override_hm",
    "sim.duration_s",
    "controller.gap.gains",
];

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file cannot be read.
    #[error("cannot read scenario file `{path}`: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not TOML.
    #[error("malformed TOML: {0}")]
    Malformed(Box<toml::de::Error>),
    /// A `--set` argument is not `key=value`.
    #[error("--set `{set}`: {problem}")]
    Set {
        /// The argument.
        set: String,
        /// What is wrong with it.
        problem: SetProblem,
    },
    /// A field is wrong (its path and the problem).
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// What is wrong with a `--set` argument (apart from the field it names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum SetProblem {
    /// No `=`.
    #[error("expected key=value")]
    NoEquals,
    /// Nothing before the `=`.
    #[error("empty key")]
    EmptyKey,
    /// A part of the key is a value, not a table.
    #[error("a part of the key is not a table in the scenario")]
    NotATable,
}

/// Read `path`, apply `sets` (each `a.b.c=value`), deserialise and validate.
pub fn load(path: &FsPath, sets: &[String]) -> Result<ValidScenario, LoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| LoadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    from_toml_str(&text, sets)
}

/// Parse a scenario from TOML text, apply `sets`, deserialise and validate.
pub fn from_toml_str(text: &str, sets: &[String]) -> Result<ValidScenario, LoadError> {
    let mut table: Table = toml::from_str(text).map_err(|e| LoadError::Malformed(Box::new(e)))?;
    for set in sets {
        apply_set(&mut table, set)?;
    }
    Ok(from_table(table)?.validate()?)
}

/// Deserialise a TOML table into a [`Scenario`] (not yet validated); a failure names the
/// TOML path of the value serde rejected.
pub fn from_table(table: Table) -> Result<Scenario, ConfigError> {
    serde_path_to_error::deserialize(Value::Table(table)).map_err(|e| {
        let message = e.inner().message().to_string();
        ConfigError::new(
            Path::from_text(e.path().to_string()),
            Problem::Read {
                kind: SerdeProblem::classify(&message),
                message,
            },
        )
    })
}

/// Whether `key` (a dotted TOML path) names a field of [`Scenario`].
pub fn is_known_key(key: &str) -> bool {
    if OPTIONAL_KEYS.contains(&key) {
        return true;
    }
    let Ok(default) = Value::try_from(Scenario::default()) else {
        return false;
    };
    let mut node = &default;
    for part in key.split('.') {
        match node.get(part) {
            Some(next) => node = next,
            None => return false,
        }
    }
    true
}

/// Apply one `key=value` override to a TOML table. The value is read as TOML (`300`, `true`,
/// `"paper"`, `[1, 2]`); a bare word that is not TOML is taken as a string (`paper`).
pub fn apply_set(table: &mut Table, set: &str) -> Result<(), LoadError> {
    let fail = |problem| LoadError::Set {
        set: set.to_string(),
        problem,
    };
    let (key, raw) = set.split_once('=').ok_or(fail(SetProblem::NoEquals))?;
    let key = key.trim();
    if key.is_empty() {
        return Err(fail(SetProblem::EmptyKey));
    }
    if !is_known_key(key) {
        return Err(ConfigError::new(Path::from_text(key), Problem::NoSuchKey).into());
    }
    let value = parse_value(raw.trim());
    let parts: Vec<&str> = key.split('.').collect();
    let (last, parents) = parts.split_last().ok_or(fail(SetProblem::EmptyKey))?;
    let mut node = table;
    for part in parents {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        node = entry.as_table_mut().ok_or(fail(SetProblem::NotATable))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

fn parse_value(raw: &str) -> Value {
    match toml::from_str::<Table>(&format!("v = {raw}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}
