//! Collect one tick's frames into a sample, and count what went wrong on the link.
//!
//! Both assemblers track the tick being assembled; a frame's rolling counter (low 8 bits of its
//! tick) is placed relative to it within −128 … +127 ticks:
//! * **current tick** — accepted, unless its slot was already filled (**repeated**);
//! * **older** — **repeated** if its slot's last accepted frame was from that tick (a
//!   duplicate), else **stale** (a late frame whose tick is already closed);
//! * **newer** — the current tick is closed (emitted if anything of it arrived; its missing
//!   frames count as **lost**; entirely skipped ticks count all their frames as lost) and the
//!   assembler moves on to the frame's tick.
//!
//! A tick is emitted as soon as all expected frames have arrived, or by [`SensorAssembler::expire`]
//! / [`CommandAssembler::expire`] when the caller's deadline passes. Corrupt frames (bad CRC,
//! length or content, unknown identifier, extended or remote frame) are counted and dropped.
//! Missing values are replaced by the last good ones. Nothing here can panic on any input.
//!
//! The reconstructed tick starts from the first accepted frame's counter (tick ≡ counter mod
//! 256, at or after the assembler's tick); after an outage longer than 127 ticks it may differ
//! from the sender's by a multiple of 256.

use heapless::Deque;

use super::frames::{
    self, Direction, FdSensorHeader, FrameKind, Message, STATUS_ENCODE_SATURATED, SimTruth,
};
use super::{BusMode, DecodeError, ProtocolConfig, decode};
use crate::status::sensor;
use crate::{CommandSample, MAX_MAGNETS, SensorSample};
use embedded_can::{Frame, Id};

/// Link statistics of one assembler (all counts since creation, wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Frames accepted into a tick.
    pub accepted: u32,
    /// Expected frames that had not arrived when their tick was closed.
    pub lost: u32,
    /// Ticks closed with none of their frames.
    pub lost_ticks: u32,
    /// Duplicates of a frame already accepted.
    pub repeated: u32,
    /// Late frames of an already closed tick.
    pub stale: u32,
    /// Frames with a wrong checksum.
    pub bad_crc: u32,
    /// Frames with a wrong length for their identifier.
    pub bad_length: u32,
    /// Frames with an identifier outside the protocol or not expected in this configuration
    /// (incl. extended and remote frames).
    pub unknown_id: u32,
    /// Frames with an impossible field (e.g. another magnet count).
    pub bad_content: u32,
    /// Valid frames of the other direction, and on the amplifier side the controller's status
    /// frames (diagnostics, not part of a tick) — all ignored.
    pub foreign: u32,
    /// Accepted frames whose sender flagged a saturated value.
    pub saturated: u32,
    /// Ticks emitted with every expected frame.
    pub ticks_complete: u32,
    /// Ticks emitted with some expected frame missing.
    pub ticks_degraded: u32,
    /// Emitted samples dropped because the caller did not take them.
    pub overrun: u32,
}

impl LinkCounters {
    /// All frames rejected as corrupt (bad CRC, length, content, unknown id).
    pub fn corrupt(&self) -> u32 {
        self.bad_crc
            .wrapping_add(self.bad_length)
            .wrapping_add(self.unknown_id)
            .wrapping_add(self.bad_content)
    }

    fn count_error(&mut self, e: DecodeError) {
        let c = match e {
            DecodeError::UnknownId { .. } => &mut self.unknown_id,
            DecodeError::BadLength { .. } => &mut self.bad_length,
            DecodeError::BadCrc { .. } => &mut self.bad_crc,
            DecodeError::BadContent { .. } => &mut self.bad_content,
        };
        *c = c.wrapping_add(1);
    }
}

fn inc(c: &mut u32) {
    *c = c.wrapping_add(1);
}

fn add(c: &mut u32, n: u32) {
    *c = c.wrapping_add(n);
}

/// Where a frame lies relative to the tick being assembled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    Current,
    Repeated,
    Stale,
    Ahead(u32),
}

