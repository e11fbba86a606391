//! The control tick: what the 1 kHz SysTick handler runs on the board, and nothing else.
//!
//! [`control_tick`] runs the firmware's CAN node ([`maglev_firmware::can_node::CanNode`], generic
//! over [`embedded_can::nb::Can`]: a board's FDCAN driver, or the emulated board's
//! [`crate::soft_can::SoftCan`]) for one period:
//! 1. `CanNode::poll_in_place`: drain the receive FIFO into the protocol's `SensorAssembler` (CRC,
//!    rolling counter, lost/repeated/stale/corrupt counting; each frame read in the driver's
//!    slot, `CanInPlace`); each complete tick goes to
//!    [`maglev_firmware::Controller::step`] (Eqs. 5 and 14, safety reactions) and its command is
//!    encoded (`encode_command_with`) straight into `transmit`;
//! 2. `CanNode::deadline`: if no command went out this period, close the tick with what arrived
//!    (a degraded sample, or `Controller::step_missing`) and send that command — a command
//!    leaves every period.
//!
//! It is the code whose instructions `scripts/mcu/budget.sh` counts and whose panic-freedom the
//! `tick-proof` build proves (README.md). On a board whose frames arrive spread over the period,
//! `poll` may also run from the CAN receive interrupt; the SysTick handler keeps `deadline`.
use embedded_can::nb::Can;
use maglev_firmware::Controller;
use maglev_firmware::can_node::{CanInPlace, CanNode};
use maglev_shared::can::ProtocolConfig;
use maglev_shared::params::ControllerParams;

/// A node on `can` whose controller is at rest for `params`, for the bus layout `cfg`.
pub fn control_node<C: Can>(can: C, params: ControllerParams, cfg: ProtocolConfig) -> CanNode<C> {
    CanNode::new(can, Controller::new(params), cfg)
}

/// One control period (module doc).
#[inline(never)]
pub fn control_tick<C: CanInPlace>(node: &mut CanNode<C>) {
    let _ = node.poll_in_place();
    let _ = node.deadline();
}
