//! Faults of the sensors: what the controller reads differs from what the plant senses
//! (stuck, offset, noisy or missing gap readings on one magnet; a stuck accelerometer; a stuck
//! or missing front accelerometer).
//! Applied in the runner between `Plant::sense` and the link, so every link sees them.

use maglev_shared::SensorSample;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Fault, FaultPlan, Scheduled};

/// Mixed into the scenario seed for the gap-noise draws.
const NOISE_SALT: u64 = 0x9a9_0015e;

/// The sensor faults of a run and what they hold (the stuck values).
#[derive(Clone, Debug)]
pub struct SensorFaults {
    /// The sensor faults, each with the value it holds once stuck.
    faults: Vec<(Scheduled, Option<f32>)>,
    rng: ChaCha8Rng,
}

impl SensorFaults {
    /// The sensor faults of `plan`, if it has any.
    pub fn new(plan: &FaultPlan) -> Option<Self> {
        let faults: Vec<(Scheduled, Option<f32>)> = plan
            .faults
            .iter()
            .filter(|f| {
                matches!(
                    f.fault,
                    Fault::GapStuck { .. }
                        | Fault::GapOffset { .. }
                        | Fault::GapNoise { .. }
                        | Fault::GapDropout { .. }
                        | Fault::AccelStuck
                        | Fault::AccelFrontStuck
                        | Fault::AccelFrontDropout
                )
            })
            .map(|f| (*f, None))
            .collect();
        (!faults.is_empty()).then(|| Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(plan.seed ^ NOISE_SALT),
        })
    }

    /// Alter `sample` (the reading of `sample.tick`) by every fault active on its tick.
    pub fn apply(&mut self, sample: &mut SensorSample) {
        let tick = sample.tick;
        for (f, held) in &mut self.faults {
            if !f.active(tick) {
                *held = None;
                continue;
            }
            match f.fault {
                Fault::GapStuck { magnet } => {
                    if let Some(g) = sample.gap_m.get_mut(magnet) {
                        *g = *held.get_or_insert(*g);
                    }
                }
                Fault::AccelStuck => {
                    sample.accel_mps2 = *held.get_or_insert(sample.accel_mps2);
                }
                Fault::AccelFrontStuck => {
                    sample.accel_front_mps2 = *held.get_or_insert(sample.accel_front_mps2);
                }
                Fault::AccelFrontDropout => {
                    sample.status &= !maglev_shared::status::sensor::ACCEL_FRONT_VALID;
                }
                Fault::GapOffset { magnet, offset_m } => {
                    if let Some(g) = sample.gap_m.get_mut(magnet) {
                        *g += offset_m;
                    }
                }
                Fault::GapNoise { magnet, rms_m } => {
                    let n = gaussian(&mut self.rng) as f32;
                    if let Some(g) = sample.gap_m.get_mut(magnet) {
                        *g += rms_m * n;
                    }
                }
                Fault::GapDropout { magnet } => {
                    if let Some(g) = sample.gap_m.get_mut(magnet) {
                        *g = f32::NAN;
                    }
                }
                _ => {}
            }
        }
    }
}

/// A standard normal draw (Box–Muller, as the plant's sensor noise).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
