//! The board: the only file that knows pins, clocks and peripheral addresses.
//!
//! NUCLEO-G474RE pin-out (README.md, "Wiring"); a custom board changes this file only:
//! | signal | pin | |
//! |---|---|---|
//! | FDCAN1 RX / TX | PA11 / PA12 (AF9) | to the CAN FD transceiver's RXD / TXD |
//! | amplifier enable, bank A (magnets 0..K/2) | PB0 | push-pull, high = enabled |
//! | amplifier enable, bank B (magnets K/2..K) | PB1 | push-pull, high = enabled |
//! | amplifier fault (wired-OR of all amplifiers) | PB4 | input, pull-up, low = fault |
//! | status LED (LD2) | PA5 | |
//!
//! Clock tree: 24 MHz HSE (the NUCLEO's X3) → PLL M = 6, N = 85 → 340 MHz VCO; R = 2 → SYSCLK
//! 170 MHz (range 1 boost, 4 flash wait states set by the HAL); Q = 4 → 85 MHz FDCAN kernel
//! clock; APB1 = 170 MHz → TIM2 at 170 MHz.
use embedded_hal::digital::{InputPin, OutputPin};
use stm32g4xx_hal::gpio::{GpioExt, Input, Output, PushPull, gpioa, gpiob};
use stm32g4xx_hal::pwr::{PwrExt, VoltageScale};
use stm32g4xx_hal::rcc::{
    Config, FdCanClockSource, PllConfig, PllMDiv, PllNMul, PllQDiv, PllRDiv, PllSrc, Rcc, RccExt,
};
use stm32g4xx_hal::stm32;
use stm32g4xx_hal::time::RateExtU32;

/// Core clock \[Hz\].
pub const CORE_CLOCK_HZ: u32 = 170_000_000;
/// FDCAN kernel clock \[Hz\] (PLL Q; the bit timings of [`crate::fdcan`] assume it).
pub const FDCAN_CLOCK_HZ: u32 = 85_000_000;
/// The control rate \[Hz\].
pub const CONTROL_RATE_HZ: u32 = 1_000;
/// Core cycles in one control period.
pub const CYCLES_PER_PERIOD: u32 = CORE_CLOCK_HZ / CONTROL_RATE_HZ;

/// The amplifier I/O through embedded-hal 1.0 traits: one enable output per bank, one fault input.
pub struct AmplifierIo<EA, EB, F> {
    enable_a: EA,
    enable_b: EB,
    fault: F,
}

impl<EA: OutputPin, EB: OutputPin, F: InputPin> AmplifierIo<EA, EB, F> {
    /// Both banks disabled.
    pub fn new(enable_a: EA, enable_b: EB, fault: F) -> Self {
        let mut io = Self {
            enable_a,
            enable_b,
            fault,
        };
        io.set_enabled(false);
        io
    }

    /// Drive both banks' enable lines (errors of the pin driver cannot occur on this MCU and
    /// are ignored).
    pub fn set_enabled(&mut self, on: bool) {
        let _ = self.enable_a.set_state(on.into());
        let _ = self.enable_b.set_state(on.into());
    }

    /// The fault line is asserted (active low; an unreadable pin counts as a fault).
    pub fn fault(&mut self) -> bool {
        self.fault.is_low().unwrap_or(true)
    }
}

/// The board's amplifier I/O type.
pub type BoardAmplifierIo =
    AmplifierIo<gpiob::PB0<Output<PushPull>>, gpiob::PB1<Output<PushPull>>, gpiob::PB4<Input>>;
/// The status LED.
pub type Led = gpioa::PA5<Output<PushPull>>;

/// Read and clear the reset cause: true if the independent watchdog reset the MCU
/// (RCC_CSR.IWDGRSTF; RMVF clears the flags).
pub fn take_watchdog_reset(rcc: &stm32::RCC) -> bool {
    let iwdg = rcc.csr().read().bits() & (1 << 29) != 0;
    // SAFETY: RMVF (bit 23) only clears the reset flags.
    rcc.csr()
        .modify(|r, w| unsafe { w.bits(r.bits() | 1 << 23) });
    iwdg
}

/// The clock tree (module doc): 170 MHz SYSCLK from the 24 MHz HSE, FDCAN from PLL Q.
pub fn clocks(pwr: stm32::PWR, rcc: stm32::RCC) -> Rcc {
    let pwr = pwr
        .constrain()
        .vos(VoltageScale::Range1 { enable_boost: true })
        .freeze();
    let pll = PllConfig {
        mux: PllSrc::HSE(24.MHz()),
        m: PllMDiv::DIV_6,
        n: PllNMul::MUL_85,
        r: Some(PllRDiv::DIV_2),
        q: Some(PllQDiv::DIV_4),
        p: None,
    };
    let cfg = Config::pll()
        .pll_cfg(pll)
        .boost(true)
        .fdcan_src(FdCanClockSource::PLLQ);
    rcc.constrain().freeze(cfg, pwr)
}

/// The pins: FDCAN1 RX/TX in AF9, the amplifier I/O (enables low), the LED.
pub fn pins(gpioa: stm32::GPIOA, gpiob: stm32::GPIOB, rcc: &mut Rcc) -> (BoardAmplifierIo, Led) {
    let gpioa = gpioa.split(rcc);
    let gpiob = gpiob.split(rcc);
    // FDCAN1 on PA11 (RX) / PA12 (TX), AF9.
    let _rx = gpioa.pa11.into_alternate::<9>();
    let _tx = gpioa.pa12.into_alternate::<9>();
    let amplifiers = AmplifierIo::new(
        gpiob.pb0.into_push_pull_output(),
        gpiob.pb1.into_push_pull_output(),
        gpiob.pb4.into_pull_up_input(),
    );
    (amplifiers, gpioa.pa5.into_push_pull_output())
}

