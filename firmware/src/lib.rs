//! # maglev-firmware
//!
//! The levitation controller as a pure, allocation-free control law:
//! [`Controller::step`]`(&SensorSample) -> CommandSample`, run at 1 kHz. It knows nothing of
//! transports; `can_node` adapts it to a CAN bus through the `embedded_can` traits, and
//! `handshake_can` answers the configuration handshake in front of it.
//!
//! * [`pid`] — per-magnet PID on e_k = γ0 − i_k/h_k (Eq. 5) with the V0 feed-forward
//!   (NOTES #7), anti-windup, filtered derivative, voltage limits; the discretisation is
//!   documented there.
//! * [`gap_law`] — the gap-holding law (`controller.law = "gap"`): heave/pitch state feedback
//!   on the projected gap errors with integral action and skyhook damping, an exact flux loop.
//! * [`preview`] — the leading magnet's rail record, previewed to the magnets behind it (gap law).
//! * [`lqr`] — the LQR actuator g = −(√(2 M0 χ) u̇_v + χ u_v) (Eqs. 9–15, NOTES #10).
//! * [`estimator`] — u_v, u̇_v from the accelerometer and the gaps (3rd-order complementary
//!   filter), or the plant's truth with `ideal_state`.
//! * [`accel_guard`] — a stuck accelerometer (bit-identical readings while the measured forces
//!   move) is rejected; estimator and force observer then run without it.
//! * [`controller`] — [`Controller`] and its safety state machine (hold, ramp, recover).
//!
//! f32 arithmetic only (the Cortex-M4F FPU is single precision); no heap, no panics in `step`.
#![no_std]
#![deny(missing_docs)]

pub mod accel_guard;
pub mod controller;
pub mod estimator;
pub mod gap_law;
pub mod lqr;
pub mod pid;
pub mod preview;
pub mod span_bowl;

pub use controller::{Controller, Diagnostics, Mode};
pub use estimator::VerticalEstimate;
pub mod can_node;
pub mod handshake_can;
