//! The STM32G474 image of the onboard magnet controller (README.md).
//!
//! Boot: clocks (170 MHz), GPIO (amplifiers disabled), FDCAN1 (1 / 5 Mbit/s, BRS, TDC, filters),
//! the controller node, DWT cycle counter, IWDG, then TIM2 at 1 kHz. Each TIM2 interrupt is one
//! control tick ([`tick`]): `CanNode::poll` + `deadline` (receive → `SensorAssembler` →
//! `Controller::step` → command frame → FDCAN), the amplifier enables from the command's status,
//! the cycle statistics (status frame every 100 ticks), and — last — the watchdog feed. The main
//! loop only sleeps and prints the statistics over defmt/RTT.
//!
//! Panic freedom: the `#[panic_handler]` calls a symbol defined nowhere, so this image links
//! only if no panic path survives optimisation anywhere in it — the whole flashed image, the
//! TIM2 tick path included, is proven panic-free at link time (scripts/test.d/35-board.sh,
//! with a planted-panic negative control).
#![no_std]
#![no_main]

mod board;
mod fdcan;

use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use cortex_m::peripheral::{DWT, NVIC};
use cortex_m_rt::entry;
use defmt_rtt as _;
use embedded_can::nb::Can;
use maglev_board_stm32g474::amplifier::AmplifierGate;
use maglev_board_stm32g474::cycles::CycleStats;
use maglev_board_stm32g474::filters::rx_filters;
use maglev_firmware::Controller;
use maglev_firmware::can_node::CanNode;
use maglev_shared::can::frames::STATUS_PERIOD_TICKS;
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
use maglev_shared::params::ControllerParams;
use stm32g4xx_hal::stm32::{self, interrupt};

/// The controller's parameters (`MAGLEV_BOARD_PARAMS`, build.rs).
static PARAMS: ControllerParams = include!(env!("MAGLEV_BOARD_PARAMS_FILE"));

/// Everything the control tick owns.
struct App {
    node: CanNode<fdcan::Fdcan1>,
    amplifiers: board::BoardAmplifierIo,
    led: board::Led,
    gate: AmplifierGate,
    stats: CycleStats,
    ticks: u32,
}

/// The application: in `.bss`, valid once `APP_READY` is set; only the TIM2 handler uses it
/// from then on.
static mut APP: MaybeUninit<App> = MaybeUninit::uninit();
static APP_READY: AtomicBool = AtomicBool::new(false);
/// The last status window, for the main loop's log: sequence number, min, mean, max cycles.
static REPORT: [AtomicU32; 4] = [const { AtomicU32::new(0) }; 4];
/// Amplifier enable state and fault input of the last tick (bit 0 / bit 1), for the log.
static IO_STATE: AtomicU32 = AtomicU32::new(0);

#[entry]
fn main() -> ! {
    let (Some(dp), Some(mut cp)) = (stm32::Peripherals::take(), cortex_m::Peripherals::take())
    else {
        halt("peripherals already taken")
    };
    let b = board::init(dp);
    defmt::info!(
        "maglev board: STM32G474 at {} Hz, K = {}, watchdog reset: {}",
        board::CORE_CLOCK_HZ,
        PARAMS.magnet_count,
        b.watchdog_reset
    );
    // SAFETY: plain data in flash; read volatile so the image does not fold the parameters.
    let params = unsafe { core::ptr::read_volatile(&raw const PARAMS) };
    let k = params.magnet_count;
    let Some(proto) = ProtocolConfig::new(BusMode::Fd, k, true, false) else {
        halt("magnet count outside 1..=8")
    };
    let can = match fdcan::init(&rx_filters(&proto)) {
        Ok(c) => c,
        Err(e) => {
            defmt::error!("FDCAN1: {}", e);
            halt("FDCAN1 did not start")
        }
    };
    defmt::info!("FDCAN1: 1 Mbit/s / 5 Mbit/s BRS, TDC on, filters {}", rx_filters(&proto).len());
    let app = App {
        node: CanNode::new(can, Controller::new(params), proto),
        amplifiers: b.amplifiers,
        led: b.led,
        gate: AmplifierGate::new(),
        stats: CycleStats::new(),
        ticks: 0,
    };
    // SAFETY: TIM2 is not running yet; nothing else touches APP.
    unsafe { (*&raw mut APP).write(app) };
    APP_READY.store(true, Ordering::Release);
    cp.DCB.enable_trace();
    cp.DWT.enable_cycle_counter();
    board::start_watchdog();
    board::start_control_timer();
    // SAFETY: the handler is ready (APP_READY).
    unsafe { NVIC::unmask(interrupt::TIM2) };
    defmt::info!("control tick running (TIM2, 1 kHz); amplifiers stay off until the first good sample");
    let mut seen = 0;
    loop {
        cortex_m::asm::wfi();
        let seq = REPORT[0].load(Ordering::Acquire);
        if seq != seen && seq % 10 == 0 {
            seen = seq;
            let io = IO_STATE.load(Ordering::Relaxed);
            defmt::info!(
                "tick cycles min {} mean {} max {} (of {} per period); amplifiers {}, fault {}",
                REPORT[1].load(Ordering::Relaxed),
                REPORT[2].load(Ordering::Relaxed),
                REPORT[3].load(Ordering::Relaxed),
                board::CYCLES_PER_PERIOD,
                io & 1 != 0,
                io & 2 != 0
            );
        }
    }
}

