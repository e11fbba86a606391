//! The control tick: what the 1 kHz SysTick handler runs on the board, and nothing else.
//!
//! `ControlNode::tick` takes the sample that arrived for this period, runs
//! [`Controller::step`] (Eqs. 5 and 14) and leaves the command for the transmitter. It is the
//! code whose instructions `scripts/mcu/budget.sh` counts and whose panic-freedom the
//! `tick-proof` build proves (README.md).
use maglev_firmware::Controller;
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, SensorSample};

/// The controller and its per-tick mailboxes.
pub struct ControlNode {
    controller: Controller,
    /// The sample received for this tick (taken by [`ControlNode::tick`]).
    pub inbox: Option<SensorSample>,
    /// The command of the last tick, until the transmitter takes it.
    pub outbox: Option<CommandSample>,
    /// Ticks in which no sample had arrived (the command of the previous tick stays in force).
    pub missed_samples: u32,
}

impl ControlNode {
    /// A node whose controller is at rest for `params`.
    pub fn new(params: ControllerParams) -> Self {
        Self {
            controller: Controller::new(params),
            inbox: None,
            outbox: None,
            missed_samples: 0,
        }
    }

    /// One control period.
    #[inline(never)]
    pub fn tick(&mut self) {
        match self.inbox.take() {
            Some(sample) => self.outbox = Some(self.controller.step(&sample)),
            None => self.missed_samples = self.missed_samples.saturating_add(1),
        }
    }
}
