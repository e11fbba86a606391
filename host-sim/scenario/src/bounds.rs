//! The memory bounds of a run's generated inputs (the turbulence field, Eqs. 23–25, and the
//! irregularity profile, Eq. 30): defined once here, so the generators (`maglev_wind::field`,
//! `maglev_plant::irregularity`) and validation (`check` rejects what `run` would) agree.

use crate::error::{ConfigError, Path, Problem};
use crate::guideway::IrregularityConfig;
use crate::wind::WindConfig;

/// Largest number of time samples in one period of the turbulence field.
pub const MAX_PERIOD_SAMPLES: usize = 1 << 22;
/// Largest number of stored turbulence values (points × time samples, or points ×
/// frequencies).
pub const MAX_FIELD_VALUES: usize = 1 << 27;
/// Largest FFT grid of the irregularity profile [points].
pub const MAX_IRREGULARITY_POINTS: usize = 1 << 24;

/// Samples per period M = ⌈1/(Δf Δt)⌉ (at least 1) of the turbulence field, as a float (it may
/// be far beyond any `usize` for a bad config).
pub fn wind_period_samples(cfg: &WindConfig) -> f64 {
    let m_real = 1.0 / (cfg.frequency_step_hz * cfg.time_step_s);
    (m_real - 1e-9 * m_real).ceil().max(1.0)
}

/// Number of stored samples for `duration_s`: the whole period M if the run is at least that
/// long, else ⌈duration/Δt⌉ + 1 (so that `at` never needs a sample past the end).
pub fn wind_stored_samples(m: usize, dt: f64, duration_s: f64) -> usize {
    let need = (duration_s / dt).ceil() + 1.0;
    if need >= m as f64 {
        m
    } else {
        (need as usize).max(2).min(m)
    }
}

/// Points of the irregularity's FFT grid: fine enough for linear interpolation at Ω_max
/// (≤ 1/16 of the shortest wavelength, ≤ 5 cm), at least `frequencies`, a power of two.
pub fn irregularity_grid_points(cfg: &IrregularityConfig) -> usize {
    let n = cfg.frequencies as usize;
    let d_omega = (cfg.omega_max_radpm - cfg.omega_min_radpm) / n as f64;
    let dx_target = (2.0 * core::f64::consts::PI / cfg.omega_max_radpm / 16.0).min(0.05);
    let m_needed = (2.0 * core::f64::consts::PI / (d_omega * dx_target)).ceil() as usize;
    m_needed.max(n).next_power_of_two()
}

pub fn wind_fits(cfg: &WindConfig, duration_s: f64, at: &Path) -> Result<(), ConfigError> {
    let too_large = |field: &str, what, size: f64, max| {
        ConfigError::new(at.field(field), Problem::TooLarge { what, size, max })
    };
    let m = wind_period_samples(cfg);
    if m > MAX_PERIOD_SAMPLES as f64 {
        return Err(too_large(
            WindConfig::NAMES.frequency_step_hz,
            "turbulence samples per period 1/(frequency_step_hz × time_step_s)",
            m,
            MAX_PERIOD_SAMPLES,
        ));
    }
    let dt = 1.0 / (m * cfg.frequency_step_hz);
    let ns = cfg.points as usize;
    let n_t = wind_stored_samples(m as usize, dt, duration_s);
    let nf = cfg.frequencies as usize;
    let stored = [
        (
            WindConfig::NAMES.points,
            "stored turbulence values (points × time samples of the run)",
            ns.saturating_mul(n_t),
        ),
        (
            WindConfig::NAMES.frequencies,
            "turbulence harmonics (points × frequencies)",
            ns.saturating_mul(nf),
        ),
    ];
    for (field, what, values) in stored {
        if values > MAX_FIELD_VALUES {
            return Err(too_large(field, what, values as f64, MAX_FIELD_VALUES));
        }
    }
    Ok(())
}
