//! The random vertical track irregularity r(x) with the PSD of Eq. 30 (NOTES #6).
//!
//! One-sided spectrum S(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)) [m²/(rad/m)], so that the
//! variance is ∫₀^∞ S dΩ. The profile is the spectral sum
//! r(x) = Σ_i √(2 S(Ω_i) ΔΩ) cos(Ω_i x + φ_i), Ω_i = Ω_min + (i + ½) ΔΩ,
//! ΔΩ = (Ω_max − Ω_min)/N, φ_i uniform on [0, 2π) from a ChaCha8 stream seeded by the scenario
//! seed. It is evaluated on a fine grid by one inverse FFT and interpolated linearly.
//! On the guideway (x ≥ start) the plant uses r(x) − r(start), and r = 0 on the rigid approach
//! ground, so the car starts in exact equilibrium and the profile is continuous (NOTES #21).

use maglev_scenario::IrregularityConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rustfft::{FftPlanner, num_complex::Complex};
use std::sync::Arc;

use maglev_wind::memo::Memo;

use crate::{PlantError, Unusable};

/// Spectral buffers by config, start and seed, and the re-zeroed grid values computed from
/// them (the longest profile asked for so far; a shorter one is its prefix): the set-up of a
/// batch's runs on one guideway is done once ([`maglev_wind::memo`]; exact keys, so the same
/// numbers as a fresh computation).
static SPECTRA: Memo<Vec<Complex<f64>>> = Memo::new();
static REZEROED: Memo<Vec<f64>> = Memo::new();

/// Stream id of the irregularity phases in the seeded ChaCha8 generator.
const IRREGULARITY_STREAM: u64 = 0x1_77e6;

/// Target one-sided PSD of Eq. 30 at spatial frequency `omega_radpm` [m²/(rad/m)].
pub fn target_psd(cfg: &IrregularityConfig, omega_radpm: f64) -> f64 {
    let w2 = omega_radpm * omega_radpm;
    let r2 = cfg.omega_r_radpm * cfg.omega_r_radpm;
    let c2 = cfg.omega_c_radpm * cfg.omega_c_radpm;
    cfg.a_v_m * c2 / ((w2 + r2) * (w2 + c2))
}

/// A sampled irregularity profile r(x), linear between grid points, constant outside.
///
/// A profile no longer than twice its FFT period keeps its grid values in `values_m`; a longer
/// one (a long run: the grid grows with the distance travelled, 8 bytes every ~1 cm) keeps only
/// the periodic FFT buffer (`m` complex points, e.g. 1 MB) and computes each grid value when
/// asked, by the same expression as the stored ones, so both give the same numbers bit for bit
/// and the memory is bounded by the spectrum, not the run.
#[derive(Clone, Debug, Default)]
pub struct Irregularity {
    /// Position of the first grid point [m].
    pub x0_m: f64,
    /// Grid spacing [m].
    pub dx_m: f64,
    /// r at the grid points [m] (empty = smooth guideway, or a long profile evaluated lazily).
    pub values_m: Vec<f64>,
    /// A long profile's spectral buffer.
    lazy: Option<Lazy>,
}

/// A long profile: grid value k is Re(buf[k mod m] · e^{iΩ₀ x_k}) − offset.
#[derive(Clone, Debug)]
struct Lazy {
    /// The inverse FFT of the phased amplitudes (periodic in k with period `buf.len()`).
    buf: Arc<Vec<Complex<f64>>>,
    /// Ω of the first frequency [rad/m].
    omega_first: f64,
    /// Number of grid points.
    points: usize,
    /// Subtracted from every value (r(x_start) for the plant's re-zeroed profile).
    offset: f64,
}

/// Grid value k of the spectral sum: `x0 + k dx` with the carrier of the first frequency.
#[inline]
fn grid_value(buf: &[Complex<f64>], omega_first: f64, x0: f64, dx: f64, k: usize) -> f64 {
    let x = x0 + k as f64 * dx;
    let z = buf[k % buf.len()];
    let (s, c) = (omega_first * x).sin_cos();
    z.re * c - z.im * s
}

impl Irregularity {
    /// A smooth guideway: r ≡ 0.
    pub fn smooth() -> Self {
        Self::default()
    }

