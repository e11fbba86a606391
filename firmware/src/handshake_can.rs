//! The controller's end of the configuration handshake (`maglev_shared::can::handshake`,
//! issue 12 item 4) as a CAN driver adapter: [`HandshakeCan`] wraps any
//! [`embedded_can::nb::Can`] and is handed to [`crate::can_node::CanNode`] in its place.
//!
//! * Handshake frames (0x700–0x703) never reach the node: the adapter's
//!   [`Responder`] answers them (a request with its summary, and after a digest mismatch every
//!   item), through a small transmit queue of its own — an item burst is 48 frames and an MCU's
//!   CAN peripheral has a few transmit buffers (the STM32G474's FDCAN: 3), so what the driver
//!   cannot take now is sent on later calls ([`HandshakeCan::service`], and every
//!   `receive`/`transmit` the node makes).
//! * Every other frame passes only once both ends **agreed**: sensor frames from a plant side
//!   the controller has not agreed with (a mismatched one, or left over from an earlier run)
//!   are dropped and counted, so the law never steps on them.
//! * A request with another summary (a new run of the plant side; a board outlives many)
//!   starts the exchange over and closes the gate until it is decided again.
//!
//! The same adapter runs in `maglev-ctl` on SocketCAN, in `can-loopback` and on the board, so
//! the code that answers the handshake on a rig is the code the vcan test runs. No heap, no
//! panics; it owns no clock: a caller that wants a digest-only verdict when the plant's items
//! never arrive calls [`HandshakeCan::give_up`].

use embedded_can::nb::Can;
use embedded_can::{Frame, Id};
use heapless::Deque;
use maglev_shared::can::handshake::{ConfigSet, ID_CFG_REQUEST, ITEM_COUNT, Outcome, Responder};
use maglev_shared::can::param_change::{
    self, ACK_REJECTED, Ack, ID_PARAM_ACK, ID_PARAM_ITEM, Staged, Stager,
};

use crate::can_node::CanInPlace;

/// Capacity of the adapter's own transmit queue: a summary and every item.
pub const REPLY_QUEUE: usize = ITEM_COUNT + 1;

/// Most frames looked at per `receive` call before it reports `WouldBlock` (bounds the time
/// spent when a peer floods handshake or foreign frames).
pub const RECEIVE_BUDGET: usize = 64;

/// Counters of the adapter (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HandshakeStats {
    /// Handshake frames received.
    pub handshake_frames: u32,
    /// Replies handed to the driver.
    pub replies_sent: u32,
    /// Replies dropped (queue full or driver error).
    pub replies_dropped: u32,
    /// Other frames dropped because the ends had not agreed (yet).
    pub gated_frames: u32,
    /// Exchanges started over by a new plant side.
    pub restarts: u32,
    /// Live parameter-change frames received (items and commits, `param_change`).
    pub param_frames: u32,
    /// Parameter-change frames with a bad CRC or layout (not staged).
    pub param_corrupt: u32,
    /// Transfers committed (verified, handed to the node by [`HandshakeCan::take_commit`]).
    pub param_commits: u32,
    /// Transfers rejected (incomplete, corrupt, or changing the protocol): nothing applied.
    pub param_rejected: u32,
}

/// A verified live parameter change the node is to apply before stepping tick `tick16`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Commit {
    /// Low 16 bits of the tick.
    pub tick16: u16,
    /// The complete new set.
    pub set: ConfigSet,
}

/// Whether `frame` is a handshake (0x700–0x703) or parameter-change (0x704–0x706) frame: one
/// range test, the only cost these add to a frame of the tick stream.
fn is_config_frame<F: Frame>(frame: &F) -> bool {
    matches!(frame.id(), Id::Standard(s) if (ID_CFG_REQUEST..=ID_PARAM_ACK).contains(&s.as_raw()))
}

fn inc(c: &mut u32) {
    *c = c.wrapping_add(1);
}

/// A CAN driver that answers the configuration handshake itself and passes the tick stream
/// only after agreement (module docs).
pub struct HandshakeCan<C: Can> {
    can: C,
    responder: Responder,
    replies: Deque<C::Frame, REPLY_QUEUE>,
    stats: HandshakeStats,
    stager: Stager,
    commit: Option<Commit>,
}

