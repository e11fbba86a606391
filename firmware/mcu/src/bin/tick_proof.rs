//! `tick-proof`: the link-time proof that the control tick cannot panic.
//!
//! This image contains the production control path only — `ControlNode::new` (→
//! `Controller::new`) once, and in the SysTick handler `ControlNode::tick` (→
//! `Controller::step`) on samples read with `read_volatile`, so the optimiser can assume nothing
//! about them — and a `#[panic_handler]` that calls a function that exists nowhere. Built with
//! the release profile (LTO, the same as the image), every panic site that survives
//! optimisation keeps the handler alive and the link fails with
//! `undefined symbol: maglev_mcu_panic_reachable_from_the_control_tick`, naming the caller.
//! A successful link proves no panic path is reachable from the tick (README.md).
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};

use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug;
use maglev_mcu::board;
use maglev_mcu::tick::ControlNode;
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, SensorSample};

/// Parameters (K = 4); read volatile, so nothing is folded into the code.
static PARAMS: ControllerParams =
    include!(concat!(env!("MAGLEV_MCU_VECTORS_DIR"), "/k4_params.rs"));
/// Where the "bus" leaves the next sample; read volatile every tick.
static mut SAMPLE_IN: SensorSample = SensorSample::zeroed(4);
/// The last command; written volatile so the step is not dead code.
static mut COMMAND_OUT: CommandSample = CommandSample::zeroed(4);
static mut NODE: Option<ControlNode> = None;
static TICKS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    // SAFETY: NODE is written by main before SysTick starts; the handler does not nest.
    let Some(node) = (unsafe { (*&raw mut NODE).as_mut() }) else {
        return;
    };
    // SAFETY: plain data, only this handler touches them once SysTick runs.
    node.inbox = Some(unsafe { core::ptr::read_volatile(&raw const SAMPLE_IN) });
    node.tick();
    if let Some(c) = node.outbox.take() {
        unsafe { core::ptr::write_volatile(&raw mut COMMAND_OUT, c) };
    }
    TICKS.fetch_add(1, Ordering::Relaxed);
}

#[entry]
fn main() -> ! {
    // SAFETY: SysTick is not running yet.
    let params = unsafe { core::ptr::read_volatile(&raw const PARAMS) };
    unsafe { *&raw mut NODE = Some(ControlNode::new(params)) };
    if let Some(mut cp) = cortex_m::Peripherals::take() {
        board::start_control_tick(&mut cp.SYST);
        while TICKS.load(Ordering::Relaxed) < 10 {
            cortex_m::asm::wfi();
        }
        board::stop_control_tick(&mut cp.SYST);
        debug::exit(debug::EXIT_SUCCESS);
    }
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "C" {
        /// Defined nowhere: referencing it fails the link (see the module doc).
        fn maglev_mcu_panic_reachable_from_the_control_tick() -> !;
    }
    // SAFETY: never runs; the link fails if this is reachable.
    unsafe { maglev_mcu_panic_reachable_from_the_control_tick() }
}
