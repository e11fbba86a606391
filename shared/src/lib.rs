//! # maglev-shared
//!
//! The one definition of what crosses the boundary between the levitation controller
//! (`maglev-firmware`) and the plant (`maglev-plant`, driven by `host-sim`, or real magnet
//! amplifiers on a CAN bus):
//!
//! * [`sample`] — the per-tick [`SensorSample`] and [`CommandSample`] (`#[repr(C)]`, fixed size,
//!   versioned; they travel as zero-copy iceoryx2 payloads and are encoded into CAN frames).
//! * [`status`] — status and fault bits carried in those samples.
//! * [`can`] — the CAN / CAN FD wire protocol (IDs, layouts, scaling, sequence counter, checksum),
//!   encoded and decoded through [`embedded_can::Frame`].
//! * [`params`] — [`params::ControllerParams`], everything the controller is configured with
//!   (M0, κ0, Γ0, γ0, V0, gains, limits) in f32, as plain data, and the LQR gains of Eq. 14.
//!   The scenario they come from lives on the host (`maglev-scenario`).
//!
//! `#![no_std]`; the `std` feature adds `std` error impls.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod can;
pub mod params;
pub mod sample;
pub mod status;

pub use sample::{CommandSample, MAX_MAGNETS, SAMPLE_VERSION, SensorSample};

/// Standard gravity [m/s²].
pub const GRAVITY_MPS2: f64 = 9.81;

/// The control period: the controller runs at 1 kHz [s].
pub const CONTROL_PERIOD_S: f64 = 1.0e-3;