/// A frame whose counter is more than this many ticks ahead of the open tick is outside the
/// receive window: with an 8-bit counter a replayed frame more than 128 ticks old would
/// otherwise read as a frame from the future and make the assembler jump (and the peer wait).
/// Real gaps are smaller: during an outage the deadline path (`expire`) keeps the open tick
/// moving with the sender's clock.
pub const MAX_AHEAD_TICKS: u32 = 32;

/// Consecutive ticks of consistent out-of-window frames after which the assembler resyncs to
/// them (a sender that restarted or jumped): one replayed frame never moves it.
pub const RESYNC_TICKS: u32 = 3;

/// Tick bookkeeping shared by both assemblers: up to 16 frame slots per tick.
#[derive(Clone, Copy, Debug)]
struct TickTracker {
    synced: bool,
    tick: u32,
    expected: u16,
    received: u16,
    last_tick: [u32; 16],
    last_valid: u16,
    /// The tick that out-of-window frames point at, and how many in a row did.
    resync_tick: u32,
    resync_frames: u32,
}

impl TickTracker {
    fn new(expected: u16) -> Self {
        Self {
            synced: false,
            tick: 0,
            expected,
            received: 0,
            last_tick: [0; 16],
            last_valid: 0,
            resync_tick: 0,
            resync_frames: 0,
        }
    }

    #[inline(always)]
    fn classify(&mut self, slot: usize, counter: u8) -> Verdict {
        let bit = 1u16 << (slot & 15);
        if !self.synced {
            self.synced = true;
            let fwd = counter.wrapping_sub(self.tick as u8) as u32;
            if fwd != 0 && self.received == 0 {
                self.tick = self.tick.wrapping_add(fwd);
            }
        }
        let delta = counter.wrapping_sub(self.tick as u8) as i8;
        if delta == 0 {
            if self.received & bit != 0 {
                Verdict::Repeated
            } else {
                Verdict::Current
            }
        } else if delta > 0 && delta as u32 <= MAX_AHEAD_TICKS {
            self.resync_frames = 0;
            Verdict::Ahead(delta as u32)
        } else if delta > 0 {
            // Outside the window: stale unless RESYNC_TICKS ticks' worth of frames agree on
            // where the sender is (the same or the next tick as the previous out-of-window frame).
            let target = self.tick.wrapping_add(delta as u32);
            let consistent = self.resync_frames > 0 && target.wrapping_sub(self.resync_tick) <= 1;
            self.resync_frames = if consistent {
                self.resync_frames.saturating_add(1)
            } else {
                1
            };
            self.resync_tick = target;
            let needed = RESYNC_TICKS * self.expected.count_ones().max(1);
            if self.resync_frames >= needed {
                self.resync_frames = 0;
                Verdict::Ahead(delta as u32)
            } else {
                Verdict::Stale
            }
        } else {
            let t = self.tick.wrapping_sub(delta.unsigned_abs() as u32);
            let last = self.last_tick.get(slot).copied().unwrap_or(u32::MAX);
            if self.last_valid & bit != 0 && last == t {
                Verdict::Repeated
            } else {
                Verdict::Stale
            }
        }
    }

    /// Count what a jump of `n` ticks ahead lost: the frames still missing from the open tick,
    /// every frame of the `n − 1` ticks skipped entirely, and those ticks (plus the open one if
    /// nothing of it arrived). Returns whether the open tick had frames (so it must be emitted).
    fn count_skip(&self, counters: &mut LinkCounters, n: u32) -> bool {
        let partial = self.received != 0;
        add(&mut counters.lost, self.missing());
        add(
            &mut counters.lost,
            self.expected.count_ones().wrapping_mul(n - 1),
        );
        add(&mut counters.lost_ticks, n - 1 + u32::from(!partial));
        partial
    }

    fn accept(&mut self, slot: usize) {
        let bit = 1u16 << (slot & 15);
        self.received |= bit;
        self.last_valid |= bit;
        if let Some(t) = self.last_tick.get_mut(slot) {
            *t = self.tick;
        }
    }

    fn complete(&self) -> bool {
        self.received & self.expected == self.expected
    }

    fn missing(&self) -> u32 {
        (self.expected & !self.received).count_ones()
    }

