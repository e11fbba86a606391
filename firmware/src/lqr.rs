//! The LQR actuator on the car body's vertical motion (Eqs. 9–15, NOTES #10).
//!
//! For the double integrator M0 ü = g + f (Eqs. 7–8: A = [[0, 1], [0, 0]], B = [0, 1/M0]ᵀ),
//! Q = diag(k_w, 0) (Eq. 12) and R = k_w/χ², the optimal state feedback is
//! g = −(√(2 M0 χ) u̇_v + χ u_v) (Eq. 14 with √(k_w/R) = χ): a spring χ and a damper
//! √(2 M0 χ), damping ratio 1/√2, independent of k_w.
//!
//! Factor-2 conventions: the paper writes the Riccati equation as
//! P A + Aᵀ P − ½ P B R⁻¹ Bᵀ P + 2Q = 0 with G = −½ R⁻¹ Bᵀ P (Eqs. 10–11). Substituting
//! P = 2 P_s turns it into twice the standard CARE Aᵀ P_s + P_s A − P_s B R⁻¹ Bᵀ P_s + Q = 0,
//! and G = −½ R⁻¹ Bᵀ (2 P_s) = −R⁻¹ Bᵀ P_s: both conventions give the same gain
//! (`firmware/tests/lqr_riccati.rs` checks this numerically).
//!
//! The gains are computed once ([`LqrGains::closed_form`], or taken from
//! `ControllerParams`, which uses the same closed form in f64); a tick costs two multiplies,
//! an add and the clamp.

use crate::pid::finite_or;

/// State-feedback gains and force limit of the LQR actuator (Eq. 14).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqrGains {
    /// χ, the position gain [N/m].
    pub k_pos_npm: f32,
    /// √(2 M0 χ), the velocity gain [N·s/m].
    pub k_vel_nspm: f32,
    /// Largest |g| the actuator delivers [N].
    pub force_limit_n: f32,
}

impl LqrGains {
    /// The closed form of Eq. 14 / NOTES #10 for total mass `total_mass_kg` [kg] and χ
    /// `chi_npm` [N/m] (χ ≤ 0 or non-finite switches the actuator off, Eq. 15 with χ → 0).
    pub fn closed_form(total_mass_kg: f32, chi_npm: f32, force_limit_n: f32) -> Self {
        let chi = finite_or(chi_npm, 0.0).max(0.0);
        let m0 = finite_or(total_mass_kg, 0.0).max(0.0);
        Self::from_gains(chi, libm::sqrtf(2.0 * m0 * chi), force_limit_n)
    }

    /// Gains given directly (e.g. from `ControllerParams`); non-finite or negative values are
    /// replaced by 0, a non-finite limit by 0 (actuator off).
    pub fn from_gains(k_pos_npm: f32, k_vel_nspm: f32, force_limit_n: f32) -> Self {
        Self {
            k_pos_npm: finite_or(k_pos_npm, 0.0).max(0.0),
            k_vel_nspm: finite_or(k_vel_nspm, 0.0).max(0.0),
            force_limit_n: finite_or(force_limit_n, 0.0).abs(),
        }
    }

    /// g = −(k_vel u̇_v + χ u_v) (Eq. 14) for displacement `disp_m` [m] and velocity
    /// `vel_mps` [m/s], clamped to ±`force_limit_n`; returns the force [N] and whether it was
    /// limited. A NaN (only possible from overflowing inputs) gives 0 N, flagged as limited.
    #[inline]
    pub fn force(&self, disp_m: f32, vel_mps: f32) -> (f32, bool) {
        let g = -(self.k_vel_nspm * vel_mps + self.k_pos_npm * disp_m);
        if g > self.force_limit_n {
            (self.force_limit_n, true)
        } else if g < -self.force_limit_n {
            (-self.force_limit_n, true)
        } else if !g.is_nan() {
            (g, false)
        } else {
            (0.0, true)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_values() {
        let g = LqrGains::closed_form(53_000.0, 100.0, 1.0e5);
        assert_eq!(g.k_pos_npm, 100.0);
        assert!((g.k_vel_nspm - 3255.7641).abs() < 1e-2, "{}", g.k_vel_nspm);
        let (f, lim) = g.force(0.01, -0.1);
        assert!((f - (-(3255.7641 * -0.1) - 1.0)).abs() < 1e-2);
        assert!(!lim);
        let (f, lim) = g.force(1.0e4, 0.0);
        assert_eq!((f, lim), (-1.0e5, true));
        let off = LqrGains::closed_form(53_000.0, 0.0, 1.0e5);
        assert_eq!(off.force(1.0, 1.0), (-0.0, false));
    }
}
