//! # maglev-plant (skeleton; filled in by issue 3)
//!
//! The plant as plain data ([`PlantState`]) plus an integrator that owns only workspace.
//! The runner calls, once per 1 ms tick: [`Plant::sense`] → (controller) → [`Plant::apply`] →
//! [`Plant::advance`].
use maglev_shared::config::Scenario;
use maglev_shared::{CommandSample, SensorSample};

/// Errors building or stepping the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// The scenario cannot be simulated.
    #[error("plant: {0}")]
    Invalid(String),
}

/// The plant's state (plain data).
#[derive(Clone, Debug, Default)]
pub struct PlantState {
    /// Current tick.
    pub tick: u32,
}

/// The whole plant.
pub struct Plant {
    /// State.
    pub state: PlantState,
    magnet_count: u32,
}

impl Plant {
    /// Build the plant of a validated scenario.
    pub fn new(scenario: &Scenario) -> Result<Self, PlantError> {
        Ok(Self {
            state: PlantState::default(),
            magnet_count: scenario.magnet_count() as u32,
        })
    }

    /// What the sensors read now.
    pub fn sense(&self) -> SensorSample {
        let mut s = SensorSample::zeroed(self.magnet_count);
        s.tick = self.state.tick;
        s
    }

    /// Hold this command for the next period.
    pub fn apply(&mut self, cmd: &CommandSample) {
        let _ = cmd;
    }

    /// Integrate one control period.
    pub fn advance(&mut self) -> Result<(), PlantError> {
        self.state.tick += 1;
        Ok(())
    }
}
