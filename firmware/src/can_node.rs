//! Controller side of the CAN protocol ([`maglev_shared::can`]), generic over
//! [`embedded_can::nb::Can`], so the same node runs on the emulated board (a loopback or
//! socketcan adapter) and on a real MCU's (FD)CAN driver.
//!
//! Per control period:
//! 1. [`CanNode::poll`] (call it often, e.g. from the RX interrupt or the main loop) drains the
//!    receive FIFO (at most [`RX_BUDGET`] frames per call) into the [`SensorAssembler`]; each
//!    tick that completes is handed to [`Controller::step`] (reading the sample in place,
//!    [`SensorAssembler::peek_ready`]) and the command frames are encoded straight into
//!    `transmit` ([`maglev_shared::can::encode_command_with`]), queued only while the driver
//!    is busy or frames are already waiting (bus order is kept).
//! 2. [`CanNode::deadline`] (call it once per period from the 1 kHz timer, at the latest moment
//!    a command may leave) closes a tick for which no command was produced yet: a partial tick
//!    is stepped as a degraded sample (`LINK_DEGRADED` → the controller's `FAULT_STALE` hold), a
//!    tick with nothing received calls [`Controller::step_missing`]. Either way a command goes
//!    out every period.
//!
//! No heap: the transmit queue is a fixed [`CountedDeque`] of [`TX_QUEUE`] frames (oldest
//! dropped and counted when the bus cannot keep up). No panics: driver errors are counted in
//! [`NodeStats`], never propagated as panics.

use embedded_can::nb::Can;
use embedded_can::{Error as _, ErrorKind};
use maglev_shared::can::handshake::ConfigSet;
use maglev_shared::can::param_change::{self, ACK_APPLIED, Ack};
use maglev_shared::can::queue::CountedDeque;
use maglev_shared::can::{
    EncodeError, LinkCounters, MAX_COMMAND_FRAMES, ProtocolConfig, SensorAssembler,
    encode_command_with,
};
use maglev_shared::params::ControllerParams;
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, SensorSample};

use crate::Controller;

/// Most frames read from the driver per [`CanNode::poll`] call.
pub const RX_BUDGET: usize = 32;
/// Capacity of the transmit queue \[frames\] (two ticks of classic command frames).
pub const TX_QUEUE: usize = 2 * MAX_COMMAND_FRAMES;

/// Counters of the node (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Frames received from the driver.
    pub rx_frames: u32,
    /// Receive errors reported by the driver (e.g. overrun).
    pub rx_errors: u32,
    /// Frames handed to the driver.
    pub tx_frames: u32,
    /// Transmit errors reported by the driver (the frame is dropped).
    pub tx_errors: u32,
    /// Frames dropped because the transmit queue was full.
    pub tx_dropped: u32,
    /// Frames the driver evicted for a higher-priority one and that were queued again.
    pub tx_requeued: u32,
    /// Command samples that could not be encoded.
    pub encode_errors: u32,
    /// Controller steps on a complete tick.
    pub steps_complete: u32,
    /// Controller steps forced by the deadline (partial tick or none).
    pub steps_deadline: u32,
    /// Live parameter changes applied at their tick (`param_change`).
    pub params_applied: u32,
    /// Kind of the last driver error.
    pub last_error: Option<ErrorKind>,
}

/// A CAN driver that lends each received frame by reference ([`CanNode::poll_in_place`]): the
/// `embedded_can` receive returns the frame by value, which on an MCU is a 76-byte move per
/// frame ([`maglev_shared::can::RawFrame`]) on the control tick.
pub trait CanInPlace: Can {
    /// Hand the oldest received frame to `f` where the driver holds it, then drop it from the
    /// driver; `WouldBlock` when there is none, driver errors as [`Can::receive`]'s. Must
    /// behave as `self.receive().map(|frame| f(&frame))` (the default, for drivers that build
    /// the frame anyway).
    #[inline]
    fn receive_with<R>(&mut self, f: impl FnOnce(&Self::Frame) -> R) -> nb::Result<R, Self::Error> {
        self.receive().map(|frame| f(&frame))
    }
}

/// A live parameter change waiting for its tick ([`CanNode::stage_params`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StagedParams {
    /// Low 16 bits of the plant's tick before whose step it applies (matched to the node's
    /// ticks mod 256, `param_change::is_due`).
    pub tick16: u16,
    /// The complete new configuration.
    pub params: ControllerParams,
}

