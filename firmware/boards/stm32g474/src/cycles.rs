//! Cycle statistics of the control tick (DWT CYCCNT differences), min / mean / max over a
//! window of ticks, reported in the controller status frame
//! (`maglev_shared::can::frames::ControllerStatus`) and over defmt.
use maglev_shared::can::frames::ControllerStatus;

/// Running min / max / sum of cycles per tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CycleStats {
    min: u32,
    max: u32,
    sum: u64,
    ticks: u32,
}

impl Default for CycleStats {
    fn default() -> Self {
        Self::new()
    }
}

impl CycleStats {
    /// Empty window.
    pub const fn new() -> Self {
        Self {
            min: u32::MAX,
            max: 0,
            sum: 0,
            ticks: 0,
        }
    }

    /// Add one tick's cycle count.
    pub fn record(&mut self, cycles: u32) {
        self.min = self.min.min(cycles);
        self.max = self.max.max(cycles);
        self.sum = self.sum.wrapping_add(u64::from(cycles));
        self.ticks = self.ticks.wrapping_add(1);
    }

    /// Ticks in the window.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }

    /// The window's figures (None if empty), and a fresh window.
    pub fn take(&mut self) -> Option<ControllerStatus> {
        let s = *self;
        *self = Self::new();
        let mean = s.sum.checked_div(u64::from(s.ticks))?;
        Some(ControllerStatus {
            cycles_min: s.min,
            cycles_mean: mean.min(u64::from(u32::MAX)) as u32,
            cycles_max: s.max,
        })
    }
}
