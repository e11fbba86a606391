//! Sensor noise and bias on what the plant reports (issue 10 robustness): white Gaussian
//! noise of a given RMS on every gap, current and accelerometer reading, plus a constant
//! accelerometer bias. Applied to the [`SensorSample`] only — never to the plant's state or its
//! recording (the truth).
//!
//! Deterministic and stateless: tick n's noise is drawn from the ChaCha8 stream n of a key
//! derived from the scenario seed, so `Plant::sense` stays `&self` and sensing twice in one
//! tick reads the same values.

use maglev_scenario::SensorsConfig;
use maglev_shared::SensorSample;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mixed into the scenario seed so the noise is independent of the irregularity and wind.
const SEED_SALT: u64 = 0x5e_450a_7e_d00d;
/// The front accelerometer's own salt: its noise comes from a separate key, so adding it left
/// every other channel's noise of a seeded run as it was.
const FRONT_SEED_SALT: u64 = 0xf4_0a7e_acce_1e00;

/// The noise model of one run.
#[derive(Clone, Debug)]
pub struct SensorNoise {
    cfg: SensorsConfig,
    key: [u8; 32],
    front_key: [u8; 32],
}

impl SensorNoise {
    /// The noise of `cfg`, seeded by `seed`.
    pub fn new(cfg: &SensorsConfig, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            key: derive_key(seed ^ SEED_SALT),
            front_key: derive_key(seed ^ FRONT_SEED_SALT),
        }
    }

    /// No noise and no bias: the sample is left as it is.
    pub fn is_ideal(&self) -> bool {
        let c = &self.cfg;
        c.gap_noise_m == 0.0
            && c.current_noise_a == 0.0
            && c.accel_noise_mps2 == 0.0
            && c.accel_bias_mps2 == 0.0
            && c.accel_front_bias_mps2 == 0.0
    }

    /// Add this tick's noise (and the bias) to the measured channels of `s` (gaps, currents,
    /// both accelerometers); the truth fields are left alone.
    pub fn corrupt(&self, s: &mut SensorSample) {
        if self.is_ideal() {
            return;
        }
        let mut rng = ChaCha8Rng::from_seed(self.key);
        rng.set_stream(u64::from(s.tick));
        let k = (s.magnet_count as usize).min(s.gap_m.len());
        let c = &self.cfg;
        for i in 0..k {
            s.gap_m[i] += (c.gap_noise_m * gaussian(&mut rng)) as f32;
            s.current_a[i] += (c.current_noise_a * gaussian(&mut rng)) as f32;
        }
        s.accel_mps2 += (c.accel_bias_mps2 + c.accel_noise_mps2 * gaussian(&mut rng)) as f32;
        let mut front = ChaCha8Rng::from_seed(self.front_key);
        front.set_stream(u64::from(s.tick));
        s.accel_front_mps2 +=
            (c.accel_front_bias_mps2 + c.accel_noise_mps2 * gaussian(&mut front)) as f32;
    }
}

/// A ChaCha8 key drawn from `seed`.
fn derive_key(seed: u64) -> [u8; 32] {
    let mut key = [0u8; 32];
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for b in key.iter_mut() {
        *b = rng.random::<u8>();
    }
    key
}

/// A standard normal draw (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}
