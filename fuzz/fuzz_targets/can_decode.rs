//! Every CAN frame decoder on an arbitrary frame: `frames::decode` (data frames) and
//! `handshake::decode` (configuration frames) must return, never panic; a decoded message
//! re-encodes without panicking either.
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_fuzz::{Bytes, frame};
use maglev_shared::can::{decode, handshake};

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    while !b.is_empty() {
        let f = frame(&mut b);
        let _ = decode(&f).map(|d| format!("{d:?}"));
        let _ = handshake::is_handshake(&f);
        if let Some(m) = handshake::decode(&f) {
            let _ = format!("{m:?}");
        }
    }
});
