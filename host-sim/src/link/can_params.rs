//! The plant side of a live parameter change over CAN (`maglev_shared::can::param_change`),
//! shared by `can-loopback` and `can:<iface>`.
//!
//! A change becomes one transfer: a `PARAM_ITEM` per configuration word that differs from the
//! set the controller runs, then the `PARAM_COMMIT` with the tick it applies at and the new
//! set's digest. At most [`FRAMES_PER_TICK_FD`] ([`FRAMES_PER_TICK_CLASSIC`] on classic CAN)
//! of them go out with each tick's sensor frames (the bus carries a tick's sensor and command
//! frames every millisecond); the apply tick is picked so that the commit leaves
//! [`MARGIN_TICKS`] ticks before it. Transfers queue behind each other: the next one starts
//! after the previous one applied. The controller's acknowledgement must name that tick and
//! the new digest, within [`ACK_TICKS`] ticks of it; a rejection, another tick or another
//! digest is [`LinkError::ParamChange`].

use std::collections::VecDeque;

use maglev_shared::can::handshake::ConfigSet;
use maglev_shared::can::param_change::{self, ACK_APPLIED, ParamMessage, TransferFrames, is_param};
use maglev_shared::params::ControllerParams;

use super::LinkError;
use crate::amplifier::BusFrame;

/// Parameter-change frames sent with one tick's sensor frames (at most), CAN FD: two 8-byte
/// frames at 1/5 Mbit/s with BRS take 2 × 56.6 µs, 11 % of the tick (K = 8 with the truth
/// frame: 28.4 % → 39.7 % of the bus; `maglev_shared::can::busload::frame_time_s`).
pub const FRAMES_PER_TICK_FD: usize = 2;
/// The same on classic CAN: one 8-byte frame at 1 Mbit/s takes 135 µs, 13.5 % of the tick
/// (K = 2: 62.5 % → 76 %; two would leave no margin).
pub const FRAMES_PER_TICK_CLASSIC: usize = 1;
/// Ticks between the tick whose frames carry the commit and the tick the change applies at.
pub const MARGIN_TICKS: u64 = 2;
/// Ticks after the apply tick by which the acknowledgement must have arrived.
pub const ACK_TICKS: u64 = 50;

struct Transfer {
    frames: VecDeque<BusFrame>,
    start: u64,
    apply: u64,
    set: ConfigSet,
}

/// The plant side's transfers in flight (see the module docs).
pub struct ParamSender {
    link: String,
    per_tick: usize,
    running: ConfigSet,
    seq: u8,
    queue: VecDeque<Transfer>,
    awaiting: VecDeque<(u64, ConfigSet)>,
    /// Corrupt the next frame handed out (a test of the controller's rejection).
    corrupt_next: bool,
    /// A restarted controller's transfer from → to, all of it with the next tick.
    resync: Option<(ConfigSet, ConfigSet)>,
}

impl ParamSender {
    /// A sender for a controller that runs `running` (the handshake's agreed set) on a CAN FD
    /// (`fd`) or classic bus.
    pub fn new(link: &str, running: ConfigSet, fd: bool) -> Self {
        Self {
            link: link.to_string(),
            per_tick: if fd {
                FRAMES_PER_TICK_FD
            } else {
                FRAMES_PER_TICK_CLASSIC
            },
            running,
            seq: 0,
            queue: VecDeque::new(),
            awaiting: VecDeque::new(),
            corrupt_next: false,
            resync: None,
        }
    }

    /// The set the controller runs once every queued transfer applied.
    pub fn running(&self) -> &ConfigSet {
        &self.running
    }

    /// Whether a transfer is queued, on the wire or unacknowledged.
    pub fn busy(&self) -> bool {
        !(self.queue.is_empty() && self.awaiting.is_empty() && self.resync.is_none())
    }