fn inc(c: &mut u32) {
    *c = c.wrapping_add(1);
}

/// The controller's CAN node: assembler → [`Controller`] → command frames.
///
/// `LIVE_PARAMS`: whether the node takes live parameter changes ([`CanNode::stage_params`],
/// `maglev_shared::can::param_change`). Off by default ([`CanNode::new`]: the MCU image, the
/// board): the tick path then has no test for a staged change at all and its code is the same
/// as without the feature. [`CanNode::with_live_params`] turns it on (maglev-ctl on SocketCAN,
/// can-loopback): one test of the staged slot per tick while nothing is staged.
pub struct CanNode<C: Can, const LIVE_PARAMS: bool = false> {
    can: C,
    controller: Controller,
    proto: ProtocolConfig,
    assembler: SensorAssembler,
    /// The transmit queue (its length cached: the tick tests it three or four times).
    tx: CountedDeque<C::Frame, TX_QUEUE>,
    stats: NodeStats,
    stepped_since_deadline: bool,
    last_command: Option<CommandSample>,
    staged: Option<StagedParams>,
}

impl<C: Can> CanNode<C> {
    /// A node on `can` running `controller` for the bus layout `proto` (no live parameter
    /// changes).
    pub fn new(can: C, controller: Controller, proto: ProtocolConfig) -> Self {
        Self::build(can, controller, proto)
    }
}

impl<C: Can> CanNode<C, true> {
    /// A node that also takes live parameter changes ([`CanNode::stage_params`]).
    pub fn with_live_params(can: C, controller: Controller, proto: ProtocolConfig) -> Self {
        Self::build(can, controller, proto)
    }

    /// Apply `staged` before stepping the first tick at or past `staged.tick16` (the whole set
    /// at once, `Controller::apply_params`: integrators, filters and safety state carried),
    /// then acknowledge with the digest of the set it now runs ([`param_change::ID_PARAM_ACK`],
    /// sent before that tick's command frames). A later call replaces one not yet applied.
    pub fn stage_params(&mut self, staged: StagedParams) {
        self.staged = Some(staged);
    }
}

impl<C: Can, const LIVE_PARAMS: bool> CanNode<C, LIVE_PARAMS> {
    fn build(can: C, controller: Controller, proto: ProtocolConfig) -> Self {
        Self {
            can,
            controller,
            proto,
            assembler: SensorAssembler::new(proto),
            tx: CountedDeque::new(),
            stats: NodeStats::default(),
            stepped_since_deadline: false,
            last_command: None,
            staged: None,
        }
    }

    /// The parameter change waiting for its tick, if any.
    pub fn staged_params(&self) -> Option<&StagedParams> {
        self.staged.as_ref()
    }

    /// Service the bus: receive, step the controller on each completed tick, transmit.
    /// Returns the last command produced by this call.
    pub fn poll(&mut self) -> Option<CommandSample> {
        let sent =
            self.poll_via(|can, assembler| can.receive().map(|frame| assembler.push(&frame)));
        if sent { self.last_command } else { None }
    }

    /// [`CanNode::poll`] on a driver that lends its received frames ([`CanInPlace`]): each
    /// frame is read where the driver holds it instead of being moved out of a `Result`
    /// (the MCU image and the board; the same counters, order and commands). Returns the last
    /// command produced by this call, in place ([`CanNode::last_command`]).
    pub fn poll_in_place(&mut self) -> Option<&CommandSample>
    where
        C: CanInPlace,
    {
        let sent = self.poll_via(|can, assembler| can.receive_with(|frame| assembler.push(frame)));
        if sent {
            self.last_command.as_ref()
        } else {
            None
        }
    }

    /// The body of [`CanNode::poll`], receiving each frame into the assembler through `rx`;
    /// whether a command was sent (it is `last_command`).
    #[inline(always)]
    fn poll_via(
        &mut self,
        mut rx: impl FnMut(&mut C, &mut SensorAssembler) -> nb::Result<(), C::Error>,
    ) -> bool {
        self.flush_tx();
        for _ in 0..RX_BUDGET {
            match rx(&mut self.can, &mut self.assembler) {
                Ok(()) => inc(&mut self.stats.rx_frames),
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => {
                    inc(&mut self.stats.rx_errors);
                    self.stats.last_error = Some(e.kind());
                }
            }
        }
        let mut sent = false;
        // The sample is read in place from the assembler's queue (not copied out).
        while let Some(sample) = self.assembler.peek_ready() {
            inc(&mut self.stats.steps_complete);
            // One test per tick while no change is staged; the rest is out of line.
            let cmd = if LIVE_PARAMS && self.staged.is_some() {
                let tick = sample.tick;
                self.step_staged(tick)
            } else {
                self.controller.step(sample)
            };
            self.assembler.drop_ready();
            self.send(cmd);
            sent = true;
        }
        self.flush_tx();
        sent
    }