    fn advance(&mut self, n: u32) {
        self.tick = self.tick.wrapping_add(n);
        self.received = 0;
    }
}

const SLOT_ACCEL: usize = MAX_MAGNETS;
const SLOT_TRUTH: usize = MAX_MAGNETS + 1;
const SLOT_FD_SENSOR: usize = MAX_MAGNETS + 2;
const SLOT_ACCEL_FRONT: usize = MAX_MAGNETS + 3;

/// Controller side: collects magnet, accelerometer and truth frames (or the FD sensor frame)
/// into one [`SensorSample`] per tick, setting [`sensor::MAGNET_VALID_SHIFT`]` + k`,
/// [`sensor::ACCEL_VALID`], [`sensor::ACCEL_FRONT_VALID`], [`sensor::TRUTH_VALID`] for what
/// arrived fresh and
/// [`sensor::LINK_DEGRADED`] when an expected frame of the tick is missing.
#[derive(Clone, Debug)]
pub struct SensorAssembler {
    cfg: ProtocolConfig,
    tracker: TickTracker,
    last: SensorSample,
    fresh: u32,
    counters: LinkCounters,
    /// Emitted samples not yet taken, oldest first, except the newest (see `last_ready`).
    ready: Deque<SensorSample, READY>,
    /// `last` itself (stamped with tick, magnet count and status by `emit`) is the newest
    /// emitted sample not yet taken: the common case — one complete tick, taken before the next
    /// frame — never copies the sample. It is spilled into `ready` before `last` changes.
    last_ready: bool,
}

/// Emitted samples held for the caller (older ones are dropped and counted as overrun).
const READY: usize = 4;