    /// The raw spectral sum on the grid covering [`x_start_m`, `x_end_m`] (not re-zeroed),
    /// its grid values stored.
    pub fn generate_raw(
        cfg: &IrregularityConfig,
        x_start_m: f64,
        x_end_m: f64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        let spectral = Spectral::new(cfg, x_start_m, x_end_m, seed)?;
        Ok(spectral.stored(0.0))
    }

    /// The profile the plant uses: 0 before `x_start_m`, r(x) − r(x_start) after it (values
    /// stored, or computed when asked for a profile longer than twice its period).
    pub fn generate(
        cfg: &IrregularityConfig,
        x_start_m: f64,
        x_end_m: f64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        let spectral = Spectral::new(cfg, x_start_m, x_end_m, seed)?;
        let lazy = spectral.points > 2 * spectral.buf.len();
        Ok(spectral.rezeroed(lazy))
    }

    /// [`Irregularity::generate`] with the grid values always computed when asked (tests: the
    /// same numbers as the stored profile).
    pub fn generate_lazy(
        cfg: &IrregularityConfig,
        x_start_m: f64,
        x_end_m: f64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        Ok(Spectral::new(cfg, x_start_m, x_end_m, seed)?.rezeroed(true))
    }

    /// Number of grid points (stored or computed).
    pub fn points(&self) -> usize {
        self.lazy.as_ref().map_or(self.values_m.len(), |l| l.points)
    }

    /// Grid value `k` (k < [`Irregularity::points`]).
    #[inline]
    fn value(&self, k: usize) -> f64 {
        match &self.lazy {
            None => self.values_m[k],
            Some(l) => grid_value(&l.buf, l.omega_first, self.x0_m, self.dx_m, k) - l.offset,
        }
    }

    /// r(x) [m]: linear interpolation, 0 before the first grid point, the last value after.
    #[inline]
    pub fn at(&self, x_m: f64) -> f64 {
        let n = self.points();
        if n == 0 || x_m.is_nan() || x_m <= self.x0_m {
            return 0.0;
        }
        let s = (x_m - self.x0_m) / self.dx_m;
        let i = s as usize;
        if i + 1 >= n {
            return self.value(n - 1);
        }
        let f = s - i as f64;
        self.value(i) * (1.0 - f) + self.value(i + 1) * f
    }
}

/// The spectral sum of Eq. 30 on a grid: the periodic inverse FFT and the grid it covers.
struct Spectral {
    buf: Arc<Vec<Complex<f64>>>,
    /// The memo key of `buf`.
    key: String,
    omega_first: f64,
    x0: f64,
    dx: f64,
    points: usize,
}

impl Spectral {
    /// The FFT of the seeded phases for the grid covering [`x_start_m`, `x_end_m`].
    fn new(
        cfg: &IrregularityConfig,
        x_start_m: f64,
        x_end_m: f64,
        seed: u64,
    ) -> Result<Self, PlantError> {
        let n = cfg.frequencies as usize;
        let span = x_end_m - x_start_m;
        if n == 0
            || cfg.omega_max_radpm.partial_cmp(&cfg.omega_min_radpm)
                != Some(core::cmp::Ordering::Greater)
            || !(span.is_finite() && span > 0.0)
        {
            return Err(Unusable::IrregularityBand {
                frequencies: n,
                omega_min_radpm: cfg.omega_min_radpm,
                omega_max_radpm: cfg.omega_max_radpm,
                extent_m: span,
            }
            .into());
        }
        let d_omega = (cfg.omega_max_radpm - cfg.omega_min_radpm) / n as f64;
        let omega_first = cfg.omega_min_radpm + 0.5 * d_omega;
        let m = maglev_scenario::bounds::irregularity_grid_points(cfg);
        if m > maglev_scenario::bounds::MAX_IRREGULARITY_POINTS {
            return Err(Unusable::IrregularityGrid(m).into());
        }
        let dx = 2.0 * core::f64::consts::PI / (m as f64 * d_omega);
        let key = format!("{cfg:?} from {:?} seed {seed}", x_start_m.to_bits());
        let buf = SPECTRA.get_or_try(key.clone(), || {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(IRREGULARITY_STREAM);
            let mut buf = vec![Complex::new(0.0, 0.0); m];
            for (i, b) in buf.iter_mut().take(n).enumerate() {
                let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
                let phi = 2.0 * core::f64::consts::PI * u;
                let omega = omega_first + i as f64 * d_omega;
                let amp = (2.0 * target_psd(cfg, omega) * d_omega).sqrt();
                // c_i = a_i exp(i(φ_i + i ΔΩ x_start))
                let arg = phi + i as f64 * d_omega * x_start_m;
                *b = Complex::new(amp * arg.cos(), amp * arg.sin());
            }
            FftPlanner::new().plan_fft_inverse(m).process(&mut buf);
            Ok::<_, PlantError>(buf)
        })?;
        Ok(Self {
            buf,
            key,
            omega_first,
            x0: x_start_m,
            dx,
            points: (span / dx).ceil() as usize + 2,
        })
    }

