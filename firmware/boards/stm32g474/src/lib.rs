//! # maglev-board-stm32g474
//!
//! The onboard magnet controller on an STM32G474 (Cortex-M4F, 170 MHz, FDCAN1): the same
//! `maglev_firmware::can_node::CanNode` + `Controller` as the QEMU image (`firmware/mcu`), on
//! the board's FDCAN, driven by TIM2 at 1 kHz (README.md).
//!
//! The board glue that is pure logic is tested on the host (`cargo test --test glue` in this
//! directory); the hardware side builds only for `thumbv7em-none-eabihf`:
//! * `app` — the control tick (the FDCAN1_IT0 and TIM2 handler bodies) and the start-up shared by the image
//!   (`src/main.rs`) and the panic-freedom proof (`src/bin/tick_proof.rs`);
//! * `board` — pins, clock tree, TIM2, IWDG: the only file that knows the hardware layout;
//! * `fdcan` — FDCAN1 at the register level as an `embedded_can::nb::Can`.
//! * [`filters`] — the FDCAN acceptance filters for exactly the frames the controller receives;
//! * [`frame_format`] — CAN / CAN FD frames ↔ the FDCAN message-RAM header words (RM0440);
//! * [`amplifier`] — when the amplifier enable lines may be high (safety state machine);
//! * [`cycles`] — per-tick cycle statistics for the controller status frame.
#![no_std]
#![deny(missing_docs)]

#[cfg(target_os = "none")]
pub mod app;
#[cfg(target_os = "none")]
pub mod board;
#[cfg(target_os = "none")]
pub mod fdcan;

pub mod amplifier;
pub mod cycles;
pub mod filters;
pub mod frame_format;
