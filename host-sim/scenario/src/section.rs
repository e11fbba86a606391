//! One declaration per config field: the [`section!`](crate::section) macro, the [`Rule`] a
//! field is checked against, and the [`Check`] trait every field type implements.
//!
//! A section is written once:
//!
//! ```ignore
//! section! {
//!     /// The K identical levitation magnets (Eqs. 2–4, Table 2).
//!     pub struct MagnetConfig names MagnetNames {
//!         /// Nominal gap h0 [m].
//!         nominal_gap_m: f64 = 0.02, unit "m", open(0.0, 1.0);
//!         ...
//!     }
//! }
//! ```
//!
//! and that one line gives the struct field, its serde name (the field's name, or
//! `field as "toml_name"`), its default, its unit and its rule. From it the macro generates the
//! struct (serde, `deny_unknown_fields`), `Default`, `X::NAMES` (each field's TOML name, for
//! rules that relate several fields — a typo there is a compile error), `X::FIELDS` (the table of
//! names, units and rules) and the [`Check`] impl that walks the fields; the path in an error is
//! built from the same declaration, never from a second literal. Rules that relate fields are
//! written in the section's [`Rules`] impl.

use crate::error::{ConfigError, Path, Problem};
pub use crate::limits::Limits;

/// What one field must satisfy on its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    /// Anything its type can hold (enums, flags, seeds, nested sections: their own fields
    /// carry their rules).
    Any,
    /// A number (each element of a fixed-size array, the value of an `Option` when set) within
    /// the limits.
    Range(Limits),
    /// A string of at most this many bytes.
    MaxLen(usize),
    /// A list with `min..=max` entries.
    Count {
        /// Fewest entries.
        min: usize,
        /// Most entries.
        max: usize,
    },
}

/// `lo ≤ v ≤ hi`.
pub const fn closed(lo: f64, hi: f64) -> Rule {
    Rule::Range(Limits {
        lo,
        hi,
        lo_open: false,
    })
}

/// `lo < v ≤ hi`.
pub const fn open(lo: f64, hi: f64) -> Rule {
    Rule::Range(Limits {
        lo,
        hi,
        lo_open: true,
    })
}

/// No rule of its own.
pub const fn any() -> Rule {
    Rule::Any
}

/// At most `n` bytes.
pub const fn max_len(n: usize) -> Rule {
    Rule::MaxLen(n)
}

/// `min..=max` entries.
pub const fn count(min: usize, max: usize) -> Rule {
    Rule::Count { min, max }
}

/// One field as declared: its TOML name, unit and rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Field {
    /// The TOML (serde) name.
    pub name: &'static str,
    /// The unit (`"-"` for none).
    pub unit: &'static str,
    /// What it must satisfy on its own.
    pub rule: Rule,
}

/// A field value that can be checked against its declaration.
pub trait Check {
    /// Check `self`, found at `at`, against `field`'s rule.
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError>;
}

/// The rules of a section that relate several of its fields (or its fields to its parent's);
/// checked after every field passed its own rule.
pub trait Rules {
    /// Check the section found at `at`.
    fn rules(&self, _at: &Path) -> Result<(), ConfigError> {
        Ok(())
    }
}

fn check_number(v: f64, at: &Path, field: &Field) -> Result<(), ConfigError> {
    match field.rule {
        Rule::Range(limits) if !limits.contains(v) => Err(ConfigError::new(
            at.clone(),
            Problem::OutOfRange {
                value: v,
                limits,
                unit: field.unit,
            },
        )),
        _ => Ok(()),
    }
}

impl Check for f64 {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        check_number(*self, at, field)
    }
}

impl Check for u32 {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        check_number(f64::from(*self), at, field)
    }
}

impl Check for u64 {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        check_number(*self as f64, at, field)
    }
}

impl Check for bool {
    fn check(&self, _at: &Path, _field: &Field) -> Result<(), ConfigError> {
        Ok(())
    }
}

