//! The iceoryx2 payloads as the receiving end reads them. There is no decode function: the
//! subscriber reads `SensorPayload { sample, control, reserved }` and `ConfigPayload { set }`
//! in place from shared memory, so any bit pattern a peer (or a stale segment) leaves is what
//! the controller and the handshake see. This target reads arbitrary bytes as those layouts
//! (`SensorSample` then two control words; a `ConfigSet`) and feeds them on: the sample to
//! `Controller::step` (outputs finite and within limits), the set to `handshake::compare`
//! against the controller's own set (and the mismatch's text).
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_fuzz::{Bytes, check_command, controller};
use maglev_shared::SensorSample;
use maglev_shared::can::handshake::{self, ConfigSet};
use maglev_shared::can::{BusMode, ProtocolConfig};

/// `T` read from raw bytes (zero-padded). Sound for the types used here: `#[repr(C)]`, only
/// u32/f32 fields and arrays of them, every bit pattern valid (see host-sim's
/// `link/iceoryx/service.rs` SAFETY note).
fn read<T: Copy>(bytes: &[u8]) -> T {
    let mut buf = vec![0u8; size_of::<T>()];
    let n = bytes.len().min(buf.len());
    buf[..n].copy_from_slice(&bytes[..n]);
    // SAFETY: see above; `buf` holds exactly size_of::<T>() bytes, read unaligned.
    unsafe { core::ptr::read_unaligned(buf.as_ptr().cast::<T>()) }
}

fuzz_target!(|data: &[u8]| {
    let mut b = Bytes::new(data);
    let (mut ctl, p) = controller(&mut b);
    let cfg = ProtocolConfig::new(BusMode::Fd, p.magnet_count, true, false)
        .unwrap_or_else(|| unreachable!("the default scenario's K"));
    let own = ConfigSet::new(&p, &cfg);
    let peer: ConfigSet = read(b.take(size_of::<ConfigSet>()));
    if let Some(m) = handshake::compare(&own, &peer) {
        let _ = m.to_string();
    }
    let _ = (peer.digest(), peer.magnet_count(), peer.summary());
    while !b.is_empty() {
        let sample: SensorSample = read(b.take(size_of::<SensorSample>()));
        let _control = (b.u32(), b.u32());
        check_command(&ctl.step(&sample), &p);
    }
});
