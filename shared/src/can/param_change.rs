//! Live parameter changes over CAN (issue 13 item 2): the plant side moves a new controller
//! configuration to the controller while ticks run, and the controller switches to it at an
//! announced tick boundary, all of it or nothing.
//!
//! The configuration is the handshake's [`ConfigSet`] (one 32-bit word per
//! [`super::handshake::Item`]); a change sends only the words that differ from the set both
//! ends run now:
//! 1. [`ID_PARAM_ITEM`] `{seq, index, word}` per changed item (a few per tick, next to the
//!    sensor frames; `seq` numbers the transfer);
//! 2. [`ID_PARAM_COMMIT`] `{seq, tick, digest}`: apply at the plant's tick `tick` (its low 16
//!    bits; the plant side picks it far enough ahead for the frames to arrive, and less than
//!    128 ticks ahead: the controller matches it to its own ticks mod 256, [`is_due`]), and
//!    the [`ConfigSet::digest`] of the whole new set;
//! 3. the controller's [`Stager`] overlays the items on its running set; at the commit the
//!    overlay's digest must equal the commit's (a lost or corrupt item frame, an item of
//!    another transfer, a changed protocol item: the transfer is rejected, counted, nothing
//!    changes); the node applies the staged set before stepping tick `tick` and answers
//!    [`ID_PARAM_ACK`] `{applied, tick, digest of what it now runs}` (a rejection answers
//!    `rejected` with its unchanged digest).
//!
//! Every frame is 8 bytes with the CRC-8 of [`super::crc`] in byte 0, as the handshake's.
//! No heap, no panics.

use embedded_can::{Frame, Id, StandardId};

use super::crc::frame_crc;
use super::handshake::{ConfigSet, ITEM_COUNT, Item, is_protocol_item};

/// Plant side → controller: one changed item of the new set.
pub const ID_PARAM_ITEM: u16 = 0x704;
/// Plant side → controller: the transfer is complete; apply at a tick.
pub const ID_PARAM_COMMIT: u16 = 0x705;
/// Controller → plant side: applied (or rejected), with the digest of the set it runs.
pub const ID_PARAM_ACK: u16 = 0x706;
/// Length of every parameter-change frame [bytes].
pub const LEN_PARAM: usize = 8;

/// [`Ack::status`]: the staged set runs from the announced tick.
pub const ACK_APPLIED: u8 = 0;
/// [`Ack::status`]: the transfer was rejected; nothing changed.
pub const ACK_REJECTED: u8 = 1;

/// The controller's answer to a commit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ack {
    /// [`ACK_APPLIED`] or [`ACK_REJECTED`].
    pub status: u8,
    /// Low 16 bits of the tick it applied at (applied) or the commit announced (rejected).
    pub tick16: u16,
    /// [`ConfigSet::digest`] of the set the controller runs now.
    pub digest: u32,
}

/// A decoded parameter-change frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamMessage {
    /// [`ID_PARAM_ITEM`].
    Item {
        /// Transfer number.
        seq: u8,
        /// Index in [`Item::ALL`].
        index: u8,
        /// The item's new word.
        word: u32,
    },
    /// [`ID_PARAM_COMMIT`].
    Commit {
        /// Transfer number (that of its items).
        seq: u8,
        /// Low 16 bits of the tick to apply at.
        tick16: u16,
        /// Digest of the whole new set.
        digest: u32,
    },
    /// [`ID_PARAM_ACK`].
    Ack(Ack),
}

/// Whether `frame` carries a parameter-change identifier.
pub fn is_param<F: Frame>(frame: &F) -> bool {
    matches!(frame.id(), Id::Standard(s) if (ID_PARAM_ITEM..=ID_PARAM_ACK).contains(&s.as_raw()))
}

fn finish<F: Frame>(id: u16, mut p: [u8; LEN_PARAM]) -> Option<F> {
    p[0] = frame_crc(id, &p);
    F::new(StandardId::new(id)?, &p)
}

