//! The emulated-board image: replays the host's closed-loop vectors for K = 2, 4, 8 through the
//! 1 kHz SysTick loop on QEMU mps2-an386 and reports through semihosting.
//!
//! Per tick, inside the SysTick handler: the emulated amplifiers deliver the tick's
//! `SensorSample` (from `tests/vectors/k<K>.bin`), the control tick runs (counted in SysTick
//! counts, which under `-icount` are instruction counts), and the command it produced is
//! compared with the host build's command for the same sample. Output lines (parsed by
//! `scripts/mcu/run.sh`):
//!
//! * `calibration: nops=<n> systicks=<t>` — a straight run of `n` `nop`s;
//! * `case K=<k> ticks=<n> mismatches=<m> max_ulp=<u> missed=<x> systicks_sum=<s> systicks_max=<a> systicks_min=<b> late_starts=<l>`;
//! * `MCU_RESULT PASS` / `MCU_RESULT FAIL`, then exit status 0 / 1.
#![no_std]
#![no_main]

use core::sync::atomic::{AtomicBool, Ordering};

use cortex_m::peripheral::SYST;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use maglev_mcu::board::{self, elapsed};
use maglev_mcu::tick::ControlNode;
use maglev_mcu::vectors::Vectors;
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

const CASES: [Case; 3] = [case!("2"), case!("4"), case!("8")];

/// Largest difference accepted between the image's and the host's f32 outputs, relative to
/// max(1, |value|): a few units of f32 round-off (ε = 1.2e-7) accumulated over the step.
const REL_TOLERANCE: f32 = 1.0e-5;
/// The nop run of the calibration.
const CALIBRATION_NOPS: u32 = 2000;

/// What the SysTick handler works on during one case.
struct App {
    node: ControlNode,
    vectors: Vectors,
    next: u32,
    mismatches: u32,
    max_ulp: u32,
    systicks_sum: u64,
    systicks_max: u32,
    systicks_min: u32,
    /// Ticks whose handler started more than half a period late.
    late_starts: u32,
}

/// The running case. Written by `main` only while SysTick is stopped, used by the SysTick
/// handler only while it runs; the handler does not nest.
static mut APP: Option<App> = None;
static DONE: AtomicBool = AtomicBool::new(false);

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

#[exception]
fn SysTick() {
    // SAFETY: see `APP`.
    let Some(app) = (unsafe { (*&raw mut APP).as_mut() }) else {
        return;
    };
    let Some((sample, want)) = app.vectors.get(app.next) else {
        DONE.store(true, Ordering::Release);
        return;
    };
    // The emulated amplifiers and accelerometer node deliver this tick's measurements.
    app.node.inbox = Some(sample);
    let t0 = SYST::get_current();
    app.node.tick();
    let t1 = SYST::get_current();
    let n = elapsed(t0, t1, board::CONTROL_RELOAD);
    if t0 < board::CONTROL_RELOAD / 2 {
        app.late_starts += 1;
    }
    app.systicks_sum += u64::from(n);
    app.systicks_max = app.systicks_max.max(n);
    app.systicks_min = app.systicks_min.min(n);
    match app.node.outbox.take() {
        Some(got) => {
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
        }
        None => app.mismatches += 1,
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

fn run_case(syst: &mut SYST, case: &Case) -> bool {
    let vectors = match Vectors::parse(case.bytes) {
        Ok(v) => v,
        Err(e) => {
            hprintln!("case K={}: bad vectors: {:?}", case.params.magnet_count, e);
            return false;
        }
    };
    let app = App {
        node: ControlNode::new(case.params),
        vectors,
        next: 0,
        mismatches: 0,
        max_ulp: 0,
        systicks_sum: 0,
        systicks_max: 0,
        systicks_min: u32::MAX,
        late_starts: 0,
    };
    // SAFETY: SysTick is stopped (see `APP`).
    unsafe { *&raw mut APP = Some(app) };
    DONE.store(false, Ordering::Release);
    board::start_control_tick(syst);
    while !DONE.load(Ordering::Acquire) {
        cortex_m::asm::wfi();
    }
    board::stop_control_tick(syst);
    // SAFETY: SysTick is stopped again.
    let Some(app) = (unsafe { (*&raw mut APP).take() }) else {
        return false;
    };
    hprintln!(
        "case K={} ticks={} mismatches={} max_ulp={} missed={} systicks_sum={} systicks_max={} systicks_min={} late_starts={}",
        vectors.magnet_count,
        app.next,
        app.mismatches,
        app.max_ulp,
        app.node.missed_samples,
        app.systicks_sum,
        app.systicks_max,
        app.systicks_min,
        app.late_starts
    );
    app.mismatches == 0 && app.next == vectors.ticks && vectors.ticks > 0
}

#[entry]
fn main() -> ! {
    let mut ok = false;
    if let Some(mut cp) = cortex_m::Peripherals::take() {
        let t = calibrate(&mut cp.SYST);
        hprintln!("calibration: nops={} systicks={}", CALIBRATION_NOPS, t);
        ok = true;
        for case in &CASES {
            ok &= run_case(&mut cp.SYST, case);
        }
    }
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
