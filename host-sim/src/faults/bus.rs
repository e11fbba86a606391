//! Faults on the `can-loopback` bus: frames lost, bit-flipped, held back, foreign frames
//! added by a babbling node, or the bus off (no frame crosses) for a while. Each seeded process draws from its own generator, so adding one
//! kind to a scenario does not change the draws of another (and a scenario with only
//! `can_frame_loss` draws exactly as before these kinds existed).

use std::collections::VecDeque;

use embedded_can::{Frame, StandardId};
use maglev_shared::can::FrameKind;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Fault, FaultPlan, Scheduled};
use crate::amplifier::BusFrame;

/// Mixed into the scenario seed for the frame-loss draws.
const LOSS_SALT: u64 = 0xca4_1055;
/// … for the bit-flip draws.
const FLIP_SALT: u64 = 0xb17_f11b;
/// … for the babbling node.
const BABBLE_SALT: u64 = 0xbab_b1e5;

/// Identifiers the babbling node uses: a block no node of the protocol owns (checked by
/// [`FrameKind::from_id`]; the handshake lives at 0x700..=0x703).
const BABBLE_IDS: core::ops::Range<u16> = 0x600..0x700;

/// Seeded random loss of CAN frames (deterministic for a scenario: the draws follow the order
/// the frames cross the bus).
#[derive(Clone, Debug)]
pub struct FrameLoss {
    windows: Vec<(Scheduled, f64)>,
    rng: ChaCha8Rng,
    /// Frames dropped so far.
    pub lost: u64,
}

impl FrameLoss {
    /// The loss process of `plan`, if it loses frames.
    pub fn new(plan: &FaultPlan) -> Option<Self> {
        let windows = rate_windows(plan, |f| match f {
            Fault::CanFrameLoss { rate } => Some(rate),
            _ => None,
        });
        (!windows.is_empty()).then(|| Self {
            windows,
            rng: ChaCha8Rng::seed_from_u64(plan.seed ^ LOSS_SALT),
            lost: 0,
        })
    }

    /// Whether the next frame crossing the bus on `tick` is lost.
    pub fn drops(&mut self, tick: u32) -> bool {
        let lost = draw(&self.windows, &mut self.rng, tick);
        self.lost += u64::from(lost);
        lost
    }
}

/// The windows of one rate-driven kind, with their rates (rate 0 windows left out).
fn rate_windows(plan: &FaultPlan, rate_of: impl Fn(Fault) -> Option<f64>) -> Vec<(Scheduled, f64)> {
    plan.faults
        .iter()
        .filter_map(|f| rate_of(f.fault).filter(|r| *r > 0.0).map(|r| (*f, r)))
        .collect()
}

/// One Bernoulli draw at the combined rate of the windows active on `tick` (no draw when
/// none is active, so the sequence only advances inside the windows).
fn draw(windows: &[(Scheduled, f64)], rng: &mut ChaCha8Rng, tick: u32) -> bool {
    let rate = windows
        .iter()
        .filter(|(w, _)| w.active(tick))
        .fold(0.0f64, |p, (_, r)| 1.0 - (1.0 - p) * (1.0 - r));
    rate > 0.0 && rng.random::<f64>() < rate
}

/// What the bus does with one transmitted frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BusVerdict {
    /// Lost on the wire (no receiver gets it).
    Lost,
    /// Held back; [`BusFaults::release`] hands it over later.
    Held,
    /// Delivered now, possibly altered, after the foreign frames (if any).
    Deliver {
        /// The frame as it arrives.
        frame: BusFrame,
        /// A babbling node's frame that arrives just before it.
        foreign: Option<BusFrame>,
    },
}

/// Counters of what the bus faults did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusFaultCounts {
    /// Frames lost.
    pub lost: u64,
    /// Frames with a flipped bit.
    pub flipped: u64,
    /// Frames held back.
    pub delayed: u64,
    /// Foreign frames added.
    pub babbled: u64,
    /// Frames not sent because the bus was off.
    pub bus_off_frames: u64,
    /// Ticks the bus was off (what a CAN controller reports as bus-off / error counters).
    pub bus_off_ticks: u64,
}

/// Every fault a plan puts on a CAN bus, for frames of one direction or the other (`D` names
/// the receiving end of a held frame).
#[derive(Clone, Debug)]
pub struct BusFaults<D> {
    loss: Option<FrameLoss>,
    flips: Vec<(Scheduled, f64)>,
    flip_rng: ChaCha8Rng,
    babble: Vec<(Scheduled, f64)>,
    babble_rng: ChaCha8Rng,
    delays: Vec<(Scheduled, u32)>,
    bus_off: Vec<Scheduled>,
    held: VecDeque<(u32, D, BusFrame)>,
    tick: u32,
    /// What the faults did so far.
    pub counts: BusFaultCounts,
}