/// Stop with the amplifiers off; the watchdog (if started) resets the MCU.
fn halt(why: &str) -> ! {
    board::force_amplifiers_off();
    defmt::error!("halt: {}", why);
    loop {
        cortex_m::asm::wfi();
    }
}

#[interrupt]
fn TIM2() {
    let start = DWT::cycle_count();
    board::ack_control_timer();
    if !APP_READY.load(Ordering::Acquire) {
        return;
    }
    // SAFETY: initialised (APP_READY), and only this handler uses it from now on.
    let app = unsafe { (*&raw mut APP).assume_init_mut() };
    tick(app);
    #[cfg(feature = "planted-panic")]
    {
        // A bounds-checked index on a runtime value: keeps the panic handler reachable.
        let table = [1u32, 2, 3, 4];
        let i = DWT::cycle_count() as usize;
        app.ticks = app.ticks.wrapping_add(table[i]);
    }
    app.stats.record(DWT::cycle_count().wrapping_sub(start));
    if app.stats.ticks() >= STATUS_PERIOD_TICKS {
        send_status(app);
    }
    // Last: only a completed tick feeds the watchdog.
    board::feed_watchdog();
}

/// One control tick: the firmware's CAN node, then the amplifier lines and the LED.
#[inline(always)]
fn tick(app: &mut App) {
    app.node.can_mut().service();
    let _ = app.node.poll();
    let _ = app.node.deadline();
    let status = app.node.last_command().map_or(0, |c| c.status);
    let fault = app.amplifiers.fault();
    let on = app.gate.update(status, fault);
    app.amplifiers.set_enabled(on);
    IO_STATE.store(u32::from(on) | u32::from(fault) << 1, Ordering::Relaxed);
    app.ticks = app.ticks.wrapping_add(1);
    // LED: 1 Hz while the amplifiers are enabled, 5 Hz while waiting / in the safe state.
    let half_period = if on { 500 } else { 100 };
    let _ = app.led.set_state((app.ticks % half_period < half_period / 2).into());
}

/// The controller status frame (cycle statistics of the last window) and the log report.
fn send_status(app: &mut App) {
    let Some(st) = app.stats.take() else { return };
    REPORT[1].store(st.cycles_min, Ordering::Relaxed);
    REPORT[2].store(st.cycles_mean, Ordering::Relaxed);
    REPORT[3].store(st.cycles_max, Ordering::Relaxed);
    REPORT[0].fetch_add(1, Ordering::Release);
    if let Ok(e) = st.encode::<RawFrame>(app.ticks) {
        // Best effort: a full TX FIFO drops the status frame, never a command.
        let _ = app.node.can_mut().transmit(&e.frame);
    }
}

#[cfg(feature = "diagnose-panics")]
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    board::force_amplifiers_off();
    defmt::error!("panic: {}", defmt::Display2Format(info));
    cortex_m::peripheral::SCB::sys_reset()
}

#[cfg(not(feature = "diagnose-panics"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    unsafe extern "C" {
        /// Defined nowhere: referencing it fails the link (see the module doc).
        fn maglev_board_panic_reachable() -> !;
    }
    // SAFETY: never runs; the link fails if this is reachable.
    unsafe { maglev_board_panic_reachable() }
}
