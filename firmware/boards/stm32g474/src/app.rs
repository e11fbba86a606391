//! The control application: start-up after the clocks and pins ([`start`]) and the bodies of
//! the two interrupts of the control tick. Both binaries — the image (`src/main.rs`) and the
//! link-time proof (`src/bin/tick_proof.rs`) — call exactly these, so the proof covers the
//! image's tick path.
//! * [`on_can_rx`] (FDCAN1_IT0, a frame arrived): `CanNode::poll_in_place` — FDCAN receive →
//!   `HandshakeCan` (answers the configuration handshake, passes sensor frames once the plant
//!   side agreed) → `SensorAssembler` → `Controller::step` → command frame → FDCAN transmit —
//!   answering the tick as soon as it is complete; then TIM2 is re-phased to fire 1.5 periods
//!   later.
//! * [`on_timer`] (TIM2, the deadline): `CanNode::deadline` — no complete tick since the last
//!   deadline: step the partial tick (degraded) or `step_missing`, so a command still goes out;
//!   with no frames at all TIM2 runs at 1 kHz and the controller answers every period itself.
//!
//! The amplifier lines are enabled only while the configuration handshake is agreed (a plant
//! side running another configuration never gets its sensor frames stepped, and the enables stay
//! low). After every command either handler updates the amplifier lines, the cycle statistics (status
//! frame every 100 commands) and — last — feeds the IWDG: only a completed tick feeds it. Both
//! interrupts have the same (default) priority, so neither preempts the other.
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use cortex_m::peripheral::{DWT, NVIC};
use embedded_can::nb::Can;
use maglev_firmware::Controller;
use maglev_firmware::can_node::CanNode;
use maglev_firmware::handshake_can::HandshakeCan;
use maglev_shared::can::handshake::ConfigSet;
use maglev_shared::can::frames::STATUS_PERIOD_TICKS;
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
use maglev_shared::params::ControllerParams;
use stm32g4xx_hal::stm32::interrupt;

use crate::amplifier::AmplifierGate;
use crate::board::{self, BoardAmplifierIo, Led};
use crate::cycles::CycleStats;
use crate::fdcan::{self, Fdcan1, FdcanError};
use crate::filters::rx_filters;

/// Everything the control tick owns.
struct App {
    node: CanNode<HandshakeCan<Fdcan1>>,
    amplifiers: BoardAmplifierIo,
    led: Led,
    gate: AmplifierGate,
    stats: CycleStats,
    ticks: u32,
}

/// The application: in `.bss`, valid once `APP_READY` is set; only the two control interrupts
/// use it from then on.
static mut APP: MaybeUninit<App> = MaybeUninit::uninit();
static APP_READY: AtomicBool = AtomicBool::new(false);
/// The last status window for the log: sequence number, min, mean, max cycles.
static REPORT: [AtomicU32; 4] = [const { AtomicU32::new(0) }; 4];
/// Amplifier enable state (bit 0), fault input (bit 1) and handshake agreed (bit 2) after the
/// last tick.
static IO_STATE: AtomicU32 = AtomicU32::new(0);

/// Why [`start`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, defmt::Format)]
pub enum StartError {
    /// `magnet_count` outside 1..=8.
    MagnetCount,
    /// FDCAN1 did not start.
    Can(FdcanError),
}

/// Start the controller for `params` on FDCAN1 (FD bus, accelerometer in the sensor frame, no
/// simulation truth frame), with the amplifiers off; then the DWT cycle counter, the watchdog
/// and the 1 kHz TIM2 interrupt.
pub fn start(
    params: ControllerParams,
    amplifiers: BoardAmplifierIo,
    led: Led,
    core: &mut cortex_m::Peripherals,
) -> Result<ProtocolConfig, StartError> {
    let proto = ProtocolConfig::new(BusMode::Fd, params.magnet_count, true, false)
        .ok_or(StartError::MagnetCount)?;
    // A real bus carries no plant truth (no SIM_TRUTH frame is expected or let through the
    // filters): the LQR state always comes from the estimator (accelerometer + gaps), as
    // `controller.estimator = "measured"` in hil-configs/rig-can0.toml.
    let mut params = params;
    params.ideal_state = false;
    let can = fdcan::init(&rx_filters(&proto)).map_err(StartError::Can)?;
    // What the plant side must agree on before its sensor frames are stepped: these params
    // (as compiled in, with `ideal_state` cleared) on this bus layout.
    let own = ConfigSet::new(&params, &proto);
    let app = App {
        node: CanNode::new(HandshakeCan::new(can, own), Controller::new(params), proto),
        amplifiers,
        led,
        gate: AmplifierGate::new(),
        stats: CycleStats::new(),
        ticks: 0,
    };
    // SAFETY: TIM2 is not running yet; nothing else touches APP.
    unsafe { (*&raw mut APP).write(app) };
    APP_READY.store(true, Ordering::Release);
    core.DCB.enable_trace();
    core.DWT.enable_cycle_counter();
    board::start_watchdog();
    board::start_control_timer();
    // SAFETY: the handlers' state is ready (APP_READY).
    unsafe {
        NVIC::unmask(interrupt::TIM2);
        NVIC::unmask(interrupt::FDCAN1_IT0);
    }
    Ok(proto)
}