fn with_word(head: [u8; 4], word: u32) -> [u8; LEN_PARAM] {
    let w = word.to_le_bytes();
    [head[0], head[1], head[2], head[3], w[0], w[1], w[2], w[3]]
}

/// Encode item `index` (word `word`) of transfer `seq`.
///
/// Layout: byte 0 CRC-8, 1 index, 2 item count, 3 seq, 4..8 the word (u32 LE).
pub fn encode_item<F: Frame>(seq: u8, index: u8, word: u32) -> Option<F> {
    finish(
        ID_PARAM_ITEM,
        with_word([0, index, ITEM_COUNT as u8, seq], word),
    )
}

/// Encode the commit of transfer `seq`.
///
/// Layout: byte 0 CRC-8, 1 seq, 2..4 tick (low 16 bits, LE), 4..8 digest (u32 LE).
pub fn encode_commit<F: Frame>(seq: u8, tick16: u16, digest: u32) -> Option<F> {
    let t = tick16.to_le_bytes();
    finish(ID_PARAM_COMMIT, with_word([0, seq, t[0], t[1]], digest))
}

/// Encode an acknowledgement.
///
/// Layout: byte 0 CRC-8, 1 status, 2..4 tick (low 16 bits, LE), 4..8 digest (u32 LE).
pub fn encode_ack<F: Frame>(a: &Ack) -> Option<F> {
    let t = a.tick16.to_le_bytes();
    finish(ID_PARAM_ACK, with_word([0, a.status, t[0], t[1]], a.digest))
}

/// Decode a parameter-change frame; None for other identifiers, a bad length or a bad CRC.
pub fn decode<F: Frame>(frame: &F) -> Option<ParamMessage> {
    let Id::Standard(sid) = frame.id() else {
        return None;
    };
    let id = sid.as_raw();
    let d = frame.data();
    let p: &[u8; LEN_PARAM] = d.get(..LEN_PARAM)?.try_into().ok()?;
    if !(d.len() == LEN_PARAM || d.get(LEN_PARAM..)?.iter().all(|b| *b == 0))
        || p[0] != frame_crc(id, p)
    {
        return None;
    }
    let word = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
    let tick16 = u16::from_le_bytes([p[2], p[3]]);
    match id {
        ID_PARAM_ITEM if usize::from(p[2]) == ITEM_COUNT => Some(ParamMessage::Item {
            seq: p[3],
            index: p[1],
            word,
        }),
        ID_PARAM_COMMIT => Some(ParamMessage::Commit {
            seq: p[1],
            tick16,
            digest: word,
        }),
        ID_PARAM_ACK => Some(ParamMessage::Ack(Ack {
            status: p[1],
            tick16,
            digest: word,
        })),
        _ => None,
    }
}

/// Frames of one transfer: every changed item and the commit.
pub type TransferFrames<F> = heapless::Vec<F, { ITEM_COUNT + 1 }>;

/// The frames that move the controller from `from` to `to` at tick `tick16`: one
/// [`ID_PARAM_ITEM`] per differing word, then the [`ID_PARAM_COMMIT`].
pub fn transfer<F: Frame>(
    seq: u8,
    from: &ConfigSet,
    to: &ConfigSet,
    tick16: u16,
) -> TransferFrames<F> {
    let mut out = TransferFrames::new();
    for (i, (a, b)) in from.words.iter().zip(to.words.iter()).enumerate() {
        if a != b
            && let Some(f) = encode_item(seq, i as u8, *b)
        {
            let _ = out.push(f);
        }
    }
    if let Some(f) = encode_commit(seq, tick16, to.digest()) {
        let _ = out.push(f);
    }
    out
}

/// Why the controller rejected a transfer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// The commit names another transfer than the items staged (or none was staged and the
    /// commit changes the set): items were lost.
    WrongTransfer,
    /// The staged set's digest differs from the commit's (an item lost, corrupt or stale).
    Digest,
    /// An item of the protocol configuration (sample version, K, bus mode, optional nodes)
    /// would change, or an index is out of range.
    Protocol,
}

