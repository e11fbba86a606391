//! The target statistics of the turbulence: the Kaimal / Simiu–Scanlan along-wind spectrum
//! (Eq. 24, per Hz, NOTES #18), the exponential coherence and its lower-triangular factor
//! G_jn (Eq. 25).
//!
//! Units (NOTES #18): ω in Eqs. 24–25 is in rad/s and appears only as n = ω/2π [Hz]; S is a
//! one-sided density per Hz, so ∫₀^∞ S(n) dn = 6 u*² is the variance; the amplitude of each
//! harmonic in Eq. 23 is √(2 S(n_i) Δf) with Δf in Hz (the paper's "Δω = 0.002 Hz").

use maglev_scenario::WindConfig;

/// von Kármán's constant, written K in Eq. 24 (NOTES #5).
pub const VON_KARMAN: f64 = 0.4;

/// The parameters of the target spectrum and coherence (Eqs. 24–25).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WindSpectrum {
    /// Mean wind speed U at height z [m/s].
    pub mean_speed_mps: f64,
    /// Height z [m].
    pub height_m: f64,
    /// Ground roughness z0 [m].
    pub roughness_m: f64,
    /// Coherence decay factor λ [-].
    pub coherence_decay: f64,
}

impl WindSpectrum {
    /// The spectrum parameters of a wind config (Section 6.4 defaults).
    pub fn from_config(cfg: &WindConfig) -> Self {
        Self {
            mean_speed_mps: cfg.mean_speed_mps,
            height_m: cfg.height_m,
            roughness_m: cfg.roughness_m,
            coherence_decay: cfg.coherence_decay,
        }
    }

    /// Shear velocity u* = K U / ln(z/z0) of Eq. 24 (the paper's Ū) [m/s]; 0 for U ≤ 0.
    pub fn shear_velocity_mps(&self) -> f64 {
        if self.mean_speed_mps > 0.0 {
            VON_KARMAN * self.mean_speed_mps / (self.height_m / self.roughness_m).ln()
        } else {
            0.0
        }
    }

    /// Eq. 24 as a one-sided density per Hz of n = ω/2π (NOTES #18):
    /// S(n) = 200 u*² (z/U) / (1 + 50 n z/U)^{5/3} [m²/s²/Hz]. 0 for U ≤ 0 (the limit).
    pub fn psd_per_hz(&self, n_hz: f64) -> f64 {
        let u = self.mean_speed_mps;
        if u <= 0.0 {
            return 0.0;
        }
        let us = self.shear_velocity_mps();
        let zu = self.height_m / u;
        200.0 * us * us * zu / (1.0 + 50.0 * n_hz.abs() * zu).powf(5.0 / 3.0)
    }

    /// ∫₀^{n_c} S(n) dn = 6 u*² [1 − (1 + 50 n_c z/U)^{−2/3}] (closed form of Eq. 24) [m²/s²];
    /// `f64::INFINITY` gives the full 6 u*² (NOTES #18).
    pub fn variance_up_to(&self, cutoff_hz: f64) -> f64 {
        let us = self.shear_velocity_mps();
        if us == 0.0 {
            return 0.0;
        }
        let a = 50.0 * self.height_m / self.mean_speed_mps;
        6.0 * us * us * (1.0 - (1.0 + a * cutoff_hz.max(0.0)).powf(-2.0 / 3.0))
    }

    /// Coherence between two points `separation_m` apart at frequency n (Eq. 25):
    /// exp(−λ ω ℓ / (2π U)) = exp(−λ n ℓ / U) with ω = 2π n in rad/s (Davenport's form).
    /// U = 0: 1 at zero separation or frequency, else 0 (the limit), never NaN.
    pub fn coherence(&self, n_hz: f64, separation_m: f64) -> f64 {
        let a = self.decay_exponent(n_hz, separation_m);
        (-a).exp()
    }

    /// a = λ n ℓ / U ≥ 0 so that the coherence is e^{−a}; +∞ for U = 0 and n ℓ ≠ 0.
    pub fn decay_exponent(&self, n_hz: f64, separation_m: f64) -> f64 {
        let nl = (n_hz * separation_m).abs();
        if nl == 0.0 {
            0.0
        } else if self.mean_speed_mps > 0.0 {
            self.coherence_decay * nl / self.mean_speed_mps
        } else {
            f64::INFINITY
        }
    }
}

/// The two numbers that define G_jn (Eq. 25) for equally spaced points at one frequency:
/// C = e^{−a} (coherence of neighbours) and √(1 − C²), computed as √(−expm1(−2a)) so it stays
/// accurate (and ≥ 0, never NaN) as C → 1.
pub fn neighbour_factors(a: f64) -> (f64, f64) {
    let c = (-a).exp();
    let s = (-(-2.0 * a).exp_m1()).max(0.0).sqrt();
    (c, s)
}

