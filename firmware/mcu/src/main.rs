//! The emulated-board image: replays the host's closed-loop vectors for K = 2, 4, 8 through the
//! 1 kHz SysTick loop on QEMU mps2-an386 and reports through semihosting.
//!
//! Per tick, inside the SysTick handler: the emulated amplifiers encode the tick's
//! `SensorSample` (from `tests/vectors/k<K>.bin`) into CAN frames on the software CAN endpoint;
//! the control tick (`control_tick`: the firmware's `CanNode` poll + deadline — receive →
//! `Controller::step` → transmit, through `embedded_can::nb::Can`) runs, counted in SysTick
//! counts, which under `-icount` are instruction counts; a shadow `SensorAssembler` +
//! `Controller` on the same frames times `Controller::step` alone and must agree with the node
//! bit for bit; the controller's command is compared with the host build's command for
//! the same sample (f32 round-off), and the command frames it sent, decoded by the amplifiers'
//! `CommandAssembler`, with the host's command (one quantisation step). Any lost, corrupt,
//! repeated or stale frame on either side fails the case. Output lines (parsed by
//! `scripts/mcu/budget.sh`):
//!
//! * `calibration: nops=<n> systicks=<t>` — a straight run of `n` `nop`s;
//! * `case K=<k> bus=<fd|classic> ticks=<n> mismatches=<m> wire_mismatches=<w> link_errors=<e>
//!   max_ulp=<u> systicks_sum=<s> systicks_max=<a> systicks_min=<b> late_starts=<l>`;
//! * `step K=<k> bus=<fd|classic> step_max=.. step_sum=.. shadow_mismatches=.. handler_stack=..` (bytes of stack
//!   the SysTick handler — control tick and harness — used below its entry);
//! * `stack: peak <n> bytes` (painted-stack high-water mark of the whole run, harness included);
//! * `MCU_RESULT PASS` / `MCU_RESULT FAIL`, then exit status 0 / 1.
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use heapless::Vec;
use maglev_firmware::Controller;
use maglev_firmware::can_node::CanNode;
use maglev_mcu::board::{self, elapsed};
use maglev_mcu::soft_can::SoftCan;
use maglev_mcu::tick::{control_node, control_tick};
use maglev_mcu::vectors::Vectors;
use maglev_shared::can::frames::STATUS_WIRE_MASK;
use maglev_shared::can::scaling::{LQR_FORCE, VOLTAGE};
use maglev_shared::can::{
    CommandAssembler, LinkCounters, MAX_SENSOR_FRAMES, RawFrame, SensorAssembler,
    encode_sensor_sample,
};
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, MAX_MAGNETS};

/// One closed-loop case: the controller parameters and the recorded vectors.
struct Case {
    params: ControllerParams,
    bytes: &'static [u8],
}

macro_rules! case {
    ($k:literal) => {
        Case {
            params: include!(concat!(
                env!("MAGLEV_MCU_VECTORS_DIR"),
                "/k",
                $k,
                "_params.rs"
            )),
            bytes: include_bytes!(concat!(env!("MAGLEV_MCU_VECTORS_DIR"), "/k", $k, ".bin")),
        }
    };
}

/// Replayed on CAN FD (the scenarios' bus), then on classic CAN where the host found the same
/// commands (vector header bit 3).
const CASES: [Case; 3] = [case!("2"), case!("4"), case!("8")];

/// Largest difference accepted between the image's and the host's f32 outputs, relative to
/// max(1, |value|): a few units of f32 round-off (ε = 1.2e-7) accumulated over the step.
const REL_TOLERANCE: f32 = 1.0e-5;
/// The nop run of the calibration.
const CALIBRATION_NOPS: u32 = 2000;

/// What the SysTick handler works on during one case.
struct App {
    node: CanNode<SoftCan<RawFrame, 16>>,
    amplifiers: CommandAssembler,
    /// A second assembler and controller on the same frames: times `Controller::step` alone
    /// and must agree with the node bit for bit.
    shadow_assembler: SensorAssembler,
    shadow: Controller,
    shadow_mismatches: u32,
    vectors: Vectors,
    next: u32,
    mismatches: u32,
    wire_mismatches: u32,
    bus_errors: u32,
    max_ulp: u32,
    systicks_sum: u64,
    systicks_max: u32,
    systicks_min: u32,
    /// Worst and total counts of `Controller::step` alone (the shadow's).
    step_max: u32,
    step_sum: u64,
    /// Ticks whose handler started more than half a period late.
    late_starts: u32,
}

