//! # maglev-mcu
//!
//! The Cortex-M4F image of the onboard magnet controller (`thumbv7em-none-eabihf`): a 1 kHz
//! control loop on the SysTick interrupt around `maglev_firmware::Controller`, CAN I/O through
//! the `embedded_can` traits, and — on QEMU's mps2-an386 — a software CAN endpoint and a
//! semihosting harness that replays the host's closed-loop vectors. See README.md.
#![no_std]
#![deny(missing_docs)]

pub mod board;
pub mod soft_can;
pub mod tick;
pub mod vectors;