impl<C: Can> HandshakeCan<C> {
    /// The adapter on `can` for a controller whose configuration is `own`
    /// (`ConfigSet::new(&params, &protocol)`).
    pub fn new(can: C, own: ConfigSet) -> Self {
        Self {
            can,
            responder: Responder::new(own),
            replies: Deque::new(),
            stats: HandshakeStats::default(),
            stager: Stager::new(own),
            commit: None,
        }
    }

    /// The decision so far.
    pub fn outcome(&self) -> Outcome {
        self.responder.outcome()
    }

    /// Whether both ends agreed (the tick stream passes).
    pub fn agreed(&self) -> bool {
        self.outcome() == Outcome::Agreed
    }

    /// Whether a plant side has asked (the exchange is under way or decided).
    pub fn requested(&self) -> bool {
        self.responder.requested()
    }

    /// Decide on the digests alone when the plant's items did not come (the caller's timeout).
    pub fn give_up(&mut self) -> Outcome {
        self.responder.give_up()
    }

    /// The adapter's counters.
    pub fn stats(&self) -> &HandshakeStats {
        &self.stats
    }

    /// The verified parameter change received since the last call, if any (the caller hands
    /// it to `CanNode::stage_params`).
    pub fn take_commit(&mut self) -> Option<Commit> {
        self.commit.take()
    }

    /// The set this controller answers the handshake with (changed by a committed transfer).
    pub fn own(&self) -> &ConfigSet {
        self.responder.own()
    }

    /// Replies waiting for the driver.
    pub fn replies_pending(&self) -> usize {
        self.replies.len()
    }

    /// Hand waiting replies to the driver (as many as it takes now).
    pub fn service(&mut self) {
        while let Some(front) = self.replies.front() {
            match self.can.transmit(front) {
                Ok(replaced) => {
                    let _ = self.replies.pop_front();
                    inc(&mut self.stats.replies_sent);
                    // A driver that evicts a lower-priority frame for ours gives it back: it
                    // is a frame of the node (commands are sent through `transmit` below).
                    if let Some(r) = replaced
                        && self.replies.push_front(r).is_err()
                    {
                        inc(&mut self.stats.replies_dropped);
                    }
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    let _ = self.replies.pop_front();
                    inc(&mut self.stats.replies_dropped);
                }
            }
        }
    }

    /// The driver (e.g. to acknowledge its interrupt).
    pub fn inner_mut(&mut self) -> &mut C {
        &mut self.can
    }

    /// The driver, read-only.
    pub fn inner(&self) -> &C {
        &self.can
    }

    /// Take the adapter apart.
    pub fn release(self) -> C {
        self.can
    }

    /// A parameter-change frame (`param_change`): stage it; at a commit, keep the verified
    /// set for the node (and answer with it from now on) or reject the transfer (counted,
    /// acknowledged as rejected with the unchanged digest). Only once both ends agreed.
    #[cold]
    #[inline(never)]
    fn on_param(&mut self, frame: &C::Frame) {
        inc(&mut self.stats.param_frames);
        let Some(m) = param_change::decode(frame) else {
            inc(&mut self.stats.param_corrupt);
            return;
        };
        if !self.agreed() {
            inc(&mut self.stats.gated_frames);
            return;
        }
        let own = *self.responder.own();
        match self.stager.on_message(&own, m) {
            Staged::Pending => {}
            Staged::Committed { tick16, set } => {
                inc(&mut self.stats.param_commits);
                self.responder.set_own(set);
                self.commit = Some(Commit { tick16, set });
            }
            Staged::Rejected { tick16, .. } => {
                inc(&mut self.stats.param_rejected);
                let ack = Ack {
                    status: ACK_REJECTED,
                    tick16,
                    digest: own.digest(),
                };
                let queued = param_change::encode_ack(&ack).map(|f| self.replies.push_back(f));
                if !matches!(queued, Some(Ok(()))) {
                    inc(&mut self.stats.replies_dropped);
                }
                self.service();
            }
        }
    }

    fn on_handshake(&mut self, frame: &C::Frame) {
        let is_param = matches!(frame.id(), Id::Standard(s) if s.as_raw() >= ID_PARAM_ITEM);
        if is_param {
            return self.on_param(frame);
        }
        inc(&mut self.stats.handshake_frames);
        let before = self.responder.plant();
        for reply in self.responder.on_frame(frame) {
            if self.replies.push_back(reply).is_err() {
                inc(&mut self.stats.replies_dropped);
            }
        }
        if before.is_some() && self.responder.plant() != before {
            inc(&mut self.stats.restarts);
        }
        self.service();
    }
}

