//! # maglev-firmware
//!
//! The levitation controller as a pure, allocation-free control law:
//! [`Controller::step`]`(&SensorSample) -> CommandSample`, run at 1 kHz. It knows nothing of
//! transports; `can_node` adapts it to a CAN bus through the `embedded_can` traits.
#![no_std]
#![deny(missing_docs)]

pub mod controller;

pub use controller::Controller;
pub mod can_node;