impl Check for String {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        match field.rule {
            Rule::MaxLen(max) if self.len() > max => Err(ConfigError::new(
                at.clone(),
                Problem::TooLong {
                    len: self.len(),
                    max,
                },
            )),
            _ => Ok(()),
        }
    }
}

impl<T: Check> Check for Option<T> {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        match self {
            Some(v) => v.check(at, field),
            None => Ok(()),
        }
    }
}

impl<const N: usize> Check for [f64; N] {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        for (i, v) in self.iter().enumerate() {
            v.check(&at.index(i), field)?;
        }
        Ok(())
    }
}

impl<T: Check> Check for Vec<T> {
    fn check(&self, at: &Path, field: &Field) -> Result<(), ConfigError> {
        if let Rule::Count { min, max } = field.rule
            && !(min..=max).contains(&self.len())
        {
            return Err(ConfigError::new(
                at.clone(),
                Problem::Count {
                    len: self.len(),
                    min,
                    max,
                },
            ));
        }
        let each = Field {
            rule: Rule::Any,
            ..*field
        };
        for (i, v) in self.iter().enumerate() {
            v.check(&at.index(i), &each)?;
        }
        Ok(())
    }
}

/// [`Check`] for types with nothing to check beyond what serde already did (enums).
#[macro_export]
macro_rules! no_check {
    ($($ty:ty),* $(,)?) => {
        $(impl $crate::section::Check for $ty {
            fn check(
                &self,
                _at: &$crate::error::Path,
                _field: &$crate::section::Field,
            ) -> Result<(), $crate::error::ConfigError> {
                Ok(())
            }
        })*
    };
}

/// The TOML name of a field: its Rust name, or the name given with `as "…"`.
#[doc(hidden)]
#[macro_export]
macro_rules! serde_name {
    ($field:ident) => {
        stringify!($field)
    };
    ($field:ident, $rename:literal) => {
        $rename
    };
}

/// Declare a config section: one line per field (name, optional `as "toml_name"`, type, default,
/// unit, rule). See the [module docs](crate::section).
#[macro_export]
macro_rules! section {
    (
        $(#[$meta:meta])*
        pub struct $name:ident names $names:ident {
            $(
                $(#[$fmeta:meta])*
                $field:ident $(as $rename:literal)? : $ty:ty = $default:expr, unit $unit:literal, $rule:expr;
            )*
        }
    ) => {
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        $(#[$meta])*
        pub struct $name {
            $(
                $(#[$fmeta])*
                $(#[serde(rename = $rename)])?
                pub $field: $ty,
            )*
        }

        #[doc = concat!("The TOML name of each field of [`", stringify!($name), "`].")]
        #[derive(Clone, Copy, Debug)]
        pub struct $names {
            $(
                #[allow(missing_docs)]
                pub $field: &'static str,
            )*
        }

        impl $name {
            /// Each field's TOML name.
            pub const NAMES: $names = $names {
                $($field: $crate::serde_name!($field $(, $rename)?),)*
            };

            /// Each field as declared: TOML name, unit, rule.
            pub const FIELDS: &'static [$crate::section::Field] = &[
                $($crate::section::Field {
                    name: $crate::serde_name!($field $(, $rename)?),
                    unit: $unit,
                    rule: $rule,
                },)*
            ];

            /// Check every field against its own rule, in declaration order.
            fn check_fields(&self, at: &$crate::error::Path) -> Result<(), $crate::error::ConfigError> {
                let mut fields = Self::FIELDS.iter();
                $(
                    let field = fields.next().expect("one entry per field");
                    $crate::section::Check::check(&self.$field, &at.field(field.name), field)?;
                )*
                Ok(())
            }
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    $($field: $default,)*
                }
            }
        }

        impl $crate::section::Check for $name {
            fn check(
                &self,
                at: &$crate::error::Path,
                _field: &$crate::section::Field,
            ) -> Result<(), $crate::error::ConfigError> {
                self.check_fields(at)?;
                $crate::section::Rules::rules(self, at)
            }
        }
    };
}