impl SensorAssembler {
    /// An assembler for `cfg`, waiting for the first frame.
    pub fn new(cfg: ProtocolConfig) -> Self {
        let k = cfg.k();
        let mut expected: u16 = match cfg.mode {
            BusMode::Classic => {
                let mut m = (1u16 << k) - 1;
                if cfg.accel_node {
                    m |= 1 << SLOT_ACCEL | 1 << SLOT_ACCEL_FRONT;
                }
                m
            }
            BusMode::Fd => 1 << SLOT_FD_SENSOR,
        };
        if cfg.sim_truth {
            expected |= 1 << SLOT_TRUTH;
        }
        Self {
            cfg,
            tracker: TickTracker::new(expected),
            last: SensorSample::zeroed(k as u32),
            fresh: 0,
            counters: LinkCounters::default(),
            ready: Deque::new(),
            last_ready: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// Link statistics so far.
    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    /// The tick currently being assembled.
    pub fn current_tick(&self) -> u32 {
        self.tracker.tick
    }

    /// Feed one received frame (any frame on the bus).
    pub fn push<F: Frame>(&mut self, frame: &F) {
        // On an FD bus the one frame of every tick is checked and read straight into `last`
        // (no decoded copy of it); the same checks, counters and order as the general path.
        // So is the simulation truth frame where it is expected.
        if let (Id::Standard(id), false) = (frame.id(), frame.is_remote_frame()) {
            match id.as_raw() {
                frames::ID_FD_SENSOR if self.cfg.mode == BusMode::Fd => {
                    return self.push_fd_sensor(frame.data());
                }
                frames::ID_SIM_TRUTH if self.cfg.sim_truth => {
                    return self.push_sim_truth(frame.data());
                }
                _ => {}
            }
        }
        self.push_decoded(frame);
    }

    /// Any frame but those [`SensorAssembler::push`] reads in place: decoded, then placed.
    #[inline(never)]
    fn push_decoded<F: Frame>(&mut self, frame: &F) {
        // Borrowed, not moved out of the `Result`: one copy of the decoded message less.
        let decoded = decode(frame);
        let d = match &decoded {
            Ok(d) => d,
            Err(e) => {
                self.counters.count_error(*e);
                return;
            }
        };
        if d.kind.direction() == Direction::Command {
            inc(&mut self.counters.foreign);
            return;
        }
        let k = self.cfg.k();
        let slot = match (self.cfg.mode, d.kind) {
            (BusMode::Classic, FrameKind::MagnetSensor(m)) if (m as usize) < k => m as usize,
            (BusMode::Classic, FrameKind::Accel) if self.cfg.accel_node => SLOT_ACCEL,
            (BusMode::Classic, FrameKind::AccelFront) if self.cfg.accel_node => SLOT_ACCEL_FRONT,
            (_, FrameKind::SimTruth) if self.cfg.sim_truth => SLOT_TRUTH,
            // (BusMode::Fd, FrameKind::FdSensor) took the path above.
            _ => {
                inc(&mut self.counters.unknown_id);
                return;
            }
        };
        if self.admit(slot, d.counter) {
            self.apply(&d.message);
            self.close_if_complete();
        }
    }

    /// The FD sensor frame's payload `p` (FD bus): checked ([`frames::check_fd_sensor`]), placed
    /// in its tick, and its header and magnets read into `last`.
    #[inline(always)]
    fn push_fd_sensor(&mut self, p: &[u8]) {
        let (counter, k) = match frames::check_fd_sensor(p) {
            Ok(v) => v,
            Err(e) => return self.counters.count_error(e),
        };
        if k != self.cfg.k() {
            return inc(&mut self.counters.bad_content);
        }
        if !self.admit(SLOT_FD_SENSOR, counter) {
            return;
        }
        self.spill();
        let s = &mut self.last;
        let h = FdSensorHeader::read(p);
        let dst = s.gap_m.iter_mut().zip(s.current_a.iter_mut());
        for ((g, c), (fg, fc)) in dst.zip(frames::fd_sensor_magnets(p, k)) {
            *g = fg;
            *c = fc;
        }
        // k ≤ MAX_MAGNETS (checked): bits MAGNET_VALID_SHIFT .. + k.
        self.fresh |= ((1u32 << k) - 1) << sensor::MAGNET_VALID_SHIFT;
        if h.accel_flags & frames::FLAG_ACCEL_VALID != 0 {
            s.accel_mps2 = h.accel_mps2;
            self.fresh |= sensor::ACCEL_VALID;
        }
        if h.accel_front_flags & frames::FLAG_ACCEL_VALID != 0 {
            s.accel_front_mps2 = h.accel_front_mps2;
            self.fresh |= sensor::ACCEL_FRONT_VALID;
        }
        if h.saturated_mask != 0
            || (h.accel_flags | h.accel_front_flags) & frames::FLAG_ACCEL_SATURATED != 0
        {
            inc(&mut self.counters.saturated);
        }
        self.close_if_complete();
    }

    /// The simulation truth frame's payload `p` (expected on this bus): checked
    /// ([`frames::check_fixed`]), placed in its tick and applied as [`Message::SimTruth`].
    #[inline(always)]
    fn push_sim_truth(&mut self, p: &[u8]) {
        let id = frames::ID_SIM_TRUTH;
        let counter = match frames::check_fixed(id, frames::LEN_SIM_TRUTH, p) {
            Ok(c) => c,
            Err(e) => return self.counters.count_error(e),
        };
        if self.admit(SLOT_TRUTH, counter) {
            self.spill();
            let t = SimTruth::decode(p);
            // The Invalid marker (NaN) means "no truth this tick".
            if t.disp_m.is_finite() && t.vel_mps.is_finite() {
                self.last.truth_disp_m = t.disp_m;
                self.last.truth_vel_mps = t.vel_mps;
                self.fresh |= sensor::TRUTH_VALID;
            }
            self.close_if_complete();
        }
    }

    /// Place a frame of `slot` with rolling counter `counter` in its tick (module doc): false if
    /// it is repeated or stale (counted), else accepted (a tick ahead closes the open one first).
    #[inline(always)]
    fn admit(&mut self, slot: usize, counter: u8) -> bool {
        match self.tracker.classify(slot, counter) {
            Verdict::Repeated => {
                inc(&mut self.counters.repeated);
                return false;
            }
            Verdict::Stale => {
                inc(&mut self.counters.stale);
                return false;
            }
            Verdict::Ahead(n) => {
                if self.tracker.count_skip(&mut self.counters, n) {
                    self.emit();
                }
                self.tracker.advance(n);
                self.fresh = 0;
            }
            Verdict::Current => {}
        }
        self.tracker.accept(slot);
        inc(&mut self.counters.accepted);
        true
    }

    /// Emit the open tick if all its frames are in, and move on.
    #[inline(always)]
    fn close_if_complete(&mut self) {
        if self.tracker.complete() {
            self.emit();
            self.tracker.advance(1);
            self.fresh = 0;
        }
    }

    /// Move a pending `last` into the queue before `last` changes.
    #[inline]
    fn spill(&mut self) {
        if self.last_ready {
            self.last_ready = false;
            let _ = self.ready.push_back(self.last);
        }
    }

    fn apply(&mut self, m: &Message) {
        self.spill();
        let s = &mut self.last;
        match m {
            Message::MagnetSensor(ms) => {
                let i = ms.magnet as usize;
                if let (Some(g), Some(c)) = (s.gap_m.get_mut(i), s.current_a.get_mut(i)) {
                    *g = ms.gap_m;
                    *c = ms.current_a;
                    self.fresh |= 1 << (sensor::MAGNET_VALID_SHIFT + i as u32);
                }
                if ms.flags & (frames::FLAG_GAP_SATURATED | frames::FLAG_CURRENT_SATURATED) != 0 {
                    inc(&mut self.counters.saturated);
                }
            }
            Message::Accel(a) => {
                if a.valid {
                    s.accel_mps2 = a.accel_mps2;
                    self.fresh |= sensor::ACCEL_VALID;
                }
                if a.flags & frames::FLAG_ACCEL_SATURATED != 0 {
                    inc(&mut self.counters.saturated);
                }
            }
            Message::AccelFront(a) => {
                if a.valid {
                    s.accel_front_mps2 = a.accel_mps2;
                    self.fresh |= sensor::ACCEL_FRONT_VALID;
                }
                if a.flags & frames::FLAG_ACCEL_SATURATED != 0 {
                    inc(&mut self.counters.saturated);
                }
            }
            // The Invalid marker (NaN) means "no truth this tick".
            Message::SimTruth(t) if t.disp_m.is_finite() && t.vel_mps.is_finite() => {
                s.truth_disp_m = t.disp_m;
                s.truth_vel_mps = t.vel_mps;
                self.fresh |= sensor::TRUTH_VALID;
            }
            // An FD sensor frame is read in place (`push_fd_sensor`).
            _ => {}
        }
    }

    #[inline]
    fn emit(&mut self) {
        let mut status = self.fresh;
        if self.tracker.complete() {
            inc(&mut self.counters.ticks_complete);
        } else {
            status |= sensor::LINK_DEGRADED;
            inc(&mut self.counters.ticks_degraded);
        }
        // Nothing pending (the normal tick: the previous sample was taken) needs no queue work.
        if self.last_ready || !self.ready.is_empty() {
            if self.ready.len() + usize::from(self.last_ready) >= READY {
                if self.ready.pop_front().is_none() {
                    self.last_ready = false;
                }
                inc(&mut self.counters.overrun);
            }
            self.spill();
        }
        // `last` becomes the emitted sample (its tick and status fields are not otherwise used;
        // its magnet count is K from `new` on); nothing is copied until it has to be (`spill`).
        self.last.tick = self.tracker.tick;
        self.last.status = status;
        self.last_ready = true;
    }

    /// The caller's deadline for the current tick has passed: close it (missing frames count as
    /// lost), emit it with the last good values and [`sensor::LINK_DEGRADED`] set, and move on
    /// to the next tick. Returns the emitted sample (also taken off the ready queue).
    pub fn expire(&mut self) -> SensorSample {
        let missing = self.tracker.missing();
        add(&mut self.counters.lost, missing);
        if self.tracker.received == 0 {
            inc(&mut self.counters.lost_ticks);
        }
        self.emit();
        self.tracker.advance(1);
        self.fresh = 0;
        // The sample just emitted is `last`; older undelivered ones stay queued.
        self.last_ready = false;
        self.last
    }

    /// Take the oldest emitted sample, if any.
    pub fn pop_ready(&mut self) -> Option<SensorSample> {
        match self.ready.pop_front() {
            Some(s) => Some(s),
            None if self.last_ready => {
                self.last_ready = false;
                Some(self.last)
            }
            None => None,
        }
    }

    /// The oldest emitted sample, if any, without copying it out; [`SensorAssembler::drop_ready`]
    /// then discards it. Same order as [`SensorAssembler::pop_ready`], which it replaces on
    /// the MCU's control tick (a 96-byte sample is not moved through the queue).
    #[inline]
    pub fn peek_ready(&self) -> Option<&SensorSample> {
        match self.ready.front() {
            Some(s) => Some(s),
            None if self.last_ready => Some(&self.last),
            None => None,
        }
    }

    /// Discard the oldest emitted sample (the one [`SensorAssembler::peek_ready`] shows).
    #[inline]
    pub fn drop_ready(&mut self) {
        if self.ready.pop_front().is_none() {
            self.last_ready = false;
        }
    }
}

const SLOT_STATUS: usize = 0;
const SLOT_VOLTAGE0: usize = 1;
const SLOT_FD_COMMAND: usize = 4;

/// One tick's command as the amplifiers see it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssembledCommand {
    /// The command; missing values are the last good ones. `status` carries the wire status
    /// bits 0–14.
    pub sample: CommandSample,
    /// Bit k: magnet k's voltage is fresh this tick.
    pub voltage_fresh_mask: u8,
    /// The force and status are fresh this tick.
    pub status_fresh: bool,
    /// The sender flagged a saturated value ([`STATUS_ENCODE_SATURATED`]).
    pub encode_saturated: bool,
    /// Some expected frame of this tick is missing.
    pub degraded: bool,
}

/// Amplifier side: collects the command status and voltage frames (or the FD command frame)
/// into one [`CommandSample`] per tick.
#[derive(Clone, Debug)]
pub struct CommandAssembler {
    cfg: ProtocolConfig,
    tracker: TickTracker,
    last: CommandSample,
    fresh_v: u8,
    fresh_s: bool,
    sat: bool,
    counters: LinkCounters,
    ready: Deque<AssembledCommand, 4>,
}

impl CommandAssembler {
    /// An assembler for `cfg`, waiting for the first frame.
    pub fn new(cfg: ProtocolConfig) -> Self {
        let k = cfg.k();
        let expected = match cfg.mode {
            BusMode::Classic => {
                let groups = k.div_ceil(frames::VOLTAGES_PER_FRAME);
                (1u16 << SLOT_STATUS) | (((1u16 << groups) - 1) << SLOT_VOLTAGE0)
            }
            BusMode::Fd => 1 << SLOT_FD_COMMAND,
        };
        Self {
            cfg,
            tracker: TickTracker::new(expected),
            last: CommandSample::zeroed(k as u32),
            fresh_v: 0,
            fresh_s: false,
            sat: false,
            counters: LinkCounters::default(),
            ready: Deque::new(),
        }
    }

