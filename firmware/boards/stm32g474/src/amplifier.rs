//! When the amplifier enable lines may be high: driven by the controller's safety state machine
//! (`maglev_firmware::controller`, status bits `maglev_shared::status::command`).
//!
//! * low from reset until the first command of the normal law (`ACTIVE`): no amplifier is
//!   powered before the controller has had a good sample;
//! * low in the safe state (`SAFE_RAMP`: a persistent fault) — re-armed only by the next
//!   `ACTIVE` command (the controller recovered);
//! * low while the amplifiers' fault input is asserted;
//! * held through `HOLDING` (a short fault: outputs at their last good values).
//!
//! The independent watchdog covers the remaining case, a tick that never completes: it resets
//! the MCU, whose GPIO reset state drives the (pulled-down) enable lines low.
use maglev_shared::status::command;

/// The enable decision, one update per control command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AmplifierGate {
    armed: bool,
}

impl AmplifierGate {
    /// Disarmed (outputs low).
    pub const fn new() -> Self {
        Self { armed: false }
    }

    /// Update with the status word of the command just sent and the fault input (true =
    /// an amplifier reports a fault); returns whether the enable lines go high.
    pub fn update(&mut self, command_status: u32, amplifier_fault: bool) -> bool {
        if command_status & command::SAFE_RAMP != 0 {
            self.armed = false;
        } else if command_status & command::ACTIVE != 0 {
            self.armed = true;
        }
        self.armed && !amplifier_fault
    }

    /// Force the disarmed state (e.g. a driver error that stops the node).
    pub fn disarm(&mut self) {
        self.armed = false;
    }

    /// Armed: the controller has produced a good command since the last safe state.
    pub fn armed(&self) -> bool {
        self.armed
    }
}