impl<C: Can> Can for HandshakeCan<C> {
    type Frame = C::Frame;
    type Error = C::Error;

    /// The node's frames (commands, status). Waiting replies go first, so a full driver
    /// answers `WouldBlock` and the node queues its frame behind them.
    fn transmit(&mut self, frame: &C::Frame) -> nb::Result<Option<C::Frame>, C::Error> {
        self.service();
        if !self.replies.is_empty() {
            return Err(nb::Error::WouldBlock);
        }
        self.can.transmit(frame)
    }

    /// The next frame of the tick stream: handshake frames are answered here, other frames are
    /// dropped until the ends agree.
    fn receive(&mut self) -> nb::Result<C::Frame, C::Error> {
        self.service();
        for _ in 0..RECEIVE_BUDGET {
            let frame = self.can.receive()?;
            if is_config_frame(&frame) {
                self.on_handshake(&frame);
            } else if self.agreed() {
                return Ok(frame);
            } else {
                inc(&mut self.stats.gated_frames);
            }
        }
        Err(nb::Error::WouldBlock)
    }
}

/// What one lent frame was for [`HandshakeCan`]'s in-place receive.
enum Lent<R, F> {
    /// A tick-stream frame, handed on.
    Passed(R),
    /// A configuration frame, copied out to be answered.
    Config(F),
    /// Dropped: the ends have not agreed.
    Gated,
}