    /// Link statistics so far.
    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    /// The tick currently being assembled.
    pub fn current_tick(&self) -> u32 {
        self.tracker.tick
    }

    /// Feed one received frame (any frame on the bus).
    pub fn push<F: Frame>(&mut self, frame: &F) {
        let d = match decode(frame) {
            Ok(d) => d,
            Err(e) => {
                self.counters.count_error(e);
                return;
            }
        };
        if d.kind.direction() == Direction::Sensor {
            inc(&mut self.counters.foreign);
            return;
        }
        let k = self.cfg.k();
        let slot = match (self.cfg.mode, &d.message) {
            (_, Message::ControllerStatus(_)) => {
                inc(&mut self.counters.foreign);
                return;
            }
            (BusMode::Classic, Message::CommandStatus(_)) => SLOT_STATUS,
            (BusMode::Classic, Message::CommandVoltages(v))
                if (v.group as usize) < k.div_ceil(frames::VOLTAGES_PER_FRAME) =>
            {
                let want = frames::voltage_frame_len(v.group as usize, k).unwrap_or(0);
                if 2 + 2 * v.count as usize != want {
                    inc(&mut self.counters.bad_length);
                    return;
                }
                SLOT_VOLTAGE0 + v.group as usize
            }
            (BusMode::Fd, Message::FdCommand(c)) => {
                if c.magnet_count as usize != k {
                    inc(&mut self.counters.bad_content);
                    return;
                }
                SLOT_FD_COMMAND
            }
            _ => {
                inc(&mut self.counters.unknown_id);
                return;
            }
        };
        match self.tracker.classify(slot, d.counter) {
            Verdict::Repeated => return inc(&mut self.counters.repeated),
            Verdict::Stale => return inc(&mut self.counters.stale),
            Verdict::Ahead(n) => {
                if self.tracker.count_skip(&mut self.counters, n) {
                    self.emit();
                }
                self.tracker.advance(n);
                self.reset_fresh();
            }
            Verdict::Current => {}
        }
        self.tracker.accept(slot);
        inc(&mut self.counters.accepted);
        self.apply(&d.message);
        if self.tracker.complete() {
            self.emit();
            self.tracker.advance(1);
            self.reset_fresh();
        }
    }