    /// The period's deadline: if no command was produced since the previous deadline, close
    /// the current tick and step the controller on what there is (module docs). Returns that
    /// command, or None if a command already went out this period.
    pub fn deadline(&mut self) -> Option<CommandSample> {
        let out = if self.stepped_since_deadline {
            None
        } else {
            let sample = self.assembler.expire();
            inc(&mut self.stats.steps_deadline);
            let nothing_fresh = sample.status == sensor::LINK_DEGRADED;
            self.step(if nothing_fresh { None } else { Some(&sample) });
            self.flush_tx();
            self.last_command
        };
        self.stepped_since_deadline = false;
        out
    }

    /// Close the current period as answered: the next [`CanNode::deadline`] steps the next tick
    /// if it is still incomplete then. For a node whose deadline timer is re-phased to the
    /// received ticks (the STM32G474 board calls it after each `poll` that produced a command);
    /// the fixed-period use (poll + deadline every period) never needs it.
    pub fn close_period(&mut self) {
        self.stepped_since_deadline = false;
    }

    /// The staged change, if `tick` is at or past its tick: applied and acknowledged.
    #[cold]
    #[inline(never)]
    fn apply_staged(&mut self, tick: u32) {
        let Some(st) = self.staged else { return };
        if !param_change::is_due(tick, st.tick16) {
            return;
        }
        self.staged = None;
        self.controller.apply_params(st.params);
        inc(&mut self.stats.params_applied);
        // The plant's tick it applied at (the node's own ticks agree with the plant's only
        // mod 256, `param_change::is_due`).
        let late = param_change::lateness(tick, st.tick16);
        let ack = Ack {
            status: ACK_APPLIED,
            tick16: st.tick16.wrapping_add(u16::from(late)),
            digest: ConfigSet::new(&st.params, &self.proto).digest(),
        };
        if let Some(f) = param_change::encode_ack::<C::Frame>(&ack) {
            self.queue_frame(f);
        }
    }

    /// The ready sample of `tick` stepped after applying the staged change if it is due.
    #[cold]
    #[inline(never)]
    fn step_staged(&mut self, tick: u32) -> CommandSample {
        self.apply_staged(tick);
        let Self {
            assembler,
            controller,
            ..
        } = self;
        match assembler.peek_ready() {
            Some(s) => controller.step(s),
            None => controller.step_missing(),
        }
    }

    /// One frame to the driver, or to the back of the transmit queue (bus order kept).
    fn queue_frame(&mut self, f: C::Frame) {
        if self.tx.is_empty() {
            match self.can.transmit(&f) {
                Ok(replaced) => {
                    inc(&mut self.stats.tx_frames);
                    if let Some(r) = replaced {
                        inc(&mut self.stats.tx_requeued);
                        let _ = self.tx.push_back(r);
                    }
                    return;
                }
                Err(nb::Error::WouldBlock) => {}
                Err(nb::Error::Other(e)) => {
                    inc(&mut self.stats.tx_errors);
                    self.stats.last_error = Some(e.kind());
                    return;
                }
            }
        }
        if self.tx.is_full() {
            let _ = self.tx.pop_front();
            inc(&mut self.stats.tx_dropped);
        }
        let _ = self.tx.push_back(f);
    }

    fn step(&mut self, sample: Option<&SensorSample>) {
        if LIVE_PARAMS && let (Some(s), true) = (sample, self.staged.is_some()) {
            self.apply_staged(s.tick);
        }
        let cmd = match sample {
            Some(s) => self.controller.step(s),
            None => self.controller.step_missing(),
        };
        self.send(cmd);
    }

