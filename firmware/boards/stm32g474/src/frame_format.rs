//! CAN / CAN FD frames ↔ the FDCAN message-RAM element headers (RM0440, "Rx FIFO element" and
//! "Tx buffer element"; the G4's message RAM layout is fixed).
//!
//! * Transmit: payloads longer than 8 bytes go out as CAN FD frames with bit-rate switching
//!   (FDF = BRS = 1), up to 8 bytes as classic frames — what `RawFrame::is_fd` says and what
//!   the host's socketcan link sends; the DLC is the code of the payload length.
//! * Receive: an FD frame's length is the DLC table's; a classic frame's DLC 9..15 means 8.
use embedded_can::{ExtendedId, Frame, Id, StandardId};
use maglev_shared::can::RawFrame;
use maglev_shared::can::frames::{FD_LENGTHS, fd_padded_len};

/// Element header word 0 / 1 bits.
const XTD: u32 = 1 << 30;
const RTR: u32 = 1 << 29;
const FDF: u32 = 1 << 21;
const BRS: u32 = 1 << 20;

/// Payload length of a DLC code: the FD table for an FD frame, ≤ 8 for a classic one.
pub fn dlc_to_len(dlc: u8, fd: bool) -> usize {
    let n = FD_LENGTHS
        .get(usize::from(dlc & 0x0F))
        .copied()
        .unwrap_or(0);
    if fd { n } else { n.min(8) }
}

/// DLC code of a payload length; None unless it is a length a DLC expresses.
pub fn len_to_dlc(len: usize) -> Option<u8> {
    if fd_padded_len(len) != Some(len) {
        return None;
    }
    let dlc = match len {
        0..=8 => len,
        9..=24 => 8 + (len - 8) / 4,
        32 => 13,
        48 => 14,
        _ => 15,
    };
    Some(dlc as u8)
}

/// Header words T0, T1 of a transmit element for `frame`; None for a remote FD frame or an
/// impossible length. Marker and event FIFO unused.
pub fn tx_header(frame: &RawFrame) -> Option<[u32; 2]> {
    let len = frame.data().len();
    let fd = len > 8;
    let t0 = match frame.id() {
        Id::Standard(s) => u32::from(s.as_raw()) << 18,
        Id::Extended(e) => e.as_raw() | XTD,
    } | if frame.is_remote_frame() { RTR } else { 0 };
    if fd && frame.is_remote_frame() {
        return None;
    }
    let dlc = if frame.is_remote_frame() {
        frame.dlc().min(8) as u8
    } else {
        len_to_dlc(len)?
    };
    let t1 = u32::from(dlc) << 16 | if fd { FDF | BRS } else { 0 };
    Some([t0, t1])
}

/// What a receive element's header words say.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RxHeader {
    /// Identifier (11 or 29 bits, by `extended`).
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Remote frame.
    pub remote: bool,
    /// CAN FD frame.
    pub fd: bool,
    /// Sent with bit-rate switching.
    pub brs: bool,
    /// Payload length \[bytes\].
    pub len: usize,
}

/// Decode receive element header words R0, R1.
pub fn rx_header(r0: u32, r1: u32) -> RxHeader {
    let extended = r0 & XTD != 0;
    let fd = r1 & FDF != 0;
    RxHeader {
        id: if extended {
            r0 & 0x1FFF_FFFF
        } else {
            (r0 >> 18) & 0x7FF
        },
        extended,
        remote: r0 & RTR != 0,
        fd,
        brs: r1 & BRS != 0,
        len: dlc_to_len(((r1 >> 16) & 0x0F) as u8, fd),
    }
}

/// The frame a receive element holds (`data`: the element's data words as bytes).
pub fn rx_frame(h: &RxHeader, data: &[u8; 64]) -> Option<RawFrame> {
    let id: Id = if h.extended {
        Id::Extended(ExtendedId::new(h.id)?)
    } else {
        Id::Standard(StandardId::new(h.id as u16)?)
    };
    if h.remote {
        RawFrame::new_remote(id, h.len)
    } else {
        RawFrame::new(id, data.get(..h.len)?)
    }
}