/// The running case. Written by `main` only while SysTick is stopped, used by the SysTick
/// handler only while it runs; the handler does not nest.
static mut APP: Option<App> = None;
static DONE: AtomicBool = AtomicBool::new(false);
/// The stack pointer at the SysTick handler's entry (for its own stack depth).
static HANDLER_SP: AtomicU32 = AtomicU32::new(0);

fn ulp_distance(a: f32, b: f32) -> u32 {
    if a.to_bits() == b.to_bits() {
        return 0;
    }
    let key = |x: f32| {
        let b = x.to_bits() as i32;
        if b < 0 { i32::MIN.wrapping_sub(b) } else { b }
    };
    key(a).wrapping_sub(key(b)).unsigned_abs()
}

/// Largest ulp distance over the f32 outputs, or u32::MAX if a word field differs.
fn ulp_distance_max(a: &CommandSample, b: &CommandSample) -> u32 {
    if (a.version, a.tick, a.magnet_count, a.status)
        != (b.version, b.tick, b.magnet_count, b.status)
    {
        return u32::MAX;
    }
    a.voltage_v
        .iter()
        .zip(&b.voltage_v)
        .chain(core::iter::once((&a.lqr_force_n, &b.lqr_force_n)))
        .map(|(x, y)| ulp_distance(*x, *y))
        .max()
        .unwrap_or(0)
}

fn close(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a - b).abs() <= REL_TOLERANCE * a.abs().max(b.abs()).max(1.0)
}

/// Compare the image's command with the host's; returns (equal within tolerance, max ulp).
fn compare(got: &CommandSample, want: &CommandSample) -> (bool, u32) {
    let mut ok = got.version == want.version
        && got.tick == want.tick
        && got.magnet_count == want.magnet_count
        && got.status == want.status;
    let mut ulp = 0;
    let k = (want.magnet_count as usize).min(MAX_MAGNETS);
    let pairs = got.voltage_v[..k]
        .iter()
        .zip(&want.voltage_v[..k])
        .chain(core::iter::once((&got.lqr_force_n, &want.lqr_force_n)));
    for (g, w) in pairs {
        ok &= close(*g, *w);
        ulp = ulp.max(ulp_distance(*g, *w));
    }
    (ok, ulp)
}

/// Link errors of one assembler: every count that is not a clean delivery, except the losses
/// of planned outage ticks (`lost_ticks` whole ticks of `frames_per_tick` frames each).
fn link_errors(c: &LinkCounters, frames_per_tick: u32) -> u32 {
    let planned = c.lost_ticks;
    c.lost
        .abs_diff(planned.wrapping_mul(frames_per_tick))
        .wrapping_add(c.ticks_degraded.abs_diff(planned))
        .wrapping_add(c.repeated)
        .wrapping_add(c.stale)
        .wrapping_add(c.corrupt())
        .wrapping_add(c.foreign)
        .wrapping_add(c.overrun)
}

/// The command as the amplifiers decoded it vs the host's: one quantisation step (plus f32
/// round-off) per value, wire status bits and tick exact.
fn wire_close(got: &CommandSample, want: &CommandSample) -> bool {
    let k = (want.magnet_count as usize).min(MAX_MAGNETS);
    let v_ok = got.voltage_v[..k]
        .iter()
        .zip(&want.voltage_v[..k])
        .all(|(g, w)| (g - w).abs() <= 0.5 * VOLTAGE.factor * (1.0 + REL_TOLERANCE) + 1.0e-4);
    let f_ok = (got.lqr_force_n - want.lqr_force_n).abs()
        <= 0.5 * LQR_FORCE.factor * (1.0 + REL_TOLERANCE) + 1.0e-3;
    v_ok && f_ok && got.tick == want.tick && got.status == want.status & STATUS_WIRE_MASK
}

