//! The STM32G474 image of the onboard magnet controller (README.md).
//!
//! Boot: the clock tree (170 MHz), the pins (amplifiers disabled), then `app::start` — FDCAN1
//! (1 / 5 Mbit/s, BRS, TDC, filters), the controller node, the DWT cycle counter, the IWDG and
//! the two control interrupts: FDCAN1_IT0 (`app::on_can_rx`, answers each complete tick) and
//! TIM2 (`app::on_timer`, the deadline). The main loop only sleeps and prints the tick
//! statistics over defmt/RTT once a second.
//!
//! Panics: the tick path is proven panic-free at link time (`src/bin/tick_proof.rs`); what
//! remains here are the HAL's clock set-up (`unreachable!` on impossible register values) and
//! defmt-rtt's re-entrancy guards, outside the tick. Should one fire, the handler drops the
//! amplifier enables, logs, and resets.
#![cfg_attr(target_os = "none", no_std)]
#![cfg_attr(target_os = "none", no_main)]

/// On the host there is nothing to run (`cargo test` builds the binaries too).
#[cfg(not(target_os = "none"))]
fn main() {}

#[cfg(target_os = "none")]
mod image {

    use cortex_m_rt::entry;
    use defmt_rtt as _;
    use maglev_board_stm32g474::{app, board};
    use maglev_shared::params::ControllerParams;
    use stm32g4xx_hal::stm32::{self, interrupt};

    /// The controller's parameters (`MAGLEV_BOARD_PARAMS`, build.rs).
    static PARAMS: ControllerParams = include!(env!("MAGLEV_BOARD_PARAMS_FILE"));

    #[entry]
    fn main() -> ! {
        let (Some(dp), Some(mut cp)) = (stm32::Peripherals::take(), cortex_m::Peripherals::take())
        else {
            halt("peripherals already taken")
        };
        let watchdog_reset = board::take_watchdog_reset(&dp.RCC);
        let mut rcc = board::clocks(dp.PWR, dp.RCC);
        let (amplifiers, led) = board::pins(dp.GPIOA, dp.GPIOB, &mut rcc);
        defmt::info!(
            "maglev board: STM32G474 at {} Hz, K = {}, reset by watchdog: {}",
            board::CORE_CLOCK_HZ,
            PARAMS.magnet_count,
            watchdog_reset
        );
        // SAFETY: plain data in flash.
        let params = unsafe { core::ptr::read_volatile(&raw const PARAMS) };
        match app::start(params, amplifiers, led, &mut cp) {
            Ok(proto) => defmt::info!(
                "FDCAN1 up: 1 Mbit/s / 5 Mbit/s BRS, TDC on; receiving FD sensor frames for K = {}; \
                 control tick running (TIM2, 1 kHz); amplifiers off until the first good sample",
                proto.magnet_count
            ),
            Err(e) => {
                defmt::error!("start failed: {}", e);
                halt("start failed")
            }
        }
        let mut seen = 0;
        let mut agreed = false;
        loop {
            cortex_m::asm::wfi();
            let r = app::report();
            if r.agreed != agreed {
                agreed = r.agreed;
                if agreed {
                    defmt::info!("configuration handshake: agreed with the plant side");
                } else {
                    defmt::warn!("configuration handshake: not agreed (new or mismatched plant side); amplifiers held off");
                }
            }
            if r.seq != seen && r.seq % 10 == 0 {
                seen = r.seq;
                defmt::info!(
                    "tick cycles min {} mean {} max {} of {} per period; amplifiers on: {}, fault: {}, handshake agreed: {}",
                    r.cycles[0],
                    r.cycles[1],
                    r.cycles[2],
                    board::CYCLES_PER_PERIOD,
                    r.amplifiers_on,
                    r.fault,
                    r.agreed
                );
            }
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

    /// Stop with the amplifiers off; the watchdog (if started) resets the MCU.
    fn halt(why: &str) -> ! {
        board::force_amplifiers_off();
        defmt::error!("halt: {}", why);
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[panic_handler]
    fn panic(info: &core::panic::PanicInfo) -> ! {
        board::force_amplifiers_off();
        defmt::error!("panic: {}", defmt::Display2Format(info));
        cortex_m::peripheral::SCB::sys_reset()
    }
}
