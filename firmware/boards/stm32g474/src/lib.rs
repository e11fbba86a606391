//! # maglev-board-stm32g474
//!
//! The onboard magnet controller on an STM32G474 (Cortex-M4F, 170 MHz, FDCAN1): the same
//! `maglev_firmware::can_node::CanNode` + `Controller` as the QEMU image (`firmware/mcu`), on
//! the board's FDCAN, driven by TIM2 at 1 kHz (README.md).
//!
//! This library holds the board glue that is pure logic, so it is tested on the host
//! (`cargo test` in this directory); the hardware side (`src/main.rs`, `src/board.rs`,
//! `src/fdcan.rs`) builds only for `thumbv7em-none-eabihf`.
//! * [`filters`] — the FDCAN acceptance filters for exactly the frames the controller receives;
//! * [`frame_format`] — CAN / CAN FD frames ↔ the FDCAN message-RAM header words (RM0440);
//! * [`amplifier`] — when the amplifier enable lines may be high (safety state machine);
//! * [`cycles`] — per-tick cycle statistics for the controller status frame.
#![no_std]
#![deny(missing_docs)]

pub mod amplifier;
pub mod cycles;
pub mod filters;
pub mod frame_format;
