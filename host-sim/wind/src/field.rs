//! Generation of the along-wind turbulence w_j(t) by the spectral representation (Eq. 23),
//! with the FFT and, as the reference, the literal double sum.
//!
//! ## What ω_ni is here
//! Single-indexed frequencies: ω_ni ≡ 2π n_i with n_i = i Δf, i = 1..N_f, for every column n
//! of G (the Shinozuka–Jan form that Eq. 23 writes; no zero-frequency term). The field is then
//! periodic with period T0 = 1/Δf (500 s for the paper) and every DFT bin of a full period is
//! one harmonic, which is what the FFT form uses. Deodatis' double indexing
//! (ω_ni = (i−1)Δω + nΔω/N_s) is *not* used: it makes each sample ergodic in correlation, but it
//! changes the period to N_s/Δf and does not match the stated 1/Δf-periodic field.
//!
//! ## The FFT form
//! With t_p = p Δt and Δt = 1/(M Δf), Eq. 23 is w_j(t_p) = Re Σ_i B_ji e^{2πi·i·p/M},
//! B_ji = √(2 S(n_i) Δf) Σ_{n≤j} G_jn(n_i) e^{iψ_ni}: one inverse FFT of length M per point.
//! Because G is the AR(1) factor (Eq. 25), Σ_{n≤j} G_jn e^{iψ_n} obeys Q_j = C Q_{j−1} +
//! √(1−C²) e^{iψ_j}, Q_1 = e^{iψ_1}, so the coefficients cost O(N_s N_f), not O(N_s² N_f).

use std::f64::consts::PI;

use maglev_scenario::WindConfig;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex;

use crate::WindError;
use crate::memo::Memo;
use crate::spectrum::{WindSpectrum, coherence_factor, neighbour_factors};

/// The field's memory bounds, defined beside the scenario (its validation checks them).
pub use maglev_scenario::bounds::{MAX_FIELD_VALUES, MAX_PERIOD_SAMPLES};
use maglev_scenario::bounds::{wind_period_samples, wind_stored_samples as stored_samples};

/// A generated turbulence field w(x, t) (Eq. 23), sampled on points × time steps.
///
/// Points are x_j = j · `point_spacing_m` (j = 0..N_s−1) from the left reference point of the
/// guideway. In time the underlying process is periodic with period 1/Δf.
#[derive(Clone, Debug)]
pub struct WindField {
    /// Point positions along the guideway [m].
    pub x_m: Vec<f64>,
    /// Time step of the stored samples [s] (Δt = 1/(M Δf) ≤ `time_step_s`, see [`grid`]).
    pub dt_s: f64,
    /// `series[j][p]` = w at point j, time p·dt [m/s].
    pub series: Vec<Vec<f64>>,
    /// Period of the process, 1/Δf [s] (∞ for a calm field).
    pub period_s: f64,
    /// Samples per period M.
    period_samples: usize,
    /// Spacing of the points [m].
    dx_m: f64,
}

/// The time grid of a config: M = ⌈1/(Δf Δt) − 1e-9⌉ samples per period and the step
/// 1/(M Δf) [s], the largest step ≤ `time_step_s` that divides the period (exactly 0.1 s for the
/// paper's Δf = 0.002 Hz, Δt = 0.1 s).
pub fn grid(cfg: &WindConfig) -> Result<(usize, f64), WindError> {
    check_config(cfg)?;
    let m = wind_period_samples(cfg);
    if m > MAX_PERIOD_SAMPLES as f64 {
        return Err(WindError::PeriodTooLong {
            product: cfg.frequency_step_hz * cfg.time_step_s,
            samples: m,
            limit: MAX_PERIOD_SAMPLES,
        });
    }
    let m = m as usize;
    Ok((m, 1.0 / (m as f64 * cfg.frequency_step_hz)))
}

fn bad(field: &str, value: f64, allowed: &'static str) -> WindError {
    WindError::Value {
        field: field.to_string(),
        value,
        allowed,
    }
}

/// The checks generation needs (a subset of `Scenario::validate`, repeated so that a config
/// that did not come through a scenario cannot make generation panic or return NaN).
fn check_config(cfg: &WindConfig) -> Result<(), WindError> {
    let finite_pos = |v: f64| v.is_finite() && v > 0.0;
    if !(cfg.mean_speed_mps.is_finite() && cfg.mean_speed_mps >= 0.0) {
        return Err(bad(
            "wind.mean_speed_mps",
            cfg.mean_speed_mps,
            "finite, >= 0",
        ));
    }
    if !finite_pos(cfg.height_m) {
        return Err(bad("wind.height_m", cfg.height_m, "finite, > 0"));
    }
    if !(finite_pos(cfg.roughness_m) && cfg.roughness_m < cfg.height_m) {
        return Err(bad(
            "wind.roughness_m",
            cfg.roughness_m,
            "0 < z0 < wind.height_m",
        ));
    }
    if cfg.frequencies == 0 {
        return Err(bad("wind.frequencies", 0.0, ">= 1"));
    }
    if !finite_pos(cfg.frequency_step_hz) {
        return Err(bad(
            "wind.frequency_step_hz",
            cfg.frequency_step_hz,
            "finite, > 0",
        ));
    }
    if !finite_pos(cfg.time_step_s) {
        return Err(bad("wind.time_step_s", cfg.time_step_s, "finite, > 0"));
    }
    if !finite_pos(cfg.coherence_decay) {
        return Err(bad(
            "wind.coherence_decay",
            cfg.coherence_decay,
            "finite, > 0",
        ));
    }
    if cfg.points == 0 {
        return Err(bad("wind.points", 0.0, ">= 1"));
    }
    if !finite_pos(cfg.point_spacing_m) {
        return Err(bad(
            "wind.point_spacing_m",
            cfg.point_spacing_m,
            "finite, > 0",
        ));
    }
    Ok(())
}

