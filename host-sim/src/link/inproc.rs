//! The `inproc` link: the firmware [`Controller`] called directly in the runner's thread.
//!
//! The reference for every other link: no transport, no copy beyond the `Copy` samples, so a
//! lockstep run through `inproc` is the ground truth the `iceoryx2` and CAN links must reproduce
//! bit for bit (issue 5, "the link must not change the physics").

use std::time::Instant;

use maglev_firmware::Controller;
use maglev_scenario::ValidScenario;
use maglev_shared::{CommandSample, SensorSample};

use super::{ControllerLink, LinkError, LinkStats};

/// The controller in the same process; a command is computed in [`ControllerLink::send`] and
/// handed out by [`ControllerLink::receive`].
pub struct InprocLink {
    controller: Controller,
    pending: Option<CommandSample>,
    stats: LinkStats,
}

impl InprocLink {
    /// A link to a fresh controller built from the scenario (`maglev_scenario::controller_params`).
    pub fn new(scenario: &ValidScenario) -> Self {
        Self {
            controller: Controller::new(maglev_scenario::controller_params(scenario)),
            pending: None,
            stats: LinkStats::default(),
        }
    }
}

/// Open the `inproc` link for a scenario.
pub fn open(scenario: &ValidScenario) -> Box<dyn ControllerLink> {
    Box::new(InprocLink::new(scenario))
}

impl ControllerLink for InprocLink {
    fn name(&self) -> &str {
        "inproc"
    }

    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError> {
        self.stats.samples_sent += 1;
        self.pending = Some(self.controller.step(sample));
        Ok(())
    }

    fn receive(
        &mut self,
        tick: u32,
        _deadline: Instant,
    ) -> Result<Option<CommandSample>, LinkError> {
        match self.pending.take() {
            Some(cmd) if cmd.tick == tick => {
                self.stats.commands_received += 1;
                Ok(Some(cmd))
            }
            Some(_) => {
                self.stats.commands_late += 1;
                Ok(None)
            }
            None => Ok(None),
        }
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn apply_params(
        &mut self,
        change: &crate::live::params::ParamChange,
        _tick: u64,
    ) -> Result<(), LinkError> {
        self.controller.apply_params(change.params);
        Ok(())
    }
}