/// The lower-triangular G of Eq. 25 for `points` equally spaced points with neighbour
/// coherence C = e^{−a}: G_j1 = C^{j−1}, G_jn = C^{j−n} √(1−C²) for 2 ≤ n ≤ j, 0 above the
/// diagonal (0-based here). It is exactly the Cholesky factor of the coherence matrix
/// [C^{|j−n|}] (the AR(1) / Kac–Murdock–Szegő matrix), so it exists for every C in [0, 1],
/// with no decomposition that could fail where the matrix is nearly singular (NOTES #17).
/// Row-major, `points × points`.
pub fn coherence_factor(a: f64, points: usize) -> Vec<f64> {
    let (_, s) = neighbour_factors(a);
    let mut g = vec![0.0; points * points];
    for j in 0..points {
        for n in 0..=j {
            // C^{j−n} = e^{−a (j−n)}; exp of a product avoids 0·∞ when a = ∞ and j = n.
            let p = if j == n {
                1.0
            } else {
                (-a * (j - n) as f64).exp()
            };
            g[j * points + n] = if n == 0 { p } else { p * s };
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> WindSpectrum {
        WindSpectrum::from_config(&WindConfig::default())
    }

    #[test]
    fn shear_velocity_and_total_variance_match_notes_18() {
        let s = paper();
        let us = s.shear_velocity_mps();
        // 0.4·15/ln(5/0.012) = 6/6.0323 = 0.99465
        assert!((us - 0.99465).abs() < 1e-4, "u* = {us}");
        let var = s.variance_up_to(f64::INFINITY);
        assert!((var - 6.0 * us * us).abs() < 1e-12);
        assert!((var - 5.936).abs() < 0.01, "6 u*² = {var}");
        // Cut at N_f Δf = 2.048 Hz: ≈ 91 % (NOTES #18).
        let cut = s.variance_up_to(2.048) / var;
        assert!(
            (cut - 0.907).abs() < 0.003,
            "fraction below 2.048 Hz = {cut}"
        );
    }

    #[test]
    fn closed_form_integral_matches_quadrature_per_hz() {
        // Trapezoidal quadrature of Eq. 24 over n in Hz must equal the closed form (and not 2π×).
        let s = paper();
        let (n_c, m) = (2.048, 200_000);
        let h = n_c / m as f64;
        let mut q = 0.5 * (s.psd_per_hz(0.0) + s.psd_per_hz(n_c));
        for k in 1..m {
            q += s.psd_per_hz(k as f64 * h);
        }
        q *= h;
        assert!(
            (q / s.variance_up_to(n_c) - 1.0).abs() < 1e-6,
            "quadrature {q}"
        );
    }

    #[test]
    fn coherence_is_davenport_in_hz() {
        let s = paper();
        // λ n ℓ / U = 7·0.1·6/15 = 0.28
        assert!((s.coherence(0.1, 6.0) - (-0.28f64).exp()).abs() < 1e-15);
        assert_eq!(s.coherence(0.0, 6.0), 1.0);
        let calm = WindSpectrum {
            mean_speed_mps: 0.0,
            ..s
        };
        assert_eq!(calm.coherence(0.1, 6.0), 0.0);
        assert_eq!(calm.coherence(0.1, 0.0), 1.0);
        assert_eq!(calm.psd_per_hz(0.1), 0.0);
        assert_eq!(calm.variance_up_to(2.0), 0.0);
    }

    /// G Gᵀ must reproduce [C^{|j−n|}] to round-off for N_s = 400, from C ≈ 1 − 1e-12 (where a
    /// generic Cholesky loses all accuracy) to C = 0, with no NaN.
    #[test]
    fn factor_reproduces_coherence_matrix_even_near_one() {
        let ns = 400;
        for &a in &[
            0.0,
            1e-12,
            1e-6,
            1e-3,
            0.05,
            1.0,
            30.0,
            800.0,
            f64::INFINITY,
        ] {
            let g = coherence_factor(a, ns);
            assert!(g.iter().all(|v| v.is_finite()), "non-finite G for a = {a}");
            let mut worst: f64 = 0.0;
            for j in (0..ns).step_by(7) {
                for k in (0..=j).step_by(5) {
                    let mut sum = 0.0;
                    for n in 0..=k {
                        sum += g[j * ns + n] * g[k * ns + n];
                    }
                    let target = if j == k {
                        1.0
                    } else {
                        (-a * (j - k) as f64).exp()
                    };
                    worst = worst.max((sum - target).abs());
                }
            }
            assert!(worst < 1e-12, "a = {a}: max |GGᵀ − C| = {worst:e}");
            // Upper triangle is zero.
            assert_eq!(g[ns - 1], 0.0);
        }
    }
}
