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
    /// None while killed (a `controller_restart` fault).
    controller: Option<Controller>,
    params: maglev_shared::params::ControllerParams,
    pending: Option<CommandSample>,
    stats: LinkStats,
}

impl InprocLink {
    /// A link to a fresh controller built from the scenario (`maglev_scenario::controller_params`).
    pub fn new(scenario: &ValidScenario) -> Self {
        let params = maglev_scenario::controller_params(scenario);
        Self {
            controller: Some(Controller::new(params)),
            params,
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
        let Some(c) = self.controller.as_mut() else {
            return Err(LinkError::PeerDead {
                link: "inproc".into(),
                detail: "the in-process controller was killed".into(),
            });
        };
        self.stats.samples_sent += 1;
        self.pending = Some(c.step(sample));
        Ok(())
    }

    fn kill_controller(&mut self) -> Result<(), LinkError> {
        self.controller = None;
        self.pending = None;
        Ok(())
    }

    /// A fresh controller (all its state reset), as a restarted process has.
    fn restart_controller(&mut self) -> Result<(), LinkError> {
        self.controller = Some(Controller::new(self.params));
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
        tick: u64,
    ) -> Result<u64, LinkError> {
        // A controller started later (a restart) starts with the changed parameters too.
        self.params = change.params;
        if let Some(c) = self.controller.as_mut() {
            c.apply_params(change.params);
        }
        Ok(tick)
    }
}
