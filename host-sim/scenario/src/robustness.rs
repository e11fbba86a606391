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
        /// Constant accelerometer bias [m/s²] (the midpoint accelerometer).
        accel_bias_mps2: f64 = 0.0, unit "m/s²", closed(-10.0, 10.0);
        /// Constant bias of the front accelerometer (at the leading magnet) [m/s²]; its noise
        /// has the RMS `accel_noise_mps2`, drawn from its own stream.
        accel_front_bias_mps2: f64 = 0.0, unit "m/s²", closed(-10.0, 10.0);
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
    /// `rate` (seeded); `rate = 1` over a short window is a burst.
    CanFrameLoss,
    /// Magnet `magnet`'s amplifier delivers its upper voltage limit whatever it is commanded.
    AmplifierSaturated,
    /// Magnet `magnet`'s gap reading stays at its value of the fault's first tick.
    GapStuck,
    /// Magnet `magnet`'s gap reading is off by `offset_m`.
    GapOffset,
    /// White noise of RMS `rms_m` on magnet `magnet`'s gap reading (seeded).
    GapNoise,
    /// Magnet `magnet`'s gap sensor gives no reading (NaN).
    GapDropout,
    /// The accelerometer reading stays at its value of the fault's first tick.
    AccelStuck,
    /// The front accelerometer's reading (at the leading magnet) stays at its value of the
    /// fault's first tick.
    AccelFrontStuck,
    /// The front accelerometer gives no reading (its valid flag clear).
    AccelFrontDropout,
    /// Every CAN frame (both directions) arrives `delay_ticks` ticks late (`can-loopback`).
    CanDelay,
    /// Each CAN frame has one payload bit flipped with probability `rate` (seeded;
    /// `can-loopback`).
    CanBitFlip,
    /// A foreign node sends a frame with an identifier outside the protocol's with probability
    /// `rate` per received frame slot (seeded; `can-loopback`).
    CanBabble,
    /// The plant side stalls: no sample is sent for the fault's ticks and the amplifiers hold
    /// the last command (a late tick as the controller sees it).
    PlantStall,
    /// The CAN bus goes bus-off for the fault's ticks: the plant side's controller leaves the
    /// bus (no frame crosses in either direction, each tick counted as a bus error) and
    /// rejoins when it ends, as after automatic bus-off recovery (`can-loopback`).
    CanBusOff,
    /// The controller is killed at the fault's first tick (the `maglev-ctl` process over
    /// `iceoryx2`; the in-process controller's state on `inproc` and `can-loopback`) and a
    /// fresh one is started when it ends: the plant side sees the dead peer, the amplifiers
    /// hold the last command meanwhile, then the handshake runs again and the law resumes.
    ControllerRestart,
}

impl FaultKind {
    /// The optional parameters of [`FaultConfig`] this kind takes, by TOML name; every other
    /// optional parameter must be absent. A new kind names its parameters here.
    pub fn params(self) -> &'static [&'static str] {
        const N: FaultNames = FaultConfig::NAMES;
        const NONE: &[&str] = &[];
        const MAGNET: &[&str] = &[N.magnet];
        const RATE: &[&str] = &[N.rate];
        const OFFSET: &[&str] = &[N.magnet, N.offset_m];
        const NOISE: &[&str] = &[N.magnet, N.rms_m];
        const DELAY: &[&str] = &[N.delay_ticks];
        match self {
            Self::AmplifierDead | Self::AmplifierSaturated | Self::GapStuck | Self::GapDropout => {
                MAGNET
            }
            Self::GapOffset => OFFSET,
            Self::GapNoise => NOISE,
            Self::CanFrameLoss | Self::CanBitFlip | Self::CanBabble => RATE,
            Self::CanDelay => DELAY,
            Self::AccelStuck
            | Self::AccelFrontStuck
            | Self::AccelFrontDropout
            | Self::PlantStall
            | Self::CanBusOff
            | Self::ControllerRestart => NONE,
        }
    }

    /// Whether it acts on the CAN bus (only the `can-loopback` link has one to act on).
    pub fn is_can(self) -> bool {
        matches!(
            self,
            Self::CanFrameLoss
                | Self::CanDelay
                | Self::CanBitFlip
                | Self::CanBabble
                | Self::CanBusOff
        )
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
        /// `can_frame_loss`, `can_bit_flip`, `can_babble`: probability per frame (0..=1).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate: Option<f64> = None, unit "-", closed(0.0, 1.0);
        /// `gap_offset`: the offset added to the gap reading [m].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset_m: Option<f64> = None, unit "m", closed(-0.05, 0.05);
        /// `gap_noise`: RMS of the white noise on the gap reading [m].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rms_m: Option<f64> = None, unit "m RMS", closed(0.0, 0.01);
        /// `can_delay`: how many ticks every frame is held back.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        delay_ticks: Option<u32> = None, unit "ticks", closed(1.0, 1000.0);
    }
}

impl FaultConfig {
    /// Each optional parameter: its TOML name, whether it is given, and what it must be when
    /// required. A new optional parameter adds its line here (and its `section!` line above).
    fn optional_params(&self) -> [(&'static str, bool, &'static str); 5] {
        [
            (Self::NAMES.magnet, self.magnet.is_some(), "0..K-1"),
            (Self::NAMES.rate, self.rate.is_some(), "0..=1"),
            (
                Self::NAMES.offset_m,
                self.offset_m.is_some(),
                "-0.05..=0.05 m",
            ),
            (Self::NAMES.rms_m, self.rms_m.is_some(), "0..=0.01 m RMS"),
            (
                Self::NAMES.delay_ticks,
                self.delay_ticks.is_some(),
                "1..=1000 ticks",
            ),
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