const RCC_APB1ENR1: *mut u32 = 0x4002_1058 as *mut u32;
const TIM2_BASE: usize = 0x4000_0000;
const TIM_CR1: usize = 0x00;
const TIM_DIER: usize = 0x0C;
const TIM_SR: usize = 0x10;
const TIM_EGR: usize = 0x14;
const TIM_PSC: usize = 0x28;
const TIM_ARR: usize = 0x2C;

fn tim2(off: usize) -> *mut u32 {
    (TIM2_BASE + off) as *mut u32
}

/// TIM2 as the 1 kHz control interrupt: prescaler 170 → 1 MHz, auto-reload 1000 → 1 kHz update
/// interrupt (NVIC line TIM2, unmasked by the caller).
pub fn start_control_timer() {
    // SAFETY: TIM2 and its RCC enable bit belong to this function alone (nothing else uses TIM2).
    unsafe {
        RCC_APB1ENR1.write_volatile(RCC_APB1ENR1.read_volatile() | 1); // TIM2EN
        let _ = RCC_APB1ENR1.read_volatile(); // wait for the clock (RM0440 §7.2.17)
        tim2(TIM_PSC).write_volatile(CORE_CLOCK_HZ / 1_000_000 - 1);
        tim2(TIM_ARR).write_volatile(1_000_000 / CONTROL_RATE_HZ - 1);
        tim2(TIM_EGR).write_volatile(1); // UG: load PSC/ARR
        tim2(TIM_SR).write_volatile(0);
        tim2(TIM_DIER).write_volatile(1); // UIE
        tim2(TIM_CR1).write_volatile(1); // CEN
    }
}

const TIM_CNT: usize = 0x24;
/// The deadline after a command answered a complete tick \[µs\]: 1.5 periods, so it fires only
/// when the next sensor frame is more than half a period late.
pub const DEADLINE_AFTER_FRAME_US: u32 = 1_500;

/// Re-phase the deadline to the sensor frames: restart TIM2 with [`DEADLINE_AFTER_FRAME_US`]
/// (called right after a complete tick was answered; ARR is not preloaded, so it applies now).
#[inline(always)]
pub fn rephase_control_timer() {
    // SAFETY: TIM2 belongs to the control tick; CNT/ARR writes only move its next update.
    unsafe {
        tim2(TIM_ARR).write_volatile(DEADLINE_AFTER_FRAME_US - 1);
        tim2(TIM_CNT).write_volatile(0);
    }
}

/// Back to one deadline per period (after a deadline fired: no frames, the controller answers
/// every 1 ms on its own).
#[inline(always)]
pub fn free_run_control_timer() {
    // SAFETY: as `rephase_control_timer`.
    unsafe { tim2(TIM_ARR).write_volatile(1_000_000 / CONTROL_RATE_HZ - 1) };
}

/// Acknowledge TIM2's update interrupt (first thing in the handler).
#[inline(always)]
pub fn ack_control_timer() {
    // SAFETY: write-0-to-clear of UIF; only the TIM2 handler calls this.
    unsafe { tim2(TIM_SR).write_volatile(0) };
}

const IWDG_KR: *mut u32 = 0x4000_3000 as *mut u32;
const IWDG_PR: *mut u32 = 0x4000_3004 as *mut u32;
const IWDG_RLR: *mut u32 = 0x4000_3008 as *mut u32;
const IWDG_SR: *mut u32 = 0x4000_300C as *mut u32;
/// IWDG timeout \[ms\]: 5 missed control ticks (LSI 32 kHz / 4 → 8 kHz, reload 40).
pub const WATCHDOG_TIMEOUT_MS: u32 = 5;

/// Start the independent watchdog ([`WATCHDOG_TIMEOUT_MS`]); once started it cannot be stopped.
pub fn start_watchdog() {
    // SAFETY: IWDG key sequence (RM0440 §41.3); only this function and `feed_watchdog` touch it.
    unsafe {
        IWDG_KR.write_volatile(0xCCCC); // start (LSI on)
        IWDG_KR.write_volatile(0x5555); // unlock PR/RLR
        IWDG_PR.write_volatile(0); // /4
        IWDG_RLR.write_volatile(8 * WATCHDOG_TIMEOUT_MS);
        for _ in 0..100_000 {
            if IWDG_SR.read_volatile() == 0 {
                break;
            }
        }
        IWDG_KR.write_volatile(0xAAAA);
    }
}

/// Feed the independent watchdog: called only at the end of a completed control tick.
#[inline(always)]
pub fn feed_watchdog() {
    // SAFETY: the reload key; no other effect.
    unsafe { IWDG_KR.write_volatile(0xAAAA) };
}

/// Drive both amplifier enable lines low by register, whatever state the HAL objects are in
/// (the image's panic handler and halt path): GPIOB BSRR, reset bits of PB0 and PB1.
pub fn force_amplifiers_off() {
    const GPIOB_BSRR: *mut u32 = 0x4800_0418 as *mut u32;
    // SAFETY: BSRR writes are atomic set/reset of the named pins only.
    unsafe { GPIOB_BSRR.write_volatile((1 << 0 | 1 << 1) << 16) };
}