impl<D: Copy> BusFaults<D> {
    /// The bus faults of `plan`, if it has any.
    pub fn new(plan: &FaultPlan) -> Option<Self> {
        let loss = FrameLoss::new(plan);
        let flips = rate_windows(plan, |f| match f {
            Fault::CanBitFlip { rate } => Some(rate),
            _ => None,
        });
        let babble = rate_windows(plan, |f| match f {
            Fault::CanBabble { rate } => Some(rate),
            _ => None,
        });
        let delays: Vec<(Scheduled, u32)> = plan
            .faults
            .iter()
            .filter_map(|f| match f.fault {
                Fault::CanDelay { ticks } if ticks > 0 => Some((*f, ticks)),
                _ => None,
            })
            .collect();
        let bus_off: Vec<Scheduled> = plan
            .faults
            .iter()
            .filter(|f| matches!(f.fault, Fault::CanBusOff))
            .copied()
            .collect();
        let any = loss.is_some()
            || !flips.is_empty()
            || !babble.is_empty()
            || !delays.is_empty()
            || !bus_off.is_empty();
        any.then(|| Self {
            loss,
            flips,
            flip_rng: ChaCha8Rng::seed_from_u64(plan.seed ^ FLIP_SALT),
            babble,
            babble_rng: ChaCha8Rng::seed_from_u64(plan.seed ^ BABBLE_SALT),
            delays,
            bus_off,
            held: VecDeque::new(),
            tick: 0,
            counts: BusFaultCounts::default(),
        })
    }

    /// The tick whose frames follow (a tick of a `can_bus_off` window is counted).
    pub fn set_tick(&mut self, tick: u32) {
        self.tick = tick;
        self.counts.bus_off_ticks += u64::from(self.is_bus_off());
    }

    /// Whether the bus is off on the current tick.
    pub fn is_bus_off(&self) -> bool {
        self.bus_off.iter().any(|w| w.active(self.tick))
    }

    /// The held frames due by the current tick, oldest first, with their receiving end.
    pub fn release(&mut self) -> Vec<(D, BusFrame)> {
        let mut out = Vec::new();
        while self
            .held
            .front()
            .is_some_and(|(due, _, _)| *due <= self.tick)
        {
            if let Some((_, to, f)) = self.held.pop_front() {
                out.push((to, f));
            }
        }
        out
    }

    /// What happens to `frame`, transmitted towards `to` on the current tick. The loss draw
    /// comes first (and is the only draw of a loss-only plan).
    pub fn on_frame(&mut self, to: D, frame: &BusFrame) -> BusVerdict {
        let tick = self.tick;
        if self.is_bus_off() {
            self.counts.bus_off_frames += 1;
            return BusVerdict::Lost;
        }
        if let Some(loss) = self.loss.as_mut()
            && loss.drops(tick)
        {
            self.counts.lost += 1;
            return BusVerdict::Lost;
        }
        let mut frame = frame.clone();
        if draw(&self.flips, &mut self.flip_rng, tick) {
            self.flip_bit(&mut frame);
        }
        let foreign = draw(&self.babble, &mut self.babble_rng, tick).then(|| self.foreign_frame());
        if let Some(ticks) = self.delay(tick) {
            self.counts.delayed += 1;
            self.held.push_back((tick.saturating_add(ticks), to, frame));
            return BusVerdict::Held;
        }
        BusVerdict::Deliver { frame, foreign }
    }

    /// The delay acting on `tick` (the longest, if windows overlap).
    fn delay(&self, tick: u32) -> Option<u32> {
        self.delays
            .iter()
            .filter(|(w, _)| w.active(tick))
            .map(|(_, t)| *t)
            .max()
    }

    /// Flip one payload bit chosen by the flip generator.
    fn flip_bit(&mut self, frame: &mut BusFrame) {
        let data = frame.data_mut();
        if data.is_empty() {
            return;
        }
        let bit = self.flip_rng.random_range(0..data.len() * 8);
        if let Some(b) = data.get_mut(bit / 8) {
            *b ^= 1 << (bit % 8);
        }
        self.counts.flipped += 1;
    }

    /// A classic frame from the babbling node: a foreign identifier, random payload.
    fn foreign_frame(&mut self) -> BusFrame {
        self.counts.babbled += 1;
        let mut id = self.babble_rng.random_range(BABBLE_IDS);
        if FrameKind::from_id(id).is_some() {
            id = BABBLE_IDS.start;
        }
        let mut data = [0u8; 8];
        self.babble_rng.fill(&mut data[..]);
        let std = StandardId::new(id).unwrap_or(StandardId::ZERO);
        BusFrame::new(std, &data).unwrap_or_else(|| unreachable!("8 bytes is a classic frame"))
    }
}
