//! # maglev-scenario
//!
//! The scenario of one run, on the host (std) side: every section ([`vehicle`], [`controller`],
//! [`guideway`], [`wind`], [`sim`], [`robustness`], the top-level [`scenario`]) declared once
//! with the [`section!`] macro — each field's TOML name, default, unit and range in one line —
//! so the path in an error cannot drift from the serde name.
//!
//! * [`Scenario::validate`] checks every field against its declaration and then the rules
//!   relating fields, and is the only way to a [`ValidScenario`]; code that needs a valid
//!   scenario takes `&ValidScenario` and never validates again.
//! * [`ConfigError`] = TOML [`Path`] + typed [`Problem`].
//! * [`load`] reads TOML + `--set key=value` overrides; serde failures (wrong type, unknown
//!   variant or key, overflow) are named by their TOML path too.
//! * [`derived`]: [`VehicleDerived`] (plant side) and [`controller_params`], the firmware's
//!   [`maglev_shared::params::ControllerParams`] from a valid scenario.
//!
//! ## Adding a field
//! Add one line to its section's `section!` block (doc comment, `name: Type = default, unit
//! "…", rule;` with `closed(lo, hi)`, `open(lo, hi)` (lo excluded), `max_len(n)`,
//! `count(min, max)` or `any()`); a rule relating it to other fields goes in the section's
//! `impl Rules`, naming fields through `Section::NAMES.field`. A new enum type needs
//! `no_check!(Type)`; a new section is a `section!` block, an `impl Rules` and a field of its
//! parent. A new `[[faults]]` kind is a [`FaultKind`] variant naming its parameters in
//! [`FaultKind::params`]; a new fault parameter is an `Option` line in `FaultConfig`'s block
//! and a line in `FaultConfig::optional_params`.

pub mod bounds;
pub mod controller;
pub mod derived;
pub mod error;
pub mod guideway;
pub mod limits;
pub mod load;
pub mod robustness;
pub mod scenario;
pub mod section;
pub mod sim;
pub mod vehicle;
pub mod wind;

#[cfg(test)]
mod tests;

pub use controller::{
    ControllerConfig, EstimatorForm, GapLawConfig, LawForm, LoopForm, LqrConfig, SafetyConfig,
};
pub use derived::{VehicleDerived, controller_params};
pub use error::{ConfigError, Path, Problem, SerdeProblem};
pub use guideway::{GuidewayConfig, GuidewayLoadForm, IrregularityConfig};
pub use load::{LoadError, SetProblem, apply_set, from_toml_str, is_known_key, load};
pub use robustness::{FaultConfig, FaultKind, MAX_FAULTS, PlantErrorConfig, SensorsConfig};
pub use scenario::{MAX_TICKS, Scenario, ValidScenario};
pub use sim::{CanConfig, EventAction, ModalIntegration, SimConfig};
pub use vehicle::{InertiaForm, MagnetConfig, VehicleConfig};
pub use wind::{CoefficientTable, MAX_TABLE_POINTS, WindConfig};