/// What the [`Stager`] decided on a frame.
// The committed set is moved once per transfer; no heap to box it in (no_std).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Staged {
    /// Nothing to do yet (an item was staged, or an acknowledgement passed by).
    Pending,
    /// A complete, verified set to apply at tick `tick16`.
    Committed {
        /// Low 16 bits of the tick.
        tick16: u16,
        /// The new set.
        set: ConfigSet,
    },
    /// The transfer was rejected; nothing changes.
    Rejected {
        /// Low 16 bits of the tick the commit announced.
        tick16: u16,
        /// Why.
        reason: Reject,
    },
}

/// The controller side of a transfer: overlays items on the running set, verifies at the
/// commit. No I/O, no heap, no panics.
#[derive(Clone, Copy, Debug)]
pub struct Stager {
    overlay: ConfigSet,
    seq: Option<u8>,
    bad_index: bool,
}

impl Stager {
    /// A stager with nothing staged.
    pub fn new(running: ConfigSet) -> Self {
        Self {
            overlay: running,
            seq: None,
            bad_index: false,
        }
    }

    /// Feed one decoded message; `running` is the set the controller runs now (the base of a
    /// new transfer).
    pub fn on_message(&mut self, running: &ConfigSet, m: ParamMessage) -> Staged {
        match m {
            ParamMessage::Item { seq, index, word } => {
                if self.seq != Some(seq) {
                    *self = Self::new(*running);
                    self.seq = Some(seq);
                }
                match self.overlay.words.get_mut(usize::from(index)) {
                    Some(w) => *w = word,
                    None => self.bad_index = true,
                }
                Staged::Pending
            }
            ParamMessage::Commit {
                seq,
                tick16,
                digest,
            } => {
                let staged = *self;
                *self = Self::new(*running);
                let verdict = verify(running, &staged, seq, digest);
                match verdict {
                    Ok(set) => Staged::Committed { tick16, set },
                    Err(reason) => Staged::Rejected { tick16, reason },
                }
            }
            ParamMessage::Ack(_) => Staged::Pending,
        }
    }
}

fn verify(running: &ConfigSet, st: &Stager, seq: u8, digest: u32) -> Result<ConfigSet, Reject> {
    let overlay = match st.seq {
        Some(s) if s == seq => st.overlay,
        // A transfer that changes nothing has no items.
        None if running.digest() == digest => *running,
        _ => return Err(Reject::WrongTransfer),
    };
    let protocol_changed = Item::ALL
        .iter()
        .zip(running.words.iter().zip(overlay.words.iter()))
        .any(|(item, (a, b))| is_protocol_item(*item) && a != b);
    if st.bad_index || protocol_changed || overlay.params().is_none() {
        return Err(Reject::Protocol);
    }
    if overlay.digest() != digest {
        return Err(Reject::Digest);
    }
    Ok(overlay)
}

/// Whether the controller's tick `tick` is at or past the plant's tick `tick16`. Only the low
/// 8 bits are compared: they are what the controller's ticks share with the plant's (the
/// assembler reconstructs its tick from the frames' rolling counter, tick ≡ counter mod 256,
/// and a restarted controller counts from where it joined), so a commit is announced less
/// than 128 ticks ahead ([`Stager`] callers: the plant side sends it a few ticks before).
pub fn is_due(tick: u32, tick16: u16) -> bool {
    lateness(tick, tick16) < 0x80
}