    /// Encode `cmd` and hand its frames to the driver: straight to `transmit` while nothing is
    /// queued before them (bus order is kept), else to the back of the transmit queue (oldest
    /// dropped and counted when full). `cmd` becomes `last_command` and is encoded from there.
    fn send(&mut self, cmd: CommandSample) {
        self.stepped_since_deadline = true;
        let cmd = self.last_command.insert(cmd);
        let can = &mut self.can;
        let tx = &mut self.tx;
        let stats = &mut self.stats;
        let sent = encode_command_with(&self.proto, cmd, |f: C::Frame| {
            if tx.is_empty() {
                match can.transmit(&f) {
                    Ok(replaced) => {
                        inc(&mut stats.tx_frames);
                        if let Some(r) = replaced {
                            inc(&mut stats.tx_requeued);
                            let _ = tx.push_back(r);
                        }
                        return;
                    }
                    Err(nb::Error::WouldBlock) => {}
                    Err(nb::Error::Other(e)) => {
                        inc(&mut stats.tx_errors);
                        stats.last_error = Some(e.kind());
                        return;
                    }
                }
            }
            if tx.is_full() {
                let _ = tx.pop_front();
                inc(&mut stats.tx_dropped);
            }
            let _ = tx.push_back(f);
        });
        if let Err(EncodeError::FrameRejected { .. } | EncodeError::BadMagnet { .. }) = sent {
            inc(&mut self.stats.encode_errors);
        }
    }

