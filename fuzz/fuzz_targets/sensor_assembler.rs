//! The controller-side `SensorAssembler` on an arbitrary frame stream with deadlines at
//! arbitrary moments: no panic, and every emitted sample carries the configured magnet count.
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_fuzz::{Bytes, frame, protocol};
use maglev_shared::can::SensorAssembler;

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let cfg = protocol(&mut b);
    let mut a = SensorAssembler::new(cfg);
    while !b.is_empty() {
        match b.u8() % 8 {
            0 => {
                let s = a.expire();
                assert_eq!(s.magnet_count as usize, cfg.k());
            }
            1 => {
                if let Some(s) = a.pop_ready() {
                    assert_eq!(s.magnet_count as usize, cfg.k());
                }
            }
            2 => {
                if a.peek_ready().is_some() {
                    a.drop_ready();
                }
            }
            _ => a.push(&frame(&mut b)),
        }
    }
    let c = a.counters();
    let _ = (c.corrupt(), a.current_tick());
});
