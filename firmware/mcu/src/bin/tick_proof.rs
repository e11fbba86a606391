//! `tick-proof`: the link-time proof that the control tick cannot panic.
//!
//! This image contains the production control path only — `control_node` (→ `CanNode::new`,
//! `Controller::new`) once, and in the SysTick handler `control_tick` (`CanNode::poll` and
//! `deadline`: CAN receive and `SensorAssembler` → `Controller::step` / `step_missing` →
//! `encode_command_with` and transmit) on a software
//! CAN endpoint whose received frames are built from bytes read with `read_volatile` (so the
//! optimiser can assume nothing about ids, lengths or contents) — and a `#[panic_handler]` that
//! calls a function that exists nowhere. Built with
//! the release profile (LTO, the same as the image), every panic site that survives
//! optimisation keeps the handler alive and the link fails with
//! `undefined symbol: maglev_mcu_panic_reachable_from_the_control_tick`, naming the caller.
//! A successful link proves no panic path is reachable from the tick (README.md).
#![no_std]
#![no_main]

use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug;
use embedded_can::{Frame, StandardId};
use maglev_firmware::can_node::CanNode;
use maglev_mcu::board;
use maglev_mcu::soft_can::SoftCan;
use maglev_mcu::tick::{control_node, control_tick};
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
use maglev_shared::params::ControllerParams;

/// Parameters (K = 4); read volatile, so nothing is folded into the code.
static PARAMS: ControllerParams =
    include!(concat!(env!("MAGLEV_MCU_VECTORS_DIR"), "/k4_params.rs"));
/// Bus configuration as (FD?, K, accelerometer node, truth frame); read volatile.
static mut BUS: (u8, u8, bool, bool) = (1, 4, true, true);
/// What arrives on the bus per tick: (count, [(id, length, payload)]); read volatile.
static mut RX: (u8, [(u16, u8, [u8; 64]); 4]) = (0, [(0, 0, [0; 64]); 4]);
/// What the node sent last; written volatile so the transmit path is not dead code.
static mut TX: [u8; 64] = [0; 64];
/// The node on its bus: in `.bss` (an `Option` with a non-zero `None` would put a 4 KiB
/// initialiser into flash), valid once `NODE_READY` is set.
static mut NODE: MaybeUninit<CanNode<SoftCan<RawFrame, 16>>> = MaybeUninit::uninit();
static NODE_READY: AtomicBool = AtomicBool::new(false);
static TICKS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    if !NODE_READY.load(Ordering::Acquire) {
        return;
    }
    // SAFETY: initialised (NODE_READY), and only this handler uses it from now on.
    let node = unsafe { (*&raw mut NODE).assume_init_mut() };
    // SAFETY: plain data, only this handler touches it once SysTick runs.
    let (n, frames) = unsafe { core::ptr::read_volatile(&raw const RX) };
    for (id, len, data) in frames.iter().take(n as usize) {
        let frame =
            StandardId::new(*id).and_then(|id| RawFrame::new(id, data.get(..*len as usize)?));
        if let Some(f) = frame {
            let _ = node.can_mut().inject(f);
        }
    }
    control_tick(node);
    while let Some(f) = node.can_mut().take_sent() {
        let mut out = [0u8; 64];
        for (o, d) in out.iter_mut().zip(f.data()) {
            *o = *d;
        }
        // SAFETY: as above.
        unsafe { core::ptr::write_volatile(&raw mut TX, out) };
    }
    #[cfg(feature = "planted-panic")]
    {
        // A bounds-checked index on a runtime value: keeps the panic handler reachable.
        let table = [1u32, 2, 3, 4];
        // SAFETY: plain data.
        let i = unsafe { core::ptr::read_volatile(&raw const RX) }.0 as usize;
        TICKS.fetch_add(table[i], Ordering::Relaxed);
    }
    TICKS.fetch_add(1, Ordering::Relaxed);
}

#[entry]
fn main() -> ! {
    // SAFETY: SysTick is not running yet.
    let params = unsafe { core::ptr::read_volatile(&raw const PARAMS) };
    let (mode, k, accel, truth) = unsafe { core::ptr::read_volatile(&raw const BUS) };
    let mode = if mode != 0 {
        BusMode::Fd
    } else {
        BusMode::Classic
    };
    let Some(cfg) = ProtocolConfig::new(mode, k as usize, accel, truth) else {
        debug::exit(debug::EXIT_FAILURE);
        loop {
            cortex_m::asm::wfi();
        }
    };
    // SAFETY: SysTick is not running yet; nothing else touches NODE.
    unsafe { (*&raw mut NODE).write(control_node(SoftCan::new(), params, cfg)) };
    NODE_READY.store(true, Ordering::Release);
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

#[cfg(feature = "diagnose-panics")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[cfg(not(feature = "diagnose-panics"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "C" {
        /// Defined nowhere: referencing it fails the link (see the module doc).
        fn maglev_mcu_panic_reachable_from_the_control_tick() -> !;
    }
    // SAFETY: never runs; the link fails if this is reachable.
    unsafe { maglev_mcu_panic_reachable_from_the_control_tick() }
}