    fn flush_tx(&mut self) {
        // Each frame is tried at most a few times per call; bounded even if the driver keeps
        // evicting frames.
        for _ in 0..2 * TX_QUEUE {
            let Some(front) = self.tx.front() else { break };
            match self.can.transmit(front) {
                Ok(replaced) => {
                    let _ = self.tx.pop_front();
                    inc(&mut self.stats.tx_frames);
                    if let Some(r) = replaced {
                        inc(&mut self.stats.tx_requeued);
                        if self.tx.push_front(r).is_err() {
                            inc(&mut self.stats.tx_dropped);
                        }
                    }
                }
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(e)) => {
                    let _ = self.tx.pop_front();
                    inc(&mut self.stats.tx_errors);
                    self.stats.last_error = Some(e.kind());
                }
            }
        }
    }

    /// Node counters.
    pub fn stats(&self) -> &NodeStats {
        &self.stats
    }

    /// The assembler's link counters (lost, repeated, stale, corrupt frames).
    pub fn link_counters(&self) -> &LinkCounters {
        self.assembler.counters()
    }

    /// The last command produced.
    pub fn last_command(&self) -> Option<&CommandSample> {
        self.last_command.as_ref()
    }

    /// Frames waiting for the driver.
    pub fn tx_pending(&self) -> usize {
        self.tx.len()
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The driver, read-only.
    pub fn can(&self) -> &C {
        &self.can
    }

    /// The driver (e.g. to read its error counters).
    pub fn can_mut(&mut self) -> &mut C {
        &mut self.can
    }

    /// Take the node apart: driver and controller.
    pub fn release(self) -> (C, Controller) {
        (self.can, self.controller)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use embedded_can::Frame;
    use heapless::Vec;
    use maglev_shared::can::{
        BusMode, CommandAssembler, MAX_SENSOR_FRAMES, RawFrame, encode_sensor_sample,
    };
    use maglev_shared::params::ControllerParams;
    use maglev_shared::status::command;
    use std::collections::VecDeque;
    use std::vec::Vec as StdVec;

    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    struct MockError(ErrorKind);
    impl embedded_can::Error for MockError {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    /// A bus: frames to deliver, frames sent, a transmit mailbox that can be "full".
    #[derive(Default)]
    struct MockCan {
        rx: VecDeque<Result<RawFrame, MockError>>,
        sent: StdVec<RawFrame>,
        /// Mailbox slots free; None = unlimited.
        tx_free: Option<usize>,
    }

    impl Can for MockCan {
        type Frame = RawFrame;
        type Error = MockError;
        fn transmit(&mut self, frame: &RawFrame) -> nb::Result<Option<RawFrame>, MockError> {
            match &mut self.tx_free {
                Some(0) => return Err(nb::Error::WouldBlock),
                Some(n) => *n -= 1,
                None => {}
            }
            self.sent.push(*frame);
            Ok(None)
        }
        fn receive(&mut self) -> nb::Result<RawFrame, MockError> {
            match self.rx.pop_front() {
                Some(Ok(f)) => Ok(f),
                Some(Err(e)) => Err(nb::Error::Other(e)),
                None => Err(nb::Error::WouldBlock),
            }
        }
    }

    fn params() -> ControllerParams {
        maglev_scenario::controller_params(&maglev_scenario::ValidScenario::default())
    }

    fn sample(k: usize, tick: u32) -> SensorSample {
        let mut s = SensorSample::zeroed(k as u32);
        s.tick = tick;
        for i in 0..k {
            // Near equilibrium, slightly different per tick and magnet.
            s.gap_m[i] = 0.02 + 1e-5 * ((tick + i as u32) % 7) as f32;
            s.current_a[i] = 25.0 - 0.01 * (i as f32);
        }
        s.accel_mps2 = 0.01;
        s.status = sensor::ACCEL_VALID;
        s
    }

    fn frames_of(proto: &ProtocolConfig, s: &SensorSample) -> Vec<RawFrame, MAX_SENSOR_FRAMES> {
        let mut v = Vec::new();
        encode_sensor_sample(proto, s, &mut v).unwrap();
        v
    }

    fn check_sent_matches(proto: &ProtocolConfig, sent: &[RawFrame], cmds: &[CommandSample]) {
        let mut asm = CommandAssembler::new(*proto);
        let mut assembled = StdVec::new();
        for f in sent {
            asm.push(f);
            while let Some(a) = asm.pop_ready() {
                assembled.push(a);
            }
        }
        assert_eq!(
            assembled.len(),
            cmds.len(),
            "one assembled command per step"
        );
        for (got, want) in assembled.iter().zip(cmds) {
            assert_eq!(got.sample.tick, want.tick);
            assert!(!got.degraded);
            assert_eq!(got.sample.status, want.status & 0x7FFF);
            for k in 0..proto.k() {
                assert!((got.sample.voltage_v[k] - want.voltage_v[k]).abs() <= 0.01 + 1e-4);
            }
            assert!((got.sample.lqr_force_n - want.lqr_force_n).abs() <= 0.05 + 1e-3);
        }
        assert_eq!(asm.counters().corrupt(), 0);
    }

    #[test]
    fn complete_ticks_step_the_controller_and_send_its_commands() {
        for mode in [BusMode::Classic, BusMode::Fd] {
            let p = params();
            let k = p.magnet_count;
            let proto = ProtocolConfig::new(mode, k, true, false).unwrap();
            let mut node = CanNode::new(MockCan::default(), Controller::new(p), proto);
            // Reference: the same frames through an independent assembler and controller.
            let mut ref_asm = SensorAssembler::new(proto);
            let mut ref_ctl = Controller::new(params());
            let mut cmds = StdVec::new();
            for tick in 0..200u32 {
                let frames = frames_of(&proto, &sample(k, tick));
                for f in frames.iter() {
                    node.can_mut().rx.push_back(Ok(*f));
                    ref_asm.push(f);
                }
                let cmd = node.poll().expect("complete tick → command");
                let want = ref_ctl.step(&ref_asm.pop_ready().unwrap());
                assert_eq!(cmd, want, "{mode:?} tick {tick}");
                assert_eq!(node.deadline(), None, "already answered");
                cmds.push(cmd);
            }
            assert_eq!(cmds.last().unwrap().status & command::ANY_FAULT, 0);
            let sent = node.can_mut().sent.clone();
            assert_eq!(sent.len(), 200 * proto.command_frame_lengths().len());
            check_sent_matches(&proto, &sent, &cmds);
            assert_eq!(node.stats().steps_complete, 200);
            assert_eq!(node.stats().steps_deadline, 0);
        }
    }

    #[test]
    fn a_staged_change_applies_whole_at_its_tick_and_is_acknowledged() {
        use maglev_shared::can::param_change::{ParamMessage, decode};
        let p = params();
        let k = p.magnet_count;
        let mut q = p;
        q.kp *= 1.5;
        q.gap_k_gap *= 0.8;
        q.voltage_max_v = 30.0;
        let proto = ProtocolConfig::new(BusMode::Classic, k, true, false).unwrap();
        let mut node = CanNode::with_live_params(MockCan::default(), Controller::new(p), proto);
        let mut reference = Controller::new(p);
        let mut ref_asm = SensorAssembler::new(proto);
        node.stage_params(StagedParams {
            tick16: 50,
            params: q,
        });
        for tick in 0..100u32 {
            if tick == 50 {
                reference.apply_params(q);
            }
            for f in frames_of(&proto, &sample(k, tick)).iter() {
                node.can_mut().rx.push_back(Ok(*f));
                ref_asm.push(f);
            }
            let cmd = node.poll().expect("a command");
            assert_eq!(
                cmd,
                reference.step(&ref_asm.pop_ready().unwrap()),
                "tick {tick}"
            );
            assert_eq!(node.staged_params().is_some(), tick < 50, "tick {tick}");
        }
        assert_eq!(node.controller().params(), &q);
        assert_eq!(node.stats().params_applied, 1);
        let acks: StdVec<_> = node
            .can_mut()
            .sent
            .iter()
            .filter_map(|f| match decode(f) {
                Some(ParamMessage::Ack(a)) => Some(a),
                _ => None,
            })
            .collect();
        assert_eq!(acks.len(), 1);
        assert_eq!((acks[0].status, acks[0].tick16), (ACK_APPLIED, 50));
        assert_eq!(acks[0].digest, ConfigSet::new(&q, &proto).digest());
    }

    #[test]
    fn missing_frames_are_answered_at_the_deadline() {
        let p = params();
        let k = p.magnet_count;
        let proto = ProtocolConfig::new(BusMode::Classic, k, true, false).unwrap();
        let mut node = CanNode::new(MockCan::default(), Controller::new(p), proto);
        for tick in 0..20u32 {
            let frames = frames_of(&proto, &sample(k, tick));
            for (i, f) in frames.iter().enumerate() {
                // Tick 10 loses magnet 1; tick 15 loses everything.
                if (tick == 10 && i == 1) || tick == 15 {
                    continue;
                }
                node.can_mut().rx.push_back(Ok(*f));
            }
            let polled = node.poll();
            let late = node.deadline();
            match tick {
                10 | 15 => {
                    assert!(polled.is_none());
                    let c = late.expect("deadline answers the incomplete tick");
                    assert_eq!(c.tick, tick);
                    assert_ne!(c.status & command::FAULT_STALE, 0);
                    assert_ne!(c.status & command::HOLDING, 0);
                }
                _ => {
                    assert!(late.is_none());
                    let c = polled.unwrap();
                    assert_eq!(c.tick, tick);
                    if tick > 16 {
                        assert_eq!(c.status & command::ANY_FAULT, 0, "recovered");
                    }
                }
            }
        }
        let l = node.link_counters();
        assert_eq!(l.lost, 1 + proto.sensor_frame_lengths().len() as u32);
        assert_eq!(l.lost_ticks, 1);
        assert_eq!(node.stats().steps_deadline, 2);
        assert_eq!(
            node.can_mut().sent.len(),
            20 * proto.command_frame_lengths().len()
        );
    }

    #[test]
    fn tx_backpressure_and_driver_errors_never_panic() {
        let p = params();
        let k = p.magnet_count;
        let proto = ProtocolConfig::new(BusMode::Classic, k, true, false).unwrap();
        let mut can = MockCan {
            tx_free: Some(0),
            ..Default::default()
        };
        can.rx.push_back(Err(MockError(ErrorKind::Overrun)));
        let mut node = CanNode::new(can, Controller::new(p), proto);
        let per_tick = proto.command_frame_lengths().len();
        for tick in 0..3u32 {
            for f in frames_of(&proto, &sample(k, tick)).iter() {
                node.can_mut().rx.push_back(Ok(*f));
            }
            // Garbage in between.
            let junk =
                RawFrame::new(embedded_can::StandardId::new(0x181).unwrap(), &[1, 2, 3]).unwrap();
            node.can_mut().rx.push_back(Ok(junk));
            assert!(node.poll().is_some());
        }
        assert_eq!(node.stats().rx_errors, 1);
        assert_eq!(node.stats().last_error, Some(ErrorKind::Overrun));
        assert_eq!(node.link_counters().bad_length, 3);
        // Mailbox full: nothing sent, queue holds the newest TX_QUEUE frames.
        assert!(node.can_mut().sent.is_empty());
        assert_eq!(node.tx_pending(), TX_QUEUE.min(3 * per_tick));
        assert_eq!(
            node.stats().tx_dropped as usize,
            (3 * per_tick).saturating_sub(TX_QUEUE)
        );
        // The bus frees up: the queue drains in order, the newest tick last.
        node.can_mut().tx_free = None;
        assert!(node.poll().is_none());
        assert_eq!(node.tx_pending(), 0);
        let sent = node.can_mut().sent.clone();
        assert_eq!(sent.len(), TX_QUEUE.min(3 * per_tick));
        assert_eq!(sent.last().unwrap().data()[1], 2, "counter of tick 2");
    }
}