    fn reset_fresh(&mut self) {
        self.fresh_v = 0;
        self.fresh_s = false;
        self.sat = false;
    }

    fn apply(&mut self, m: &Message) {
        let c = &mut self.last;
        match m {
            Message::CommandStatus(s) => {
                c.lqr_force_n = s.lqr_force_n;
                c.status = u32::from(s.status & !STATUS_ENCODE_SATURATED);
                self.sat |= s.status & STATUS_ENCODE_SATURATED != 0;
                self.fresh_s = true;
            }
            Message::CommandVoltages(v) => {
                let base = v.group as usize * frames::VOLTAGES_PER_FRAME;
                let n = (v.count as usize).min(frames::VOLTAGES_PER_FRAME);
                for (i, src) in v.voltage_v.iter().enumerate().take(n) {
                    if let Some(dst) = c.voltage_v.get_mut(base + i) {
                        *dst = *src;
                        self.fresh_v |= 1 << (base + i);
                    }
                }
            }
            Message::FdCommand(f) => {
                let k = (f.magnet_count as usize).min(MAX_MAGNETS);
                for (dst, src) in c.voltage_v.iter_mut().zip(f.voltage_v.iter()).take(k) {
                    *dst = *src;
                }
                self.fresh_v = ((1u16 << k) - 1) as u8;
                c.lqr_force_n = f.lqr_force_n;
                c.status = u32::from(f.status & !STATUS_ENCODE_SATURATED);
                self.sat = f.status & STATUS_ENCODE_SATURATED != 0;
                self.fresh_s = true;
            }
            _ => {}
        }
        if self.sat {
            inc(&mut self.counters.saturated);
        }
    }

