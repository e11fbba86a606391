//! `Controller::step` (and `step_missing`) on a stream of arbitrary sensor samples, for the
//! paper law and the gap law: no panic, every voltage finite and within the amplifier limits.
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_fuzz::{Bytes, check_command, controller, sample};

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let (mut ctl, p) = controller(&mut b);
    let mut tick = 0u32;
    while !b.is_empty() {
        let cmd = if b.u8() % 16 == 0 {
            ctl.step_missing()
        } else {
            // Most samples arrive in order, so the law gets past its hold phase.
            let s = sample(&mut b, &p, tick);
            ctl.step(&s)
        };
        check_command(&cmd, &p);
        tick = tick.wrapping_add(1);
    }
    let _ = format!("{:?}", ctl.diagnostics());
});