/// The seeded random phases ψ_ni ∈ [0, 2π) of Eq. 23, drawn from ChaCha8 in the order
/// n = 0..N_s (outer), i = 0..N_f (inner). Row-major `points × frequencies`.
pub fn phases(seed: u64, points: usize, frequencies: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..points * frequencies)
        .map(|_| 2.0 * PI * rng.random::<f64>())
        .collect()
}

/// Per-frequency amplitude √(2 S(n_i) Δf) (Eq. 23 with S per Hz, NOTES #18) and the decay
/// exponent a_i = λ n_i Δx / U of the neighbour coherence (Eq. 25), for n_i = i Δf.
fn harmonics(cfg: &WindConfig) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let spec = WindSpectrum::from_config(cfg);
    let nf = cfg.frequencies as usize;
    let df = cfg.frequency_step_hz;
    let mut freq = Vec::with_capacity(nf);
    let mut amp = Vec::with_capacity(nf);
    let mut a = Vec::with_capacity(nf);
    for i in 1..=nf {
        let n = i as f64 * df;
        freq.push(n);
        amp.push((2.0 * spec.psd_per_hz(n) * df).sqrt());
        a.push(spec.decay_exponent(n, cfg.point_spacing_m));
    }
    (freq, amp, a)
}

/// Full periods of generated fields, by config and seed (see [`crate::memo`]): the series of
/// a shorter run is a prefix of the period, so runs at different speeds share one.
static FULL_PERIODS: Memo<Vec<Vec<f64>>> = Memo::new();

