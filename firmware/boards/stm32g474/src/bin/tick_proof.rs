//! `tick-proof`: the link-time proof that the board's control tick cannot panic.
//!
//! The same `app::start` and interrupt handlers (`app::on_can_rx` and `app::on_timer`: FDCAN1 →
//! `CanNode` → `Controller::step` → FDCAN1, amplifier lines, status frame, IWDG) as the image, with the
//! pins set up by the same `board::pins`, minus what lies outside the tick: the HAL's clock
//! set-up and defmt logging. The controller parameters are read volatile, so nothing is folded.
//! The `#[panic_handler]` calls a function that exists nowhere: every panic site that survives
//! optimisation (release profile, LTO, as the image) keeps it alive and the link fails with
//! `undefined symbol: maglev_board_panic_reachable_from_the_control_tick`.
//! Built, never flashed (scripts/test.d/35-board.sh).
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

/// On the host there is nothing to run (`cargo test` builds the binaries too).
#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod proof {

    use cortex_m_rt::entry;
    use maglev_board_stm32g474::{app, board};
    use maglev_shared::params::ControllerParams;
    use stm32g4xx_hal::rcc::RccExt;
    use stm32g4xx_hal::stm32::{self, interrupt};

    static PARAMS: ControllerParams = include!(env!("MAGLEV_BOARD_PARAMS_FILE"));

    #[entry]
    fn main() -> ! {
        if let (Some(dp), Some(mut cp)) =
            (stm32::Peripherals::take(), cortex_m::Peripherals::take())
        {
            let mut rcc = dp.RCC.constrain();
            let (amplifiers, led) = board::pins(dp.GPIOA, dp.GPIOB, &mut rcc);
            // SAFETY: plain data in flash.
            let params = unsafe { core::ptr::read_volatile(&raw const PARAMS) };
            let _ = app::start(params, amplifiers, led, &mut cp);
        }
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[interrupt]
    fn TIM2() {
        app::on_timer();
    }

    #[interrupt]
    fn FDCAN1_IT0() {
        app::on_can_rx();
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
            fn maglev_board_panic_reachable_from_the_control_tick() -> !;
        }
        // SAFETY: never runs; the link fails if this is reachable.
        unsafe { maglev_board_panic_reachable_from_the_control_tick() }
    }
}
