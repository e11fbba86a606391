//! Integration and run control (Section 4), and the CAN bus settings.

use maglev_shared::can::{BusMode, ProtocolConfig};
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Path, Problem};
use crate::section::{Rules, any, closed, max_len, open};
use crate::{no_check, section};

/// What a run does when an event (contact, gap band, divergence) happens.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventAction {
    /// Stop the run at the first event of a stopping kind, keeping what was recorded.
    Stop,
    /// Record the event and go on.
    Continue,
}

/// How each guideway modal equation is advanced over a plant step (NOTES #20).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModalIntegration {
    /// Exact solution of each modal equation for a load linear over the step (default).
    Exact,
    /// Newmark constant average acceleration, as in Section 4 of the paper.
    Newmark,
}

no_check!(EventAction, ModalIntegration);

section! {
    /// Integration and run control (Section 4).
    #[serde(default)]
    pub struct SimConfig names SimNames {
        /// Control period = recording period [s] (the paper's Δt = 0.001 s).
        control_period_s: f64 = 1.0e-3, unit "s", open(0.0, 0.1);
        /// Plant sub-steps per control period.
        substeps: u32 = 1, unit "-", closed(1.0, 1000.0);
        /// Relative RMS unbalanced-force tolerance of the corrector iteration.
        tolerance: f64 = 1.0e-6, unit "-", open(0.0, 1e-3);
        /// Largest number of corrector iterations per step.
        max_iterations: u32 = 20, unit "-", closed(1.0, 1000.0);
        /// Lower edge of the allowed gap band [m]; leaving it is an event.
        gap_band_min_m: f64 = 0.0, unit "m", closed(-1.0, 10.0);
        /// Upper edge of the allowed gap band [m] (above `gap_band_min_m`).
        gap_band_max_m: f64 = 1.0, unit "m", any();
        /// What to do on contact (h ≤ 0) or a non-finite state.
        on_contact: EventAction = EventAction::Stop, unit "-", any();
        /// What to do when the gap leaves its band.
        on_gap_band: EventAction = EventAction::Continue, unit "-", any();
        /// Run length override [s]; `None` runs to t_end = (N L + l)/v.
        duration_s: Option<f64> = None, unit "s", open(0.0, 1e5);
        /// Integration of the guideway's modal equations (NOTES #20).
        modal_scheme: ModalIntegration = ModalIntegration::Exact, unit "-", any();
        /// Write every N-th tick to timeseries.csv / samples.mcap / the plots (and the last
        /// one); 1 = every tick. The summary's figures still see every tick. A 1e5 s run at
        /// `record_every = 1000` writes 1e5 rows instead of 1e8.
        record_every: u32 = 1, unit "ticks", closed(1.0, 1.0e9);
    }
}

impl Rules for SimConfig {
    /// The gap band is not empty.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if !(self.gap_band_max_m.is_finite() && self.gap_band_max_m > self.gap_band_min_m) {
            return Err(ConfigError::new(
                at.field(Self::NAMES.gap_band_max_m),
                Problem::Violates {
                    value: self.gap_band_max_m,
                    rule: "> sim.gap_band_min_m",
                },
            ));
        }
        Ok(())
    }
}

section! {
    /// CAN bus settings (used by the CAN links).
    #[serde(default)]
    pub struct CanConfig names CanNames {
        /// Use CAN FD (one frame per tick per direction) instead of classic CAN.
        fd: bool = true, unit "-", any();
        /// Nominal (arbitration) bit rate [bit/s].
        bitrate_bps: u32 = 1_000_000, unit "bit/s", closed(10_000.0, 1_000_000.0);
        /// CAN FD data-phase bit rate [bit/s] (at least `bitrate_bps`).
        data_bitrate_bps: u32 = 5_000_000, unit "bit/s", closed(10_000.0, 8_000_000.0);
        /// SocketCAN interface used by `--link can` when none is named (`vcan0` desktop, `can0`
        /// rig).
        interface: String = "vcan0".into(), unit "-", max_len(16);
    }
}

impl Rules for CanConfig {
    /// The data phase is not slower than arbitration.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if self.data_bitrate_bps < self.bitrate_bps {
            return Err(ConfigError::new(
                at.field(Self::NAMES.data_bitrate_bps),
                Problem::Violates {
                    value: f64::from(self.data_bitrate_bps),
                    rule: "can.bitrate_bps ..= 8 Mbit/s",
                },
            ));
        }
        Ok(())
    }
}

impl CanConfig {
    /// The protocol layout this bus selects (FD or classic) for K magnets; None unless
    /// 1 ≤ `magnet_count` ≤ `MAX_MAGNETS`.
    pub fn protocol(
        &self,
        magnet_count: usize,
        accel_node: bool,
        sim_truth: bool,
    ) -> Option<ProtocolConfig> {
        let mode = if self.fd {
            BusMode::Fd
        } else {
            BusMode::Classic
        };
        ProtocolConfig::new(mode, magnet_count, accel_node, sim_truth)
    }
}
