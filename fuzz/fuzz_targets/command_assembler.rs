//! The amplifier-side `CommandAssembler` on an arbitrary frame stream with deadlines at
//! arbitrary moments: no panic, the emitted command has the configured magnet count.
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_fuzz::{Bytes, frame, protocol};
use maglev_shared::can::CommandAssembler;

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let cfg = protocol(&mut b);
    let mut a = CommandAssembler::new(cfg);
    while !b.is_empty() {
        match b.u8() % 6 {
            0 => {
                let c = a.expire();
                assert_eq!(c.sample.magnet_count as usize, cfg.k());
            }
            1 => {
                if let Some(c) = a.pop_ready() {
                    assert_eq!(c.sample.magnet_count as usize, cfg.k());
                }
            }
            _ => a.push(&frame(&mut b)),
        }
    }
    let _ = (a.counters().corrupt(), a.current_tick());
});
