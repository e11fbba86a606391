//! Robustness (issue 10): the true plant ≠ the design model, sensor noise, injected faults.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Path, Problem};
use crate::section::{Rules, any, closed};
use crate::{no_check, section};

/// Largest number of `[[faults]]` entries.
pub const MAX_FAULTS: usize = 16;

section! {
    /// The TRUE plant's parameters as multiples of the scenario's (design) values; the
    /// controller keeps the design values. 1 = no error.
    #[serde(default)]
    pub struct PlantErrorConfig names PlantErrorNames {
        /// Car mass and pitch inertia (M0, I_vT) [-].
        mass_scale: f64 = 1.0, unit "× design", closed(0.5, 2.0);
        /// Magnet force constant κ0 (G = κ0 (i/h)², Eq. 3) [-].
        kappa_scale: f64 = 1.0, unit "× design", closed(0.5, 2.0);
        /// Coil resistance R0 (Eq. 4) [-].
        resistance_scale: f64 = 1.0, unit "× design", closed(0.5, 2.0);
        /// Coil inductance Γ0 (Eq. 4) [-].
        inductance_scale: f64 = 1.0, unit "× design", closed(0.5, 2.0);
    }
}

impl Rules for PlantErrorConfig {}

section! {
    /// Noise and bias on the sensor readings the plant reports (seeded from `seed`,
    /// deterministic); the plant's truth and its recording are untouched. 0 = ideal sensors.
    #[serde(default)]
    pub struct SensorsConfig names SensorsNames {
        /// RMS of white noise on each gap reading [m] (e.g. 20e-6).
        gap_noise_m: f64 = 0.0, unit "m RMS", closed(0.0, 1e-3);
        /// RMS of white noise on each current reading [A] (e.g. 0.1).
        current_noise_a: f64 = 0.0, unit "A RMS", closed(0.0, 10.0);
        /// RMS of white noise on the accelerometer [m/s²] (e.g. 0.05).
        accel_noise_mps2: f64 = 0.0, unit "m/s² RMS", closed(0.0, 10.0);
        /// Constant accelerometer bias [m/s²].
        accel_bias_mps2: f64 = 0.0, unit "m/s²", closed(-10.0, 10.0);
    }
}

impl Rules for SensorsConfig {}

/// Which fault a `[[faults]]` entry injects (its parameters are fields of [`FaultConfig`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// Magnet `magnet`'s amplifier delivers 0 V whatever it is commanded.
    AmplifierDead,
    /// Each CAN frame of the `can-loopback` link (both directions) is lost with probability
    /// `rate` (seeded).
    CanFrameLoss,
}

impl FaultKind {
    /// The optional parameters of [`FaultConfig`] this kind takes, by TOML name; every other
    /// optional parameter must be absent. A new kind names its parameters here.
    pub fn params(self) -> &'static [&'static str] {
        const MAGNET: &[&str] = &[FaultConfig::NAMES.magnet];
        const RATE: &[&str] = &[FaultConfig::NAMES.rate];
        match self {
            FaultKind::AmplifierDead => MAGNET,
            FaultKind::CanFrameLoss => RATE,
        }
    }
}

no_check!(FaultKind);

section! {
    /// One `[[faults]]` entry: a kind, its parameters, and when it acts. The magnet index is
    /// checked against K by the scenario.
    pub struct FaultConfig names FaultNames {
        /// The fault.
        kind: FaultKind = FaultKind::AmplifierDead, unit "-", any();
        /// First tick it acts on.
        #[serde(default)]
        start_tick: u32 = 0, unit "ticks", any();
        /// Ticks it lasts; absent = to the end of the run.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        duration_ticks: Option<u32> = None, unit "ticks", closed(1.0, u32::MAX as f64);
        /// `amplifier_dead`: the magnet (0-based, nose first).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        magnet: Option<u32> = None, unit "-", any();
        /// `can_frame_loss`: probability a frame is lost (0..=1).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate: Option<f64> = None, unit "-", closed(0.0, 1.0);
    }
}

impl FaultConfig {
    /// Each optional parameter: its TOML name, whether it is given, and what it must be when
    /// required. A new optional parameter adds its line here (and its `section!` line above).
    fn optional_params(&self) -> [(&'static str, bool, &'static str); 2] {
        [
            (Self::NAMES.magnet, self.magnet.is_some(), "0..K-1"),
            (Self::NAMES.rate, self.rate.is_some(), "0..=1"),
        ]
    }
}

impl Rules for FaultConfig {
    /// The optional parameters are given exactly when the kind takes them.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        let takes = self.kind.params();
        for (name, given, rule) in self.optional_params() {
            let problem = match (takes.contains(&name), given) {
                (true, false) => Problem::Required { rule },
                (false, true) => Problem::NotAllowed {
                    rule: "absent for this kind",
                },
                _ => continue,
            };
            return Err(ConfigError::new(at.field(name), problem));
        }
        Ok(())
    }
}
