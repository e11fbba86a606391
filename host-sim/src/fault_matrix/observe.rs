//! What a fault case's run left behind, as its expectations ask: the controller's status word
//! of every tick (a [`TickSink`]), then the run's summary figures and link counters.

use maglev_plant::Recording;
use maglev_shared::status::command;

use crate::runner::{SinkError, TickRecord, TickSink};

/// Status bits that mean the controller's safety logic acted (as the runner's trip figure).
pub const SAFETY_BITS: u32 = command::ANY_FAULT | command::HOLDING | command::SAFE_RAMP;

/// Keeps the command status of every tick, whether it was a held (late) one, and its largest
/// voltage step against the tick before (9 bytes a tick: fault cases are short runs).
#[derive(Debug, Default)]
pub struct StatusTrace {
    /// `status` of the command applied on tick i (a late command's is the last one's).
    pub status: Vec<u32>,
    /// Tick i's command was a held one (none came in time, or an older tick's).
    pub held: Vec<bool>,
    /// max over magnets |V_i − V_(i−1)| of the applied commands [V] (0 on tick 0).
    pub step_v: Vec<f32>,
    last_voltage_v: Option<[f32; maglev_shared::MAX_MAGNETS]>,
}

impl TickSink for StatusTrace {
    fn start(&mut self, _recording: &Recording) -> Result<(), SinkError> {
        Ok(())
    }

    fn tick(&mut self, _row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.status.push(record.command.status);
        // Late, or an older tick's command the amplifiers kept (can-loopback holds in place).
        self.held
            .push(record.command_late || record.command.tick != record.sample.tick);
        let v = record.command.voltage_v;
        let step = self.last_voltage_v.map_or(0.0, |last| {
            v.iter()
                .zip(last.iter())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f32, f32::max)
        });
        self.step_v.push(step);
        self.last_voltage_v = Some(v);
        Ok(())
    }
}

impl StatusTrace {
    /// The first tick in `from..to` whose status has a bit of `mask`.
    pub fn first_with(&self, mask: u32, from: u32, to: u32) -> Option<u32> {
        let end = (to as usize).min(self.status.len());
        (from as usize..end)
            .find(|&t| self.status[t] & mask != 0)
            .map(|t| t as u32)
    }

    /// The last tick whose status has a bit of `mask`.
    pub fn last_with(&self, mask: u32) -> Option<u32> {
        self.status
            .iter()
            .rposition(|&s| s & mask != 0)
            .map(|t| t as u32)
    }

    /// The first tick in `from..to` that got a fresh (not held) command.
    pub fn first_fresh(&self, from: u32, to: u32) -> Option<u32> {
        let end = (to as usize).min(self.held.len());
        (from as usize..end)
            .find(|&t| !self.held[t])
            .map(|t| t as u32)
    }

    /// The largest voltage step in `from..to` and its tick.
    pub fn largest_step(&self, from: u32, to: u32) -> (f32, u32) {
        let end = (to as usize).min(self.step_v.len());
        (from as usize..end)
            .map(|t| (self.step_v[t], t as u32))
            .fold((0.0, from), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// The first tick ≥ `from` from which the controller runs its normal law (ACTIVE, no
    /// safety bit) on every tick to the end; None if it never settles.
    pub fn settled_from(&self, from: u32) -> Option<u32> {
        let ok = |s: u32| s & command::ACTIVE != 0 && s & SAFETY_BITS == 0;
        let last_bad = self.status.iter().rposition(|&s| !ok(s));
        let settled = last_bad.map_or(0, |t| t + 1);
        (settled < self.status.len()).then_some(settled.max(from as usize) as u32)
    }
}