/// w at every point, the first `n_keep` ≤ M samples of the period of M (Eqs. 23, 25 by FFT):
/// `series[j][p]`.
fn leading_samples(cfg: &WindConfig, seed: u64, m: usize, n_keep: usize) -> Vec<Vec<f64>> {
    let ns = cfg.points as usize;
    let nf = cfg.frequencies as usize;
    let (_, amp, a) = harmonics(cfg);
    let (c, s): (Vec<f64>, Vec<f64>) = a.iter().map(|&ai| neighbour_factors(ai)).unzip();
    let psi = phases(seed, ns, nf);

    let fft = FftPlanner::<f64>::new().plan_fft_inverse(m);
    let mut scratch = vec![Complex::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut buf = vec![Complex::new(0.0, 0.0); m];
    // Q_ji = Σ_{n≤j} G_jn(n_i) e^{iψ_ni}, advanced point by point (AR(1) recursion).
    let mut q = vec![Complex::new(0.0, 0.0); nf];
    let mut series = Vec::with_capacity(ns);
    for j in 0..ns {
        let row = &psi[j * nf..(j + 1) * nf];
        buf.iter_mut().for_each(|b| *b = Complex::new(0.0, 0.0));
        for i in 0..nf {
            let (sn, cs) = row[i].sin_cos();
            let e = Complex::new(cs, sn);
            q[i] = if j == 0 { e } else { q[i] * c[i] + e * s[i] };
            // Frequency (i+1)Δf is DFT bin (i+1) mod M (folding keeps the sum exact).
            buf[(i + 1) % m] += q[i] * amp[i];
        }
        fft.process_with_scratch(&mut buf, &mut scratch);
        series.push(buf[..n_keep].iter().map(|z| z.re).collect());
    }
    series
}

impl WindField {
    /// Generate the field for `duration_s` with the seeded random phases (Eqs. 23–25, FFT form;
    /// see the module doc for the frequencies). With `enabled == false` or
    /// `turbulence == false` it is [`WindField::calm`]. Errors name the offending config field.
    pub fn generate(cfg: &WindConfig, duration_s: f64, seed: u64) -> Result<Self, WindError> {
        if !(duration_s.is_finite() && duration_s >= 0.0) {
            return Err(bad("duration_s", duration_s, "finite, >= 0"));
        }
        check_config(cfg)?;
        if !cfg.enabled || !cfg.turbulence {
            return Ok(Self::calm());
        }
        let (m, dt) = grid(cfg)?;
        let ns = cfg.points as usize;
        let nf = cfg.frequencies as usize;
        let n_t = stored_samples(m, dt, duration_s);
        if ns.saturating_mul(n_t) > MAX_FIELD_VALUES || ns.saturating_mul(nf) > MAX_FIELD_VALUES {
            return Err(WindError::FieldTooLarge {
                points: ns,
                samples: n_t,
                frequencies: nf,
                limit: MAX_FIELD_VALUES,
            });
        }
        let series = if ns.saturating_mul(m) <= MAX_FIELD_VALUES {
            let full = FULL_PERIODS.get_or_try(format!("{cfg:?} seed {seed}"), || {
                Ok::<_, WindError>(leading_samples(cfg, seed, m, m))
            })?;
            full.iter().map(|p| p[..n_t].to_vec()).collect()
        } else {
            leading_samples(cfg, seed, m, n_t)
        };
        Ok(Self {
            x_m: (0..ns).map(|j| j as f64 * cfg.point_spacing_m).collect(),
            dt_s: dt,
            series,
            period_s: m as f64 * dt,
            period_samples: m,
            dx_m: cfg.point_spacing_m,
        })
    }

    /// A field that is zero everywhere (calm air or turbulence off).
    pub fn calm() -> Self {
        Self {
            x_m: vec![0.0, 1.0],
            dt_s: 1.0,
            series: vec![vec![0.0; 2]; 2],
            period_s: f64::INFINITY,
            period_samples: usize::MAX,
            dx_m: 1.0,
        }
    }

    /// Whether the whole period is stored (then `at` is periodic in time).
    pub fn is_full_period(&self) -> bool {
        self.series
            .first()
            .is_some_and(|s| s.len() == self.period_samples)
    }

    /// w at `x_m`, `t_s`, bilinear in space and time [m/s]; O(1), no allocation.
    ///
    /// Outside the grid: x is clamped to [x_0, x_{N_s−1}]; t is taken modulo the period 1/Δf
    /// when the whole period is stored (runs at least that long), otherwise clamped to
    /// [0, last stored sample], which lies at or beyond the `duration_s` given to `generate`.
    /// A non-finite argument gives NaN (never a panic).
    pub fn at(&self, x_m: f64, t_s: f64) -> f64 {
        if !(x_m.is_finite() && t_s.is_finite()) {
            return f64::NAN;
        }
        let ns = self.series.len();
        let n_t = self.series.first().map_or(0, Vec::len);
        if ns == 0 || n_t == 0 {
            return 0.0;
        }
        let x0 = self.x_m.first().copied().unwrap_or(0.0);
        let sx = ((x_m - x0) / self.dx_m).clamp(0.0, (ns - 1) as f64);
        let j0 = (sx.floor() as usize).min(ns - 1);
        let j1 = (j0 + 1).min(ns - 1);
        let fx = sx - j0 as f64;

        let tau = t_s / self.dt_s;
        let (k0, k1, ft) = if self.is_full_period() {
            let tau = tau.rem_euclid(n_t as f64);
            let k0 = (tau.floor() as usize).min(n_t - 1);
            (k0, (k0 + 1) % n_t, tau - k0 as f64)
        } else {
            let tau = tau.clamp(0.0, (n_t - 1) as f64);
            let k0 = (tau.floor() as usize).min(n_t - 1);
            (k0, (k0 + 1).min(n_t - 1), tau - k0 as f64)
        };
        let v = |j: usize, k: usize| {
            self.series
                .get(j)
                .and_then(|s| s.get(k))
                .copied()
                .unwrap_or(0.0)
        };
        let w0 = v(j0, k0) + (v(j0, k1) - v(j0, k0)) * ft;
        let w1 = v(j1, k0) + (v(j1, k1) - v(j1, k0)) * ft;
        w0 + (w1 - w0) * fx
    }
}

/// The reference: the literal double sum of Eq. 23,
/// w_j(t) = √(2Δf) Σ_{n≤j} Σ_i √S(n_i) G_jn(n_i) cos(2π n_i t + ψ_ni), with G of Eq. 25 built
/// as an explicit matrix per frequency and the same phases and frequencies as
/// [`WindField::generate`]. O(N_s² N_f × times): for tests and the benchmark only.
/// Returns `out[j][k]` = w_j(times_s[k]).
pub fn direct_sum(
    cfg: &WindConfig,
    seed: u64,
    times_s: &[f64],
) -> Result<Vec<Vec<f64>>, WindError> {
    check_config(cfg)?;
    let ns = cfg.points as usize;
    let nf = cfg.frequencies as usize;
    let mut out = vec![vec![0.0; times_s.len()]; ns];
    if !cfg.enabled || !cfg.turbulence {
        return Ok(out);
    }
    let (freq, amp, a) = harmonics(cfg);
    let psi = phases(seed, ns, nf);
    for i in 0..nf {
        let g = coherence_factor(a[i], ns);
        let omega = 2.0 * PI * freq[i];
        for j in 0..ns {
            for n in 0..=j {
                let ampl = amp[i] * g[j * ns + n];
                let ph = psi[n * nf + i];
                for (o, &t) in out[j].iter_mut().zip(times_s) {
                    *o += ampl * (omega * t + ph).cos();
                }
            }
        }
    }
    Ok(out)
}
