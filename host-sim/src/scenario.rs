//! Loading a scenario for the host: [`maglev_scenario::load`] (TOML + `--set`, validated),
//! then the gap law's designed gains ([`crate::design::with_designed_gains`]).
//!
//! Every failure is one message that names the file, the key or the field.

use std::path::{Path, PathBuf};

use maglev_scenario::{Scenario, ValidScenario};

use crate::design::DesignError;

pub use maglev_scenario::{apply_set, is_known_key};

/// Why a scenario could not be loaded for the host. Written with its causes
/// ([`crate::error_chain`]) it reads `in scenario `p`: field …: problem`.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The scenario file: reading it, its TOML, a `--set`, a field (serde's, named by its
    /// TOML path, or validation's [`maglev_scenario::ConfigError`]).
    #[error("in scenario `{}`", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: maglev_scenario::LoadError,
    },
    /// Scenario text (not from a file): its TOML, a `--set` or a field.
    #[error(transparent)]
    Text(#[from] maglev_scenario::LoadError),
    /// The gap law's gains cannot be designed for the validated scenario.
    #[error("controller.gap")]
    Design(#[source] DesignError),
}

/// The scenario cannot be written as TOML.
#[derive(Debug, thiserror::Error)]
#[error("cannot write the scenario as TOML")]
pub struct ToTomlError(#[source] toml::ser::Error);

/// Load `path`, apply `sets` (each `a.b.c=value`), deserialise, validate, design the gains.
pub fn load(path: &Path, sets: &[String]) -> Result<ValidScenario, LoadError> {
    let scenario = maglev_scenario::load(path, sets).map_err(|source| LoadError::File {
        path: path.to_path_buf(),
        source,
    })?;
    designed(scenario)
}

/// Parse a scenario from TOML text, apply `sets`, validate, design the gains.
pub fn from_toml_str(text: &str, sets: &[String]) -> Result<ValidScenario, LoadError> {
    designed(maglev_scenario::from_toml_str(text, sets)?)
}

fn designed(scenario: ValidScenario) -> Result<ValidScenario, LoadError> {
    crate::design::with_designed_gains(scenario).map_err(LoadError::Design)
}

/// A scenario as TOML text that [`from_toml_str`] reads back to the same scenario (floats in
/// shortest round-trip form), e.g. the effective scenario of a run recorded in its MCAP.
pub fn to_toml(s: &Scenario) -> Result<String, ToTomlError> {
    toml::to_string(s).map_err(ToTomlError)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_override_and_validate() {
        let s = from_toml_str(
            "",
            &["speed_kmh=450".into(), "controller.loop=paper".into()],
        )
        .unwrap();
        assert_eq!(s.speed_kmh, 450.0);
        assert_eq!(s.controller.loop_form, maglev_scenario::LoopForm::Paper);
        let s = from_toml_str("", &["sim.duration_s=2.5".into()]).unwrap();
        assert_eq!(s.sim.duration_s, Some(2.5));
    }

    #[test]
    fn toml_round_trips_the_scenario() {
        let s = from_toml_str("speed_kmh = 333.3\n", &["controller.lqr.chi=0.1".into()]).unwrap();
        let back = from_toml_str(&to_toml(&s).unwrap(), &[]).unwrap();
        assert_eq!(back, s);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = from_toml_str("", &["controller.lqr.chii=3".into()]).unwrap_err();
        assert!(
            crate::error_chain(&e).contains("controller.lqr.chii"),
            "{}",
            crate::error_chain(&e)
        );
    }

    #[test]
    fn out_of_range_is_named() {
        let e = from_toml_str("", &["guideway.spans=0".into()]).unwrap_err();
        assert!(
            crate::error_chain(&e).contains("guideway.spans"),
            "{}",
            crate::error_chain(&e)
        );
        let e = from_toml_str("[guideway]\nspanz = 3\n", &[]).unwrap_err();
        assert!(
            crate::error_chain(&e).contains("spanz"),
            "{}",
            crate::error_chain(&e)
        );
        let e = from_toml_str("speed_kmh = \"fast\"", &[]).unwrap_err();
        assert!(
            crate::error_chain(&e).contains("speed_kmh")
                || crate::error_chain(&e).contains("invalid type"),
            "{}",
            crate::error_chain(&e)
        );
    }
}
