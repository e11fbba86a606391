//! The car (Eq. 1): a rigid 2D body in heave u_v and pitch θ_v, advanced by the Newmark
//! constant-average-acceleration rule (Section 4).

use crate::state::CarState;

/// The car's constants (NOTES #3).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CarConsts {
    /// M0 = m_v l + K m_w [kg].
    pub m0: f64,
    /// I_vT [kg m²].
    pub inertia: f64,
    /// f0 = M0 g, the weight [N].
    pub f0: f64,
}

impl CarState {
    /// The explicit predictor: the state after `h` at constant acceleration.
    #[inline]
    pub(crate) fn extrapolated(&self, h: f64) -> CarState {
        CarState {
            u_m: self.u_m + h * self.du_mps + 0.5 * h * h * self.ddu_mps2,
            du_mps: self.du_mps + h * self.ddu_mps2,
            ddu_mps2: self.ddu_mps2,
            theta_rad: self.theta_rad + h * self.dtheta_radps + 0.5 * h * h * self.ddtheta_radps2,
            dtheta_radps: self.dtheta_radps + h * self.ddtheta_radps2,
            ddtheta_radps2: self.ddtheta_radps2,
        }
    }

    /// Newmark (γ = ½, β = ¼) from this state over `h` to the end accelerations ü1, θ̈1.
    #[inline]
    pub(crate) fn newmark(&self, h: f64, ddu1: f64, ddth1: f64) -> CarState {
        CarState {
            u_m: self.u_m + h * self.du_mps + 0.25 * h * h * (self.ddu_mps2 + ddu1),
            du_mps: self.du_mps + 0.5 * h * (self.ddu_mps2 + ddu1),
            ddu_mps2: ddu1,
            theta_rad: self.theta_rad
                + h * self.dtheta_radps
                + 0.25 * h * h * (self.ddtheta_radps2 + ddth1),
            dtheta_radps: self.dtheta_radps + 0.5 * h * (self.ddtheta_radps2 + ddth1),
            ddtheta_radps2: ddth1,
        }
    }
}

/// Σ G_k and Σ G_k d_k: the levitation force and its moment about the midpoint (Eq. 1).
#[inline]
pub(crate) fn force_and_moment(force_n: &[f64], d: &[f64]) -> (f64, f64) {
    let sum_g: f64 = force_n.iter().sum();
    let sum_gd: f64 = force_n.iter().zip(d).map(|(g, d)| g * d).sum();
    (sum_g, sum_gd)
}
