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
//! * [`config`] — the scenario (vehicle, magnets, controller, guideway, irregularity, wind,
//!   simulation) with validation that names the offending field.
//! * [`params`] — numbers derived from a scenario (M0, f0, κ0, Γ0, γ0, V0, LQR gains) per the
//!   paper's Eqs. 1–4 and 14, in the f32 form the controller uses.
//!
//! `#![no_std]`; the `std` and `serde` features add `std` error impls and (de)serialisation.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod can;
pub mod config;
pub mod params;
pub mod sample;
pub mod status;

pub use sample::{CommandSample, MAX_MAGNETS, SAMPLE_VERSION, SensorSample};

/// Standard gravity [m/s²].
pub const GRAVITY_MPS2: f64 = 9.81;

/// The control period: the controller runs at 1 kHz [s].
pub const CONTROL_PERIOD_S: f64 = 1.0e-3;
