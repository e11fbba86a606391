//! Loading a scenario: TOML file → `--set key=value` overrides → [`Scenario`] → validation.
//!
//! Every failure is one message that names the file, the key or the field.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use maglev_shared::config::Scenario;
use toml::{Table, Value};

/// Optional fields that do not appear in a serialised default scenario but may be set.
const OPTIONAL_KEYS: &[&str] = &[
    "magnets.inductance_override_hm",
    "sim.duration_s",
    "controller.gap.gains",
];

/// Load `path`, apply `sets` (each `a.b.c=value`), deserialise and validate.
pub fn load(path: &Path, sets: &[String]) -> Result<Scenario> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read scenario file `{}`", path.display()))?;
    from_toml_str(&text, sets).with_context(|| format!("in scenario `{}`", path.display()))
}

/// Parse a scenario from TOML text, apply `sets`, validate.
pub fn from_toml_str(text: &str, sets: &[String]) -> Result<Scenario> {
    let mut table: Table = toml::from_str(text).map_err(|e| anyhow!("malformed TOML: {e}"))?;
    for set in sets {
        apply_set(&mut table, set)?;
    }
    let scenario: Scenario = Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| anyhow!("{}", e.message()))?;
    scenario.validate().map_err(|e| anyhow!("{e}"))?;
    crate::design::with_designed_gains(scenario).map_err(|e| anyhow!("controller.gap: {e}"))
}

/// A scenario as TOML text that [`from_toml_str`] reads back to the same scenario (floats in
/// shortest round-trip form), e.g. the effective scenario of a run recorded in its MCAP.
pub fn to_toml(s: &Scenario) -> Result<String> {
    toml::to_string(s).map_err(|e| anyhow!("cannot write the scenario as TOML: {e}"))
}

/// Whether `key` (a dotted TOML path) names a field of [`Scenario`].
pub fn is_known_key(key: &str) -> bool {
    if OPTIONAL_KEYS.contains(&key) {
        return true;
    }
    let default = match Value::try_from(Scenario::default()) {
        Ok(v) => v,
        Err(_) => return false,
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
pub fn apply_set(table: &mut Table, set: &str) -> Result<()> {
    let (key, raw) = set
        .split_once('=')
        .ok_or_else(|| anyhow!("--set `{set}`: expected key=value"))?;
    let key = key.trim();
    let raw = raw.trim();
    if key.is_empty() {
        bail!("--set `{set}`: empty key");
    }
    if !is_known_key(key) {
        bail!(
            "--set `{key}`: no such scenario field (keys are TOML paths, e.g. `controller.lqr.chi`)"
        );
    }
    let value = parse_value(raw);
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = table;
    for part in &parts[..parts.len() - 1] {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        node = entry
            .as_table_mut()
            .ok_or_else(|| anyhow!("--set `{key}`: `{part}` is not a table in the scenario"))?;
    }
    node.insert(parts[parts.len() - 1].to_string(), value);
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
        assert_eq!(
            s.controller.loop_form,
            maglev_shared::config::LoopForm::Paper
        );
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