#[exception]
fn SysTick() {
    HANDLER_SP.store(cortex_m::register::msp::read(), Ordering::Relaxed);
    // SAFETY: see `APP`.
    let Some(app) = (unsafe { (*&raw mut APP).as_mut() }) else {
        return;
    };
    let Some((sample, want)) = app.vectors.get(app.next) else {
        DONE.store(true, Ordering::Release);
        return;
    };
    // The emulated amplifiers and accelerometer node put this tick's measurements on the bus.
    let mut frames: Vec<RawFrame, MAX_SENSOR_FRAMES> = Vec::new();
    let outage = app.next == app.vectors.outage_tick;
    match encode_sensor_sample(&app.vectors.protocol, &sample, &mut frames) {
        // The outage tick: the bus stays silent this period.
        Ok(_) if outage => {}
        Ok(_) => {
            for f in &frames {
                app.shadow_assembler.push(f);
                if app.node.can_mut().inject(*f).is_err() {
                    app.bus_errors += 1;
                }
            }
        }
        Err(_) => app.bus_errors += 1,
    }
    // The control tick.
    let t0 = SYST::get_current();
    control_tick(&mut app.node);
    let t1 = SYST::get_current();
    let reload = board::CONTROL_RELOAD;
    let n = elapsed(t0, t1, reload);
    if t0 < reload / 2 {
        app.late_starts += 1;
    }
    app.systicks_sum += u64::from(n);
    app.systicks_max = app.systicks_max.max(n);
    app.systicks_min = app.systicks_min.min(n);
    // Controller::step alone, on the same sample (the shadow assembler saw the same frames).
    let shadow_cmd = match app.shadow_assembler.pop_ready() {
        Some(s) => {
            let t0 = SYST::get_current();
            let c = app.shadow.step(&s);
            let t1 = SYST::get_current();
            let n = elapsed(t0, t1, reload);
            app.step_max = app.step_max.max(n);
            app.step_sum += u64::from(n);
            Some(c)
        }
        // The outage tick: the node answered with the stale-sample hold; so does the shadow.
        None if outage => Some(app.shadow.step_missing()),
        None => None,
    };
    let Some(got) = app.node.last_command().copied() else {
        app.mismatches += 1;
        app.next += 1;
        return;
    };
    if shadow_cmd.map(|c| ulp_distance_max(&c, &got)) != Some(0) {
        app.shadow_mismatches += 1;
    }
    // The controller's own output vs the host's (f32 round-off).
    let (ok, ulp) = compare(&got, &want);
    app.max_ulp = app.max_ulp.max(ulp);
    if !ok {
        if app.mismatches == 0 {
            hprintln!(
                "first mismatch K={} tick={}: image {:?} host {:?}",
                want.magnet_count,
                app.next,
                got,
                want
            );
        }
        app.mismatches += 1;
    }
    // The amplifiers receive the command frames and decode them.
    while let Some(f) = app.node.can_mut().take_sent() {
        app.amplifiers.push(&f);
    }
    match app.amplifiers.pop_ready() {
        Some(a) if wire_close(&a.sample, &want) && !a.degraded => {}
        other => {
            if app.wire_mismatches == 0 {
                hprintln!(
                    "first wire mismatch K={} tick={}: amplifiers got {:?}, host {:?}",
                    want.magnet_count,
                    app.next,
                    other,
                    want
                );
            }
            app.wire_mismatches += 1;
        }
    }
    app.next += 1;
}

/// A straight run of `CALIBRATION_NOPS` nops, timed with SysTick: checks the
/// instructions-per-count ratio of the `-icount` shift in use.
fn calibrate(syst: &mut SYST) -> u32 {
    board::stop_control_tick(syst);
    syst.set_clock_source(cortex_m::peripheral::syst::SystClkSource::Core);
    syst.set_reload(board::SYST_MASK);
    syst.clear_current();
    syst.enable_counter();
    let t0 = SYST::get_current();
    // SAFETY: nops only.
    unsafe { core::arch::asm!(".rept 2000", "nop", ".endr", options(nomem, nostack)) };
    let t1 = SYST::get_current();
    syst.disable_counter();
    elapsed(t0, t1, board::SYST_MASK)
}

fn bus_name(v: &Vectors) -> &'static str {
    match v.protocol.mode {
        maglev_shared::can::BusMode::Fd => "fd",
        maglev_shared::can::BusMode::Classic => "classic",
    }
}

/// The top of RAM, where the stack starts (cortex-m-rt's `_stack_start`).
fn ram_end() -> usize {
    unsafe extern "C" {
        static _stack_start: u32;
    }
    (&raw const _stack_start) as usize
}