    /// Queue the change to `params` asked at tick `tick`; returns the tick it applies at.
    pub fn plan(&mut self, params: &ControllerParams, tick: u64) -> u64 {
        let start = self
            .queue
            .back()
            .map(|t| t.apply)
            .or(self.awaiting.back().map(|a| a.0))
            .map_or(tick, |last| tick.max(last + 1));
        let to = self.running.with_params(params);
        let changed = self
            .running
            .words
            .iter()
            .zip(to.words.iter())
            .filter(|(a, b)| a != b)
            .count();
        let ticks = (changed + 1).div_ceil(self.per_tick) as u64;
        let apply = start + ticks - 1 + MARGIN_TICKS;
        let frames: TransferFrames<BusFrame> =
            param_change::transfer(self.seq, &self.running, &to, apply as u16);
        self.seq = self.seq.wrapping_add(1);
        self.running = to;
        self.queue.push_back(Transfer {
            frames: frames.into_iter().collect(),
            start,
            apply,
            set: to,
        });
        apply
    }

    /// Bring a restarted controller (which runs the agreed set again) to `to`, the set its
    /// predecessor ran: every frame of that transfer goes out with the next tick's, applying at
    /// that very tick (the caller lets the controller take the commit before the tick's sensor
    /// frames).
    pub fn resync(&mut self, to: ConfigSet) {
        self.resync = Some((self.running, to));
        self.running = to;
    }

    /// Flip a bit in the next parameter frame sent (its CRC then fails at the controller).
    pub fn corrupt_next_frame(&mut self) {
        self.corrupt_next = true;
    }

    /// The parameter frames to send with the sample of `tick` (before its sensor frames).
    pub fn frames_for(&mut self, tick: u64, out: &mut Vec<BusFrame>) {
        if let Some((from, to)) = self.resync.take() {
            let frames: TransferFrames<BusFrame> =
                param_change::transfer(self.seq, &from, &to, tick as u16);
            self.seq = self.seq.wrapping_add(1);
            self.awaiting.push_back((tick, to));
            out.extend(frames);
        }
        let Some(t) = self.queue.front_mut() else {
            return;
        };
        if t.start > tick {
            return;
        }
        for _ in 0..self.per_tick {
            let Some(mut f) = t.frames.pop_front() else {
                break;
            };
            if std::mem::take(&mut self.corrupt_next)
                && let Some(b) = f.data_mut().get_mut(6)
            {
                *b ^= 0x01;
            }
            out.push(f);
        }
        if t.frames.is_empty()
            && let Some(done) = self.queue.pop_front()
        {
            self.awaiting.push_back((done.apply, done.set));
        }
    }

    fn fail(&self, tick: u64, detail: String) -> LinkError {
        LinkError::ParamChange {
            link: self.link.clone(),
            tick,
            detail,
        }
    }

    /// A frame from the controller: `Ok(true)` if it was a parameter-change frame (consumed),
    /// an error if its acknowledgement does not confirm the oldest transfer awaiting one.
    pub fn on_frame(&mut self, f: &BusFrame) -> Result<bool, LinkError> {
        if !is_param(f) {
            return Ok(false);
        }
        let Some(ParamMessage::Ack(a)) = param_change::decode(f) else {
            // A corrupt acknowledgement: the timeout below reports the missing one.
            return Ok(true);
        };
        let Some((apply, set)) = self.awaiting.pop_front() else {
            return Err(self.fail(
                u64::from(a.tick16),
                "an acknowledgement arrived for no transfer in flight".into(),
            ));
        };
        if a.status != ACK_APPLIED {
            return Err(self.fail(
                apply,
                format!(
                    "the controller rejected the transfer (incomplete or corrupt; it runs \
                     0x{:08X}, nothing changed)",
                    a.digest
                ),
            ));
        }
        if a.tick16 != apply as u16 || a.digest != set.digest() {
            return Err(self.fail(
                apply,
                format!(
                    "the controller applied configuration 0x{:08X} at tick {} (mod 2^16), \
                     expected 0x{:08X} at {}",
                    a.digest,
                    a.tick16,
                    set.digest(),
                    apply as u16
                ),
            ));
        }
        Ok(true)
    }

    /// At the command of `tick`: an error if an acknowledgement is overdue.
    pub fn check(&self, tick: u64) -> Result<(), LinkError> {
        match self.awaiting.front() {
            Some((apply, _)) if tick > apply + ACK_TICKS => Err(self.fail(
                *apply,
                format!("no acknowledgement from the controller by tick {tick}"),
            )),
            _ => Ok(()),
        }
    }
}
