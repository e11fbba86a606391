//! Linear stability of the paper's closed loop on a rigid guideway (NOTES #19).
//!
//! Linearising Eqs. 1–6 about the equilibrium with K identical magnets gives, for the vertical
//! mode (all e_k equal) with the LQR force g = −(c u̇ + χ u):
//!
//! ```text
//! [(Γ0 + K_d) s² + (K_p + R0 h0) s + K_i] (M0 s² + c s + χ) + 2 f0 R0 s = 0
//! ```
//!
//! (for χ = 0 this is s · [M0 (Γ0+K_d) s³ + M0 (K_p + R0 h0) s² + M0 K_i s + 2 f0 R0]), and for
//! the pitch mode (e_k = d_k ε):
//!
//! ```text
//! I_vT [(Γ0 + K_d) s³ + (K_p + R0 h0) s² + K_i s] + (2 f0 R0 / K) Σ d_k² = 0 .
//! ```
//!
//! The roots are found as eigenvalues of the companion matrix.

use maglev_scenario::Scenario;
use maglev_scenario::VehicleDerived;
use maglev_shared::params::lqr_gains;
use nalgebra::DMatrix;

/// A complex root `re + i·im` [1/s].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Pole {
    /// Real part [1/s] (> 0: growing).
    pub re: f64,
    /// Imaginary part [rad/s].
    pub im: f64,
}

/// PID gains.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Gains {
    /// K_p.
    pub kp: f64,
    /// K_i.
    pub ki: f64,
    /// K_d.
    pub kd: f64,
}

/// Poles of the linearised loop.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LinearStability {
    /// Vertical-mode poles (the structural s = 0 root is removed when χ = 0).
    pub vertical: Vec<Pole>,
    /// Pitch-mode poles.
    pub pitch: Vec<Pole>,
    /// The Routh condition of the χ = 0 vertical cubic: M0 (K_p + R0 h0) K_i − 2 (Γ0 + K_d) f0 R0
    /// (> 0 stable).
    pub routh_margin: f64,
}