    fn value(&self, k: usize) -> f64 {
        grid_value(&self.buf, self.omega_first, self.x0, self.dx, k)
    }

    /// The profile with its grid values stored, `offset` subtracted from each.
    fn stored(self, offset: f64) -> Irregularity {
        let values_m = (0..self.points).map(|k| self.value(k) - offset).collect();
        Irregularity {
            x0_m: self.x0,
            dx_m: self.dx,
            values_m,
            lazy: None,
        }
    }

    /// The profile re-zeroed at its first grid point: stored, or (`lazy`) computed when asked.
    fn rezeroed(self, lazy: bool) -> Irregularity {
        let r0 = self.value(0);
        if !lazy {
            let values_m = match REZEROED.take(&self.key) {
                Some(v) if v.len() >= self.points => v[..self.points].to_vec(),
                _ => {
                    let key = self.key.clone();
                    let profile = self.stored(r0);
                    REZEROED.put(key, Arc::new(profile.values_m.clone()));
                    return profile;
                }
            };
            return Irregularity {
                x0_m: self.x0,
                dx_m: self.dx,
                values_m,
                lazy: None,
            };
        }
        Irregularity {
            x0_m: self.x0,
            dx_m: self.dx,
            values_m: Vec::new(),
            lazy: Some(Lazy {
                buf: self.buf,
                omega_first: self.omega_first,
                points: self.points,
                offset: r0,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Welch estimate (Hann window, 50 % overlap) of the one-sided PSD [m²/(rad/m)] of
    /// samples spaced `dx`; returns (Ω_k, S_k) for k = 1..seg/2.
    fn welch(values: &[f64], dx: f64, seg: usize) -> Vec<(f64, f64)> {
        let mut planner = FftPlanner::new();
        let fft = planner.plan_fft_forward(seg);
        let w: Vec<f64> = (0..seg)
            .map(|i| {
                let s = (core::f64::consts::PI * i as f64 / seg as f64).sin();
                s * s
            })
            .collect();
        let w2: f64 = w.iter().map(|v| v * v).sum();
        let mut acc = vec![0.0; seg / 2 + 1];
        let mut count = 0;
        let mut start = 0;
        while start + seg <= values.len() {
            let seg_vals = &values[start..start + seg];
            let mean = seg_vals.iter().sum::<f64>() / seg as f64;
            let mut buf: Vec<Complex<f64>> = seg_vals
                .iter()
                .zip(w.iter())
                .map(|(v, w)| Complex::new((v - mean) * w, 0.0))
                .collect();
            fft.process(&mut buf);
            for k in 0..acc.len() {
                acc[k] += buf[k].norm_sqr();
            }
            count += 1;
            start += seg / 2;
        }
        let d_omega = 2.0 * core::f64::consts::PI / (seg as f64 * dx);
        (1..seg / 2)
            .map(|k| {
                let s = 2.0 * dx * acc[k] / (count as f64 * 2.0 * core::f64::consts::PI * w2);
                (k as f64 * d_omega, s)
            })
            .collect()
    }

    #[test]
    fn sample_psd_matches_eq30() {
        let cfg = IrregularityConfig {
            enabled: true,
            ..IrregularityConfig::default()
        };
        // average the Welch estimate over seeds and compare band averages with the target
        let bands = [
            (0.1, 0.2),
            (0.2, 0.5),
            (0.5, 1.0),
            (1.0, 2.0),
            (2.0, 5.0),
            (5.0, 10.0),
        ];
        let mut est = [0.0f64; 6];
        let mut tgt = [0.0f64; 6];
        let seeds = 8;
        for seed in 0..seeds {
            let p = Irregularity::generate_raw(&cfg, 0.0, 2500.0, seed).unwrap();
            let spec = welch(&p.values_m, p.dx_m, 16384);
            for (b, &(lo, hi)) in bands.iter().enumerate() {
                let (mut s_e, mut s_t, mut c) = (0.0, 0.0, 0.0);
                for &(w, s) in spec.iter().filter(|(w, _)| *w >= lo && *w < hi) {
                    s_e += s;
                    s_t += target_psd(&cfg, w);
                    c += 1.0;
                }
                assert!(c > 0.0);
                est[b] += s_e / c / seeds as f64;
                tgt[b] += s_t / c / seeds as f64;
            }
        }
        for b in 0..bands.len() {
            let ratio = est[b] / tgt[b];
            assert!(
                (ratio - 1.0).abs() < 0.15,
                "band {:?}: estimated {:.3e}, target {:.3e}, ratio {ratio:.3}",
                bands[b],
                est[b],
                tgt[b]
            );
        }
    }

    #[test]
    fn variance_matches_integral_of_psd() {
        let cfg = IrregularityConfig {
            enabled: true,
            omega_r_radpm: 0.0206,
            omega_c_radpm: 0.8246,
            omega_min_radpm: 0.1,
            ..IrregularityConfig::default()
        };
        // ∫ S over [Ω_min, Ω_max] by the midpoint rule on a fine grid
        let n = 200_000;
        let dw = (cfg.omega_max_radpm - cfg.omega_min_radpm) / n as f64;
        let var_t: f64 = (0..n)
            .map(|i| target_psd(&cfg, cfg.omega_min_radpm + (i as f64 + 0.5) * dw) * dw)
            .sum();
        let mut var_e = 0.0;
        let seeds = 16;
        for seed in 0..seeds {
            let p = Irregularity::generate_raw(&cfg, 0.0, 640.0, 100 + seed).unwrap();
            let mean = p.values_m.iter().sum::<f64>() / p.values_m.len() as f64;
            var_e += p.values_m.iter().map(|v| (v - mean).powi(2)).sum::<f64>()
                / p.values_m.len() as f64
                / seeds as f64;
        }
        assert!(
            (var_e / var_t - 1.0).abs() < 0.1,
            "variance {var_e:.3e} vs ∫S = {var_t:.3e}"
        );
    }

    #[test]
    fn interpolation_and_rezeroing() {
        let cfg = IrregularityConfig::default();
        let p = Irregularity::generate(&cfg, 10.0, 100.0, 3).unwrap();
        assert_eq!(p.at(5.0), 0.0);
        assert!(p.at(10.0).abs() < 1e-15);
        assert!(p.at(50.0).is_finite());
        assert!(p.dx_m < 0.02);
    }

    #[test]
    fn lazy_profile_is_the_stored_one_bit_for_bit_and_bounded() {
        let cfg = IrregularityConfig {
            enabled: true,
            ..IrregularityConfig::default()
        };
        let stored = Irregularity::generate(&cfg, 120.0, 1200.0, 7).unwrap();
        let lazy = Irregularity::generate_lazy(&cfg, 120.0, 1200.0, 7).unwrap();
        assert!(!stored.values_m.is_empty() && lazy.values_m.is_empty());
        assert_eq!(stored.points(), lazy.points());
        for j in 0..20_000 {
            let x = 100.0 + j as f64 * 0.0551;
            assert_eq!(stored.at(x).to_bits(), lazy.at(x).to_bits(), "x = {x}");
        }
        // A profile of 10⁷ m (10⁵ s at 360 km/h) keeps only the FFT buffer.
        let long = Irregularity::generate(&cfg, 120.0, 1.0e7, 7).unwrap();
        assert!(long.values_m.is_empty() && long.points() > 100_000_000);
        assert_eq!(long.at(1000.0).to_bits(), stored.at(1000.0).to_bits());
    }
}