/// Ticks from the plant's tick `tick16` to the controller's tick `tick` (mod 256): the plant's
/// tick at which a change applied is `tick16 + lateness` (what the acknowledgement reports).
pub fn lateness(tick: u32, tick16: u16) -> u8 {
    (tick as u8).wrapping_sub(tick16 as u8)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::{BusMode, ProtocolConfig, RawFrame};
    use crate::params::ControllerParams;

    fn k4() -> ControllerParams {
        include!("../../../tests/vectors/k4_params.rs")
    }

    fn set_of(p: &ControllerParams) -> ConfigSet {
        let cfg = ProtocolConfig::new(BusMode::Classic, p.magnet_count, true, p.ideal_state);
        ConfigSet::new(p, &cfg.expect("config"))
    }

    fn feed(st: &mut Stager, running: &ConfigSet, frames: &[RawFrame]) -> Staged {
        let mut last = Staged::Pending;
        for f in frames {
            if let Some(m) = decode(f) {
                last = st.on_message(running, m);
            }
        }
        last
    }

    #[test]
    fn params_round_trip_through_the_set() {
        let p = k4();
        let s = set_of(&p);
        assert_eq!(s.params(), Some(p));
        let mut q = p;
        q.kp *= 1.5;
        q.gap_k_gap += 1.0;
        let t = s.with_params(&q);
        assert_eq!(t, set_of(&q));
        assert_eq!(t.params(), Some(q));
    }

    #[test]
    fn a_complete_transfer_commits_the_new_set() {
        let p = k4();
        let mut q = p;
        q.voltage_max_v = 40.0;
        q.ki *= 0.5;
        let (a, b) = (set_of(&p), set_of(&q));
        let frames: TransferFrames<RawFrame> = transfer(7, &a, &b, 1234);
        assert_eq!(frames.len(), 3, "two changed items and the commit");
        let mut st = Stager::new(a);
        assert_eq!(
            feed(&mut st, &a, &frames),
            Staged::Committed {
                tick16: 1234,
                set: b
            }
        );
        assert_eq!(b.params(), Some(q));
    }

    #[test]
    fn a_lost_or_corrupt_item_rejects_the_transfer() {
        let p = k4();
        let mut q = p;
        q.voltage_max_v = 40.0;
        q.ki *= 0.5;
        let (a, b) = (set_of(&p), set_of(&q));
        let frames: TransferFrames<RawFrame> = transfer(1, &a, &b, 99);
        // The first item lost.
        let mut st = Stager::new(a);
        assert_eq!(
            feed(&mut st, &a, &frames[1..]),
            Staged::Rejected {
                tick16: 99,
                reason: Reject::Digest
            }
        );
        // The first item's word flipped: its CRC fails, it is not staged.
        let mut bad = frames.clone();
        let mut bytes = [0u8; LEN_PARAM];
        bytes.copy_from_slice(bad[0].data());
        bytes[6] ^= 0x01;
        bad[0] = RawFrame::new(StandardId::new(ID_PARAM_ITEM).expect("id"), &bytes).expect("f");
        assert_eq!(decode(&bad[0]), None);
        let mut st = Stager::new(a);
        assert!(matches!(feed(&mut st, &a, &bad), Staged::Rejected { .. }));
        // Every item lost: the commit alone changes the set.
        let mut st = Stager::new(a);
        assert_eq!(
            feed(&mut st, &a, &frames[2..]),
            Staged::Rejected {
                tick16: 99,
                reason: Reject::WrongTransfer
            }
        );
    }

    #[test]
    fn a_protocol_item_cannot_change() {
        let a = set_of(&k4());
        let mut b = a;
        b.words[Item::BusMode as usize] = 1;
        let frames: TransferFrames<RawFrame> = transfer(2, &a, &b, 5);
        let mut st = Stager::new(a);
        assert!(matches!(
            feed(&mut st, &a, &frames),
            Staged::Rejected {
                reason: Reject::Protocol,
                ..
            }
        ));
    }

    #[test]
    fn ack_round_trips_and_due_wraps() {
        let a = Ack {
            status: ACK_APPLIED,
            tick16: 0xFFFE,
            digest: 0xDEAD_BEEF,
        };
        let f: RawFrame = encode_ack(&a).expect("frame");
        assert!(is_param(&f));
        assert_eq!(decode(&f), Some(ParamMessage::Ack(a)));
        assert!(is_due(0x1_FFFE, 0xFFFE));
        assert!(is_due(0x2_0001, 0xFFFE));
        assert!(!is_due(0x1_FFFD, 0xFFFE));
        // A restarted controller counts from where it joined: only tick mod 256 is shared.
        assert!(is_due(14, 270));
        assert!(!is_due(13, 270));
        assert_eq!(lateness(16, 270), 2);
    }
}