    fn emit(&mut self) {
        let mut sample = self.last;
        sample.tick = self.tracker.tick;
        sample.magnet_count = self.cfg.k() as u32;
        let degraded = !self.tracker.complete();
        if degraded {
            inc(&mut self.counters.ticks_degraded);
        } else {
            inc(&mut self.counters.ticks_complete);
        }
        if self.ready.is_full() {
            let _ = self.ready.pop_front();
            inc(&mut self.counters.overrun);
        }
        let _ = self.ready.push_back(AssembledCommand {
            sample,
            voltage_fresh_mask: self.fresh_v,
            status_fresh: self.fresh_s,
            encode_saturated: self.sat,
            degraded,
        });
    }

    /// The deadline for the current tick has passed: close and emit it (degraded), move on.
    pub fn expire(&mut self) -> AssembledCommand {
        add(&mut self.counters.lost, self.tracker.missing());
        if self.tracker.received == 0 {
            inc(&mut self.counters.lost_ticks);
        }
        self.emit();
        self.tracker.advance(1);
        self.reset_fresh();
        self.ready.pop_back().unwrap_or(AssembledCommand {
            sample: self.last,
            voltage_fresh_mask: 0,
            status_fresh: false,
            encode_saturated: false,
            degraded: true,
        })
    }

    /// Take the oldest emitted command, if any.
    pub fn pop_ready(&mut self) -> Option<AssembledCommand> {
        self.ready.pop_front()
    }
}
