//! The board: the SysTick tick source and the instruction counter built on it.
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// Core clock SysTick counts with its "core" clock source [Hz]: 25 MHz on QEMU's mps2-an386
/// (its SYSCLK). On a real board set it to the core clock the clock tree gives (README.md).
pub const CORE_CLOCK_HZ: u32 = 25_000_000;
/// The control rate [Hz] (`maglev_shared::CONTROL_PERIOD_S` = 1 ms).
pub const CONTROL_RATE_HZ: u32 = 1_000;
/// SysTick's counter is 24 bits wide.
pub const SYST_MASK: u32 = 0x00FF_FFFF;

/// Start SysTick as the 1 kHz control interrupt.
pub fn start_control_tick(syst: &mut SYST) {
    syst.disable_counter();
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(CONTROL_RELOAD);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
}

/// Stop the control interrupt.
pub fn stop_control_tick(syst: &mut SYST) {
    syst.disable_interrupt();
    syst.disable_counter();
}

/// The reload value of the control tick: one period is `CONTROL_RELOAD + 1` counts.
pub const CONTROL_RELOAD: u32 = CORE_CLOCK_HZ / CONTROL_RATE_HZ - 1;

/// SysTick counts elapsed from reading `earlier` to reading `later` of a down-counter that
/// reloads to `reload` (at most one reload in between).
pub fn elapsed(earlier: u32, later: u32, reload: u32) -> u32 {
    if later <= earlier {
        earlier - later
    } else {
        earlier + (reload & SYST_MASK) + 1 - later
    }
}

/// Fill pattern of [`paint_stack`].
const STACK_PAINT: u32 = 0x5AC3_5AC3;

unsafe extern "C" {
    /// End of `.uninit` / start of the free RAM below the stack (cortex-m-rt's `link.x`).
    static mut __sheap: u32;
}

/// Fill the free RAM between the end of the statics and (the current stack pointer − 64 bytes)
/// with a pattern, so that [`stack_peak_bytes`] can later find how deep the stack went.
#[inline(never)]
pub fn paint_stack() {
    let bottom = (&raw mut __sheap) as usize;
    let top = cortex_m::register::msp::read() as usize - 64;
    let mut p = bottom;
    while p + 4 <= top {
        // SAFETY: [__sheap, sp − 64) is RAM that nothing uses yet (no heap in this image).
        unsafe { core::ptr::write_volatile(p as *mut u32, STACK_PAINT) };
        p += 4;
    }
}

/// Deepest stack use since [`paint_stack`] [bytes from the top of RAM], found as the lowest
/// overwritten word of the painted region; `ram_end` is cortex-m-rt's `_stack_start`.
pub fn stack_peak_bytes(ram_end: usize) -> usize {
    let bottom = (&raw mut __sheap) as usize;
    let mut p = bottom;
    // SAFETY: reads of the painted region only.
    while p < ram_end && unsafe { core::ptr::read_volatile(p as *const u32) } == STACK_PAINT {
        p += 4;
    }
    ram_end.saturating_sub(p)
}
