//! A config error: the TOML path of the field and a typed [`Problem`].

use std::fmt;

use crate::limits::Limits;

/// A TOML path, e.g. `controller.gap.bandwidth_hz` or `vehicle.magnet_positions_m[2]`; built
/// from the section declarations while walking the scenario.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Path(String);

impl Path {
    /// The scenario's root (the empty path).
    pub fn root() -> Self {
        Self::default()
    }

    /// A path given as text (a `--set` key, a serde path).
    pub fn from_text(s: impl Into<String>) -> Self {
        Self(s.into())
    }

    /// The field `name` inside this section.
    pub fn field(&self, name: &str) -> Self {
        if self.0.is_empty() {
            Self(name.to_string())
        } else {
            Self(format!("{}.{name}", self.0))
        }
    }

    /// Entry `i` of this list.
    pub fn index(&self, i: usize) -> Self {
        Self(format!("{}[{i}]", self.0))
    }

    /// The path as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// What serde found wrong while reading a value (the text is serde's message).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SerdeProblem {
    /// A value of the wrong type (a string where a number belongs, …).
    WrongType,
    /// An enum value that is not one of its variants.
    UnknownVariant,
    /// A key no section declares.
    UnknownKey,
    /// A value the type cannot hold (an integer overflow, a negative count, …).
    InvalidValue,
    /// A list of the wrong length (a fixed-size array).
    InvalidLength,
    /// A required key is missing.
    MissingKey,
    /// Anything else.
    Other,
}

impl SerdeProblem {
    /// Classify serde's message by its standard wording.
    pub fn classify(message: &str) -> Self {
        const KINDS: [(&str, SerdeProblem); 6] = [
            ("invalid type", SerdeProblem::WrongType),
            ("unknown variant", SerdeProblem::UnknownVariant),
            ("unknown field", SerdeProblem::UnknownKey),
            ("invalid value", SerdeProblem::InvalidValue),
            ("invalid length", SerdeProblem::InvalidLength),
            ("missing field", SerdeProblem::MissingKey),
        ];
        KINDS
            .iter()
            .find(|(prefix, _)| message.starts_with(prefix))
            .map_or(SerdeProblem::Other, |(_, kind)| *kind)
    }
}

/// What is wrong with a field.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// A number outside its declared limits (or not finite).
    OutOfRange {
        /// The value.
        value: f64,
        /// The declared limits.
        limits: Limits,
        /// The declared unit.
        unit: &'static str,
    },
    /// A string longer than allowed.
    TooLong {
        /// Its length [bytes].
        len: usize,
        /// The most allowed [bytes].
        max: usize,
    },
    /// A list with too few or too many entries.
    Count {
        /// Its number of entries.
        len: usize,
        /// Fewest allowed.
        min: usize,
        /// Most allowed.
        max: usize,
    },
    /// A number that breaks a rule relating it to other fields.
    Violates {
        /// The value.
        value: f64,
        /// The rule, in words.
        rule: &'static str,
    },
    /// A key that must be given for this entry's kind is absent.
    Required {
        /// What it must be, in words.
        rule: &'static str,
    },
    /// A key that this entry's kind does not take is given.
    NotAllowed {
        /// Why, in words.
        rule: &'static str,
    },
    /// The run would take no control tick, or more than a run may (`MAX_TICKS`).
    TickCount {
        /// The run's ticks (duration / control period, rounded up).
        ticks: f64,
        /// The most allowed.
        max: u64,
    },
    /// A generated input (turbulence field, irregularity grid) would exceed its memory bound.
    TooLarge {
        /// What would be too large, in words.
        what: &'static str,
        /// Its size.
        size: f64,
        /// The most allowed.
        max: usize,
    },
    /// The value cannot be read as the field's type (serde's message).
    Read {
        /// The kind of failure.
        kind: SerdeProblem,
        /// serde's message.
        message: String,
    },
    /// A `--set` key names no field.
    NoSuchKey,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::OutOfRange {
                value,
                limits,
                unit,
            } => {
                let unit = if *unit == "-" { "" } else { unit };
                let op = if limits.lo_open { "<" } else { "<=" };
                write!(
                    f,
                    "= {value} is out of range: allowed {} {op} value <= {} {unit}",
                    limits.lo, limits.hi
                )
            }
            Problem::TooLong { len, max } => {
                write!(f, "is {len} bytes long: allowed at most {max}")
            }
            Problem::Count { len, min, max } => {
                write!(f, "has {len} entries: allowed {min}..={max}")
            }
            Problem::Violates { value, rule } => {
                write!(f, "= {value} is invalid: allowed {rule}")
            }
            Problem::Required { rule } => write!(f, "is required: {rule}"),
            Problem::NotAllowed { rule } => write!(f, "is not allowed: {rule}"),
            Problem::TickCount { ticks, max } => write!(
                f,
                "gives a run of {ticks} control ticks: allowed 1 ..= {max} (sim.duration_s / \
                 sim.control_period_s)"
            ),
            Problem::TooLarge { what, size, max } => {
                write!(f, "gives {size} {what}: allowed at most {max}")
            }
            Problem::Read { message, .. } => write!(f, "cannot be read: {message}"),
            Problem::NoSuchKey => {
                f.write_str("is no scenario field (keys are TOML paths, e.g. `controller.lqr.chi`)")
            }
        }
    }
}

/// A config field that is wrong: where, and what is wrong with it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("scenario field `{path}` {problem}")]
pub struct ConfigError {
    /// TOML path of the field.
    pub path: Path,
    /// What is wrong.
    pub problem: Problem,
}

impl ConfigError {
    /// An error at `path`.
    pub fn new(path: Path, problem: Problem) -> Self {
        Self { path, problem }
    }
}
