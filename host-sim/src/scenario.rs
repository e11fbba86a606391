//! Loading a scenario for the host: [`maglev_scenario::load`] (TOML + `--set`, validated),
//! then the gap law's designed gains ([`crate::design::with_designed_gains`]).
//!
//! Every failure is one message that names the file, the key or the field.

use std::path::Path;

use anyhow::{Context, Result};
use maglev_scenario::{Scenario, ValidScenario};

pub use maglev_scenario::{apply_set, is_known_key};

/// Load `path`, apply `sets` (each `a.b.c=value`), deserialise, validate, design the gains.
pub fn load(path: &Path, sets: &[String]) -> Result<ValidScenario> {
    let scenario = maglev_scenario::load(path, sets)
        .with_context(|| format!("in scenario `{}`", path.display()))?;
    designed(scenario)
}

/// Parse a scenario from TOML text, apply `sets`, validate, design the gains.
pub fn from_toml_str(text: &str, sets: &[String]) -> Result<ValidScenario> {
    designed(maglev_scenario::from_toml_str(text, sets)?)
}

fn designed(scenario: ValidScenario) -> Result<ValidScenario> {
    crate::design::with_designed_gains(scenario).context("controller.gap")
}

/// A scenario as TOML text that [`from_toml_str`] reads back to the same scenario (floats in
/// shortest round-trip form), e.g. the effective scenario of a run recorded in its MCAP.
pub fn to_toml(s: &Scenario) -> Result<String> {
    toml::to_string(s).context("cannot write the scenario as TOML")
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
        assert!(format!("{e:#}").contains("controller.lqr.chii"), "{e:#}");
    }

    #[test]
    fn out_of_range_is_named() {
        let e = from_toml_str("", &["guideway.spans=0".into()]).unwrap_err();
        assert!(format!("{e:#}").contains("guideway.spans"), "{e:#}");
        let e = from_toml_str("[guideway]\nspanz = 3\n", &[]).unwrap_err();
        assert!(format!("{e:#}").contains("spanz"), "{e:#}");
        let e = from_toml_str("speed_kmh = \"fast\"", &[]).unwrap_err();
        assert!(
            format!("{e:#}").contains("speed_kmh") || format!("{e:#}").contains("invalid type"),
            "{e:#}"
        );
    }
}