fn run_case(syst: &mut SYST, case: &Case, classic: bool) -> bool {
    let mut vectors = match Vectors::parse(case.bytes) {
        Ok(v) => v,
        Err(e) => {
            hprintln!("case K={}: bad vectors: {:?}", case.params.magnet_count, e);
            return false;
        }
    };
    if classic {
        if !vectors.classic_too {
            return true;
        }
        vectors.protocol.mode = maglev_shared::can::BusMode::Classic;
    }
    let app = App {
        node: control_node(SoftCan::new(), case.params, vectors.protocol),
        amplifiers: CommandAssembler::new(vectors.protocol),
        shadow_assembler: SensorAssembler::new(vectors.protocol),
        shadow: Controller::new(case.params),
        shadow_mismatches: 0,
        vectors,
        next: 0,
        mismatches: 0,
        wire_mismatches: 0,
        bus_errors: 0,
        max_ulp: 0,
        step_max: 0,
        step_sum: 0,
        systicks_sum: 0,
        systicks_max: 0,
        systicks_min: u32::MAX,
        late_starts: 0,
    };
    // SAFETY: SysTick is stopped (see `APP`).
    unsafe { *&raw mut APP = Some(app) };
    DONE.store(false, Ordering::Release);
    // Re-paint below the current frame: the peak of this case is main's frame at `wfi` plus the
    // SysTick handler (the control tick and the harness around it).
    board::paint_stack();
    board::start_control_tick(syst);
    while !DONE.load(Ordering::Acquire) {
        cortex_m::asm::wfi();
    }
    board::stop_control_tick(syst);
    let low = ram_end() - board::stack_peak_bytes(ram_end());
    // Bytes the handler (exception frame excluded) used below its entry SP.
    let case_stack = (HANDLER_SP.load(Ordering::Relaxed) as usize).saturating_sub(low);
    // SAFETY: SysTick is stopped again.
    let Some(mut app) = (unsafe { (*&raw mut APP).take() }) else {
        return false;
    };
    let st = app.node.stats();
    let per_tick = vectors.protocol.sensor_frame_lengths().len() as u32;
    // The node must have met the outage exactly as the host's did, and nothing else.
    let outage_ok = st.steps_deadline == vectors.host_deadline_steps
        && app.node.link_counters().lost_ticks == vectors.host_lost_ticks;
    let link = link_errors(app.node.link_counters(), per_tick)
        .wrapping_add(link_errors(app.amplifiers.counters(), 0))
        .wrapping_add(u32::from(!outage_ok))
        .wrapping_add(st.rx_errors)
        .wrapping_add(st.tx_errors)
        .wrapping_add(st.tx_dropped)
        .wrapping_add(st.encode_errors)
        .wrapping_add(app.bus_errors)
        .wrapping_add(app.node.can_mut().overruns);
    hprintln!(
        "case K={} bus={} ticks={} mismatches={} wire_mismatches={} link_errors={} max_ulp={} systicks_sum={} systicks_max={} systicks_min={} late_starts={}",
        vectors.magnet_count,
        bus_name(&vectors),
        app.next,
        app.mismatches,
        app.wire_mismatches,
        link,
        app.max_ulp,
        app.systicks_sum,
        app.systicks_max,
        app.systicks_min,
        app.late_starts
    );
    hprintln!(
        "step K={} bus={} step_max={} step_sum={} shadow_mismatches={} handler_stack={}",
        vectors.magnet_count,
        bus_name(&vectors),
        app.step_max,
        app.step_sum,
        app.shadow_mismatches,
        case_stack
    );
    if link != 0 {
        hprintln!(
            "case K={}: link counters: controller {:?} {:?}; amplifiers {:?}",
            vectors.magnet_count,
            app.node.link_counters(),
            app.node.stats(),
            app.amplifiers.counters()
        );
    }
    app.mismatches == 0
        && app.shadow_mismatches == 0
        && app.wire_mismatches == 0
        && link == 0
        && app.next == vectors.ticks
        && vectors.ticks > 0
}

#[entry]
fn main() -> ! {
    let mut ok = false;
    if let Some(mut cp) = cortex_m::Peripherals::take() {
        board::paint_stack();
        let t = calibrate(&mut cp.SYST);
        hprintln!("calibration: nops={} systicks={}", CALIBRATION_NOPS, t);
        ok = true;
        for case in &CASES {
            ok &= run_case(&mut cp.SYST, case, false);
        }
        for case in &CASES {
            ok &= run_case(&mut cp.SYST, case, true);
        }
    }
    hprintln!("stack: peak {} bytes", board::stack_peak_bytes(ram_end()));
    hprintln!("MCU_RESULT {}", if ok { "PASS" } else { "FAIL" });
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("MCU_RESULT FAIL: panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
