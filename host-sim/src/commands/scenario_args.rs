//! The scenario every subcommand reads: its TOML file and the `--set` overrides, declared once
//! (`#[command(flatten)]` in each subcommand's `Args`).

use std::path::PathBuf;

use anyhow::Result;
use maglev_scenario::ValidScenario;

/// A scenario file and its overrides.
#[derive(clap::Args, Clone, Debug)]
pub struct ScenarioArgs {
    /// Scenario TOML (e.g. `hil-configs/ems-mg.toml`).
    pub scenario: PathBuf,
    /// Override a scenario field by its TOML path (repeatable), e.g. `--set speed_kmh=450`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl ScenarioArgs {
    /// Load, override and validate the scenario (errors name the field).
    pub fn load(&self) -> Result<ValidScenario> {
        Ok(crate::scenario::load(&self.scenario, &self.sets)?)
    }
}