/// FDCAN1_IT0: a frame arrived. Drain the FIFO into the node; if that completed a tick (a
/// command went out), the command's aftermath and the deadline re-phased to this frame.
#[inline(always)]
pub fn on_can_rx() {
    let start = DWT::cycle_count();
    let Some(app) = app() else { return };
    app.node.can_mut().inner_mut().ack_rx_interrupt();
    if app.node.poll_in_place().is_some() {
        app.node.close_period();
        board::rephase_control_timer();
        after_command(app, start);
    }
}

/// TIM2: the deadline. If no complete tick was answered since the last one, close the tick
/// (`CanNode::deadline`) and send that command; TIM2 then runs at 1 kHz until frames return.
#[inline(always)]
pub fn on_timer() {
    let start = DWT::cycle_count();
    board::ack_control_timer();
    let Some(app) = app() else { return };
    app.node.can_mut().inner_mut().service();
    // Handshake replies the three TX buffers could not take yet (an item burst is 48 frames).
    app.node.can_mut().service();
    board::free_run_control_timer();
    if app.node.deadline().is_some() {
        after_command(app, start);
    }
}

/// The application once started.
#[inline(always)]
fn app() -> Option<&'static mut App> {
    if !APP_READY.load(Ordering::Acquire) {
        return None;
    }
    // SAFETY: initialised (APP_READY); used only by the two control interrupts, which have the
    // same priority and so never run at the same time.
    Some(unsafe { (*&raw mut APP).assume_init_mut() })
}

/// After a command went out: amplifier lines and LED from its status, the cycle count of this
/// handler run, the status frame every [`STATUS_PERIOD_TICKS`] commands, the watchdog feed.
#[inline(always)]
fn after_command(app: &mut App, start: u32) {
    let status = app.node.last_command().map_or(0, |c| c.status);
    let fault = app.amplifiers.fault();
    let agreed = app.node.can_mut().agreed();
    let on = app.gate.update(status, fault) && agreed;
    app.amplifiers.set_enabled(on);
    IO_STATE.store(
        u32::from(on) | u32::from(fault) << 1 | u32::from(agreed) << 2,
        Ordering::Relaxed,
    );
    app.ticks = app.ticks.wrapping_add(1);
    // LED: 1 Hz while the amplifiers are enabled, 5 Hz while disabled (waiting or safe state).
    let period = if on { 1000 } else { 200 };
    let lit = app.ticks % period < period / 2;
    let _ = embedded_hal::digital::OutputPin::set_state(&mut app.led, lit.into());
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
    board::feed_watchdog();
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

/// The newest status window and line states, for the log.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Report {
    /// Sequence number of the status window.
    pub seq: u32,
    /// Cycles per handler run: min, mean, max of the window.
    pub cycles: [u32; 3],
    /// Amplifier enables high.
    pub amplifiers_on: bool,
    /// Amplifier fault input asserted.
    pub fault: bool,
    /// The configuration handshake agreed with the plant side.
    pub agreed: bool,
}

/// The newest status window.
pub fn report() -> Report {
    let io = IO_STATE.load(Ordering::Relaxed);
    Report {
        seq: REPORT[0].load(Ordering::Acquire),
        cycles: [
            REPORT[1].load(Ordering::Relaxed),
            REPORT[2].load(Ordering::Relaxed),
            REPORT[3].load(Ordering::Relaxed),
        ],
        amplifiers_on: io & 1 != 0,
        fault: io & 2 != 0,
        agreed: io & 4 != 0,
    }
}