impl LinearStability {
    /// The largest real part over both modes [1/s].
    pub fn max_growth_per_s(&self) -> f64 {
        self.vertical
            .iter()
            .chain(self.pitch.iter())
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Whether every pole is in the open left half plane.
    pub fn is_stable(&self) -> bool {
        self.max_growth_per_s() < 0.0
    }
}

/// Roots of the polynomial with coefficients `c[0] s^n + c[1] s^(n-1) + … + c[n]`.
pub fn roots(coeffs: &[f64]) -> Vec<Pole> {
    let c: Vec<f64> = coeffs.iter().copied().skip_while(|c| *c == 0.0).collect();
    if c.len() < 2 {
        return Vec::new();
    }
    let n = c.len() - 1;
    let mut m = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        m[(0, j)] = -c[j + 1] / c[0];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    let mut out: Vec<Pole> = m
        .complex_eigenvalues()
        .iter()
        .map(|z| Pole { re: z.re, im: z.im })
        .collect();
    out.sort_by(|a, b| b.re.total_cmp(&a.re).then(a.im.total_cmp(&b.im)));
    out
}

fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Linear stability of `scenario`'s vehicle with gains `g` (χ from the scenario).
pub fn linear_stability(scenario: &Scenario, g: Gains) -> LinearStability {
    let d = VehicleDerived::from_scenario(scenario);
    let h0 = scenario.magnets.nominal_gap_m;
    let r0 = scenario.magnets.resistance_ohm;
    let (chi, c) = lqr_gains(d.total_mass_kg, scenario.controller.lqr.chi);
    let coil = [d.inductance_hm + g.kd, g.kp + r0 * h0, g.ki];
    let vertical = if chi > 0.0 {
        let mut p = poly_mul(&coil, &[d.total_mass_kg, c, chi]);
        // + 2 f0 R0 s  (coefficient of s¹ is p[3] in a degree-4 polynomial)
        p[3] += 2.0 * d.weight_n * r0;
        roots(&p)
    } else {
        let m0 = d.total_mass_kg;
        roots(&[
            m0 * coil[0],
            m0 * coil[1],
            m0 * coil[2],
            2.0 * d.weight_n * r0,
        ])
    };
    let k = d.magnet_count as f64;
    let sum_d2: f64 = scenario
        .vehicle
        .magnet_positions_m
        .iter()
        .map(|x| x * x)
        .sum();
    let i = d.pitch_inertia_kgm2;
    let pitch = roots(&[
        i * coil[0],
        i * coil[1],
        i * coil[2],
        2.0 * d.weight_n * r0 * sum_d2 / k,
    ]);
    let routh_margin = d.total_mass_kg * (g.kp + r0 * h0) * g.ki - 2.0 * coil[0] * d.weight_n * r0;
    LinearStability {
        vertical,
        pitch,
        routh_margin,
    }
}

/// Ziegler–Nichols PID rule from the critical gain and period (Section 6.1):
/// K_p = 0.6 K_cr, K_i = 1.2 K_cr/T_cr, K_d = K_cr T_cr/8.
pub fn ziegler_nichols(k_cr: f64, t_cr_s: f64) -> Gains {
    Gains {
        kp: 0.6 * k_cr,
        ki: 1.2 * k_cr / t_cr_s,
        kd: k_cr * t_cr_s / 8.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(gap: f64, positions: &[f64], mw: f64, kp: f64, ki: f64, kd: f64) -> Scenario {
        let mut s = Scenario::default();
        s.magnets.nominal_gap_m = gap;
        s.vehicle.magnet_positions_m.clear();
        for p in positions {
            s.vehicle.magnet_positions_m.push(*p);
        }
        s.vehicle.magnet_mass_kg = mw;
        s.controller.kp = kp;
        s.controller.ki = ki;
        s.controller.kd = kd;
        s
    }

    #[test]
    fn roots_of_known_polynomial() {
        // (s+1)(s+2)(s^2+4) = s^4 + 3 s^3 + 6 s^2 + 12 s + 8
        let r = roots(&[1.0, 3.0, 6.0, 12.0, 8.0]);
        let mut re: Vec<f64> = r.iter().map(|p| p.re).collect();
        re.sort_by(f64::total_cmp);
        assert!((re[0] + 2.0).abs() < 1e-9 && (re[1] + 1.0).abs() < 1e-9);
        assert!(re[2].abs() < 1e-9 && re[3].abs() < 1e-9);
    }

    /// NOTES #19: EMS-MG with Table 3 gains is stable (poles ≈ −1.4, −2.2 ± 7.8i); EDS-MG is
    /// not (≈ +0.34 ± 1.12i vertical, ≈ +0.54 ± 1.34i pitch).
    #[test]
    fn table3_stability_matches_notes() {
        let ems = scenario(
            0.02,
            &[9.375, 3.125, -3.125, -9.375],
            2000.0,
            1.2,
            15.0,
            0.04,
        );
        let s = linear_stability(
            &ems,
            Gains {
                kp: 1.2,
                ki: 15.0,
                kd: 0.04,
            },
        );
        assert!(s.routh_margin > 0.0);
        assert!(s.vertical.iter().all(|p| p.re < 0.0), "{:?}", s.vertical);
        assert!(
            s.vertical
                .iter()
                .any(|p| (p.re + 1.4).abs() < 0.1 && p.im.abs() < 1e-6)
        );
        assert!(
            s.vertical
                .iter()
                .any(|p| (p.re + 2.2).abs() < 0.1 && (p.im.abs() - 7.8).abs() < 0.2)
        );

        let eds = scenario(0.15, &[12.5, -12.5], 4000.0, 1.2, 16.0, 0.036);
        let s = linear_stability(
            &eds,
            Gains {
                kp: 1.2,
                ki: 16.0,
                kd: 0.036,
            },
        );
        assert!(s.routh_margin < 0.0);
        let v = s.vertical.iter().find(|p| p.re > 0.0).unwrap();
        assert!(
            (v.re - 0.34).abs() < 0.03 && (v.im.abs() - 1.12).abs() < 0.05,
            "{v:?}"
        );
        let p = s.pitch.iter().find(|p| p.re > 0.0).unwrap();
        assert!(
            (p.re - 0.54).abs() < 0.05 && (p.im.abs() - 1.34).abs() < 0.08,
            "{p:?}"
        );
    }

    #[test]
    fn p_only_is_never_stable() {
        let ems = Scenario::default();
        for kp in [0.1, 1.0, 2.0, 10.0, 100.0] {
            let s = linear_stability(
                &ems,
                Gains {
                    kp,
                    ki: 0.0,
                    kd: 0.0,
                },
            );
            assert!(!s.is_stable(), "kp = {kp}");
        }
    }

    #[test]
    fn zn_rule_reproduces_table3() {
        let g = ziegler_nichols(2.0, 0.16);
        assert!(
            (g.kp - 1.2).abs() < 1e-12
                && (g.ki - 15.0).abs() < 1e-12
                && (g.kd - 0.04).abs() < 1e-12
        );
    }
}