impl<C: CanInPlace> CanInPlace for HandshakeCan<C>
where
    C::Frame: Clone,
{
    /// As [`Can::receive`] above, with the tick-stream frame lent from the driver (a
    /// configuration frame is copied out to be answered).
    fn receive_with<R>(&mut self, f: impl FnOnce(&C::Frame) -> R) -> nb::Result<R, C::Error> {
        self.service();
        let mut f = Some(f);
        for _ in 0..RECEIVE_BUDGET {
            let agreed = self.agreed();
            let lent = self.can.receive_with(|frame| {
                if is_config_frame(frame) {
                    Lent::Config(frame.clone())
                } else if let (true, Some(f)) = (agreed, f.take()) {
                    Lent::Passed(f(frame))
                } else {
                    Lent::Gated
                }
            })?;
            match lent {
                Lent::Passed(r) => return Ok(r),
                Lent::Config(frame) => self.on_handshake(&frame),
                Lent::Gated => inc(&mut self.stats.gated_frames),
            }
        }
        Err(nb::Error::WouldBlock)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use embedded_can::ErrorKind;
    use maglev_scenario::Scenario;
    use maglev_shared::can::handshake::{Initiator, Mismatch};
    use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
    use std::collections::VecDeque;
    use std::vec::Vec;

    #[derive(Debug, Clone, Copy)]
    struct Never;
    impl embedded_can::Error for Never {
        fn kind(&self) -> ErrorKind {
            ErrorKind::Other
        }
    }

    /// A bus end with a few transmit buffers that empty only when the test says so, as an MCU
    /// peripheral's mailboxes empty as frames leave.
    struct Mailboxes {
        rx: VecDeque<RawFrame>,
        in_flight: Vec<RawFrame>,
        wire: Vec<RawFrame>,
        buffers: usize,
    }

    impl Mailboxes {
        fn new(buffers: usize) -> Self {
            Self {
                rx: VecDeque::new(),
                in_flight: Vec::new(),
                wire: Vec::new(),
                buffers,
            }
        }
        /// The buffered frames leave: they are on the wire now.
        fn drain(&mut self) -> Vec<RawFrame> {
            self.wire.append(&mut self.in_flight);
            std::mem::take(&mut self.wire)
        }
    }

    impl Can for Mailboxes {
        type Frame = RawFrame;
        type Error = Never;
        fn transmit(&mut self, f: &RawFrame) -> nb::Result<Option<RawFrame>, Never> {
            if self.in_flight.len() >= self.buffers {
                return Err(nb::Error::WouldBlock);
            }
            self.in_flight.push(*f);
            Ok(None)
        }
        fn receive(&mut self) -> nb::Result<RawFrame, Never> {
            self.rx.pop_front().ok_or(nb::Error::WouldBlock)
        }
    }

    impl CanInPlace for Mailboxes {}

    fn set_of(s: &Scenario) -> ConfigSet {
        let p = maglev_scenario::controller_params(&s.clone().validate().expect("valid scenario"));
        let proto = ProtocolConfig::new(BusMode::Fd, p.magnet_count, true, false).expect("K");
        ConfigSet::new(&p, &proto)
    }

    /// The plant's initiator against the adapter over three mailboxes: drive both until the
    /// initiator decides (bounded).
    fn exchange(plant: ConfigSet, adapter: &mut HandshakeCan<Mailboxes>) -> Outcome {
        exchange_with(plant, adapter, |a| {
            matches!(a.receive(), Err(nb::Error::WouldBlock))
        })
    }

    /// [`exchange`] with the adapter's frames read through `CanInPlace::receive_with` (the
    /// board's path) instead of `receive`.
    fn exchange_lent(plant: ConfigSet, adapter: &mut HandshakeCan<Mailboxes>) -> Outcome {
        exchange_with(plant, adapter, |a| {
            matches!(a.receive_with(|f| *f), Err(nb::Error::WouldBlock))
        })
    }

    /// The plant's initiator against `adapter` until an outcome (at most 200 rounds);
    /// `nothing_for_the_app` polls the adapter once and says that no frame reached the
    /// application (the handshake frames must all be taken by the adapter).
    fn exchange_with(
        plant: ConfigSet,
        adapter: &mut HandshakeCan<Mailboxes>,
        nothing_for_the_app: impl Fn(&mut HandshakeCan<Mailboxes>) -> bool,
    ) -> Outcome {
        let mut init = Initiator::new(plant);
        let req: RawFrame = init.request().expect("request");
        adapter.inner_mut().rx.push_back(req);
        for _ in 0..200 {
            assert!(nothing_for_the_app(adapter));
            for f in adapter.inner_mut().drain() {
                for reply in init.on_frame(&f) {
                    adapter.inner_mut().rx.push_back(reply);
                }
            }
            if init.outcome() != Outcome::Pending {
                return init.outcome();
            }
        }
        init.outcome()
    }

    #[test]
    fn frames_lent_in_place_pass_and_gate_as_received_ones() {
        // The same plant sides (agreeing, then a mismatch, then agreeing again) against two
        // adapters: one read by `receive`, one by `receive_with`; same outcomes, counters and
        // frames passed.
        let own = set_of(&Scenario::default());
        let mut other = Scenario::default();
        other.controller.kp += 1.0;
        let mut by_value = HandshakeCan::new(Mailboxes::new(3), own);
        let mut lent = HandshakeCan::new(Mailboxes::new(3), own);
        for (i, plant) in [own, set_of(&other), own].into_iter().enumerate() {
            for a in [&mut by_value, &mut lent] {
                a.inner_mut().rx.push_back(sensor_frame());
            }
            // Only round 1 starts agreed (round 0's exchange agreed, round 1's does not).
            let passed = by_value.receive().ok();
            assert_eq!(lent.receive_with(|f| *f).ok(), passed, "round {i}");
            assert_eq!(passed, (i == 1).then(sensor_frame), "round {i}");
            assert_eq!(
                exchange(plant, &mut by_value),
                exchange_lent(plant, &mut lent)
            );
            assert_eq!(by_value.agreed(), lent.agreed(), "round {i}");
            assert_eq!(by_value.stats(), lent.stats(), "round {i}");
        }
        assert!(lent.agreed());
        lent.inner_mut().rx.push_back(sensor_frame());
        assert_eq!(lent.receive_with(|f| *f).ok(), Some(sensor_frame()));
    }

    fn sensor_frame() -> RawFrame {
        let id = embedded_can::StandardId::new(0x170).expect("id");
        embedded_can::Frame::new(id, &[0u8; 8]).expect("frame")
    }

    #[test]
    fn equal_configurations_agree_and_then_the_tick_stream_passes() {
        let own = set_of(&Scenario::default());
        let mut a = HandshakeCan::new(Mailboxes::new(3), own);
        a.inner_mut().rx.push_back(sensor_frame());
        assert!(matches!(a.receive(), Err(nb::Error::WouldBlock)));
        assert_eq!(
            a.stats().gated_frames,
            1,
            "a frame before agreement is dropped"
        );
        assert_eq!(exchange(own, &mut a), Outcome::Agreed);
        assert!(a.agreed());
        a.inner_mut().rx.push_back(sensor_frame());
        assert_eq!(a.receive().ok(), Some(sensor_frame()));
    }

    #[test]
    fn a_mismatch_sends_every_item_through_three_buffers_and_names_the_gain() {
        let own = set_of(&Scenario::default());
        let mut sc = Scenario::default();
        sc.controller.gap.flux_tau_s *= 2.0;
        let plant = set_of(&sc);
        let mut a = HandshakeCan::new(Mailboxes::new(3), own);
        let Outcome::Mismatch(m) = exchange(plant, &mut a) else {
            panic!("expected a mismatch")
        };
        assert!(matches!(m, Mismatch::Item { .. }), "{m:?}");
        let text = std::format!("{m}");
        assert!(
            text.starts_with("controller.gap.flux_tau_s: plant "),
            "{text}"
        );
        assert_eq!(a.stats().replies_sent as usize, 1 + ITEM_COUNT);
        assert_eq!(a.stats().replies_dropped, 0);
        assert!(!a.agreed());
        a.inner_mut().rx.push_back(sensor_frame());
        assert!(matches!(a.receive(), Err(nb::Error::WouldBlock)));
    }

    #[test]
    fn a_new_plant_side_starts_over_and_a_matching_one_opens_the_gate() {
        let own = set_of(&Scenario::default());
        let mut other = Scenario::default();
        other.controller.kp += 1.0;
        let mut a = HandshakeCan::new(Mailboxes::new(3), own);
        assert!(matches!(
            exchange(set_of(&other), &mut a),
            Outcome::Mismatch(_)
        ));
        assert_eq!(exchange(own, &mut a), Outcome::Agreed);
        assert!(a.agreed());
        assert_eq!(a.stats().restarts, 1);
    }

    /// After agreement, a transfer's items and commit are staged and verified; a transfer with
    /// a lost item is rejected (counted, answered `rejected` with the unchanged digest) and the
    /// adapter keeps answering with its set.
    #[test]
    fn a_transfer_is_committed_and_a_lost_item_rejects_the_next() {
        use maglev_shared::can::param_change::{self, ParamMessage, TransferFrames};
        let own = set_of(&Scenario::default());
        let mut a = HandshakeCan::new(Mailboxes::new(3), own);
        assert_eq!(exchange(own, &mut a), Outcome::Agreed);
        let mut sc = Scenario::default();
        sc.controller.kp += 0.5;
        sc.magnets.voltage_max_v = 300.0;
        let new = set_of(&sc);
        let frames: TransferFrames<RawFrame> = param_change::transfer(3, &own, &new, 700);
        assert!(frames.len() >= 3, "{}", frames.len());
        for f in &frames {
            a.inner_mut().rx.push_back(*f);
        }
        assert!(matches!(a.receive(), Err(nb::Error::WouldBlock)));
        let c = a.take_commit().expect("committed");
        assert_eq!((c.tick16, c.set), (700, new));
        assert_eq!(a.own(), &new);
        // The next transfer loses its first item.
        let frames: TransferFrames<RawFrame> = param_change::transfer(4, &new, &own, 800);
        for f in frames.iter().skip(1) {
            a.inner_mut().rx.push_back(*f);
        }
        assert!(matches!(a.receive(), Err(nb::Error::WouldBlock)));
        assert_eq!(a.take_commit(), None);
        assert_eq!(a.own(), &new, "nothing changed");
        let st = a.stats();
        assert_eq!((st.param_commits, st.param_rejected), (1, 1));
        let sent = a.inner_mut().drain();
        let ack = sent.iter().find_map(|f| match param_change::decode(f) {
            Some(ParamMessage::Ack(x)) => Some(x),
            _ => None,
        });
        let ack = ack.expect("a rejection is answered");
        assert_eq!(ack.status, param_change::ACK_REJECTED);
        assert_eq!((ack.tick16, ack.digest), (800, new.digest()));
    }

    #[test]
    fn node_frames_wait_behind_replies() {
        let own = set_of(&Scenario::default());
        let mut other = Scenario::default();
        other.controller.ki += 1.0;
        let mut a = HandshakeCan::new(Mailboxes::new(3), own);
        let init = Initiator::new(set_of(&other));
        a.inner_mut().rx.push_back(init.request().expect("request"));
        let _ = a.receive();
        assert!(a.replies_pending() > 0);
        assert!(matches!(
            a.transmit(&sensor_frame()),
            Err(nb::Error::WouldBlock)
        ));
    }
}
