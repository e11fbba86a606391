//! The paper's continuous-time loop (`controller.loop = "paper"`), evaluated inside the plant
//! step: V_k = V0_k + K_p e_k + K_i ∫e_k + K_d ė_k with e_k = γ0 − γ_k (Eq. 5, whose derivative
//! is Eq. 6 with NOTES #2), and the LQR actuator g = −(χ u_v + √(2 M0 χ) u̇_v) (Eq. 14) taken
//! implicitly at the end of the step (Eq. 15). No voltage or force limits apply in this form.
//!
//! This is a second control law, not physics: the plant reaches it only through
//! [`crate::loop_closure::LoopClosure`].

use crate::coils::{CoilConsts, CoilEnd, CoilStart};
use crate::state::CarState;

/// Gains of the paper's loop (Table 3, Eqs. 5 and 14).
#[derive(Clone, Copy, Debug)]
pub(crate) struct PaperLaw {
    /// K_p [V m/A].
    pub kp: f64,
    /// K_i [V m/(A s)].
    pub ki: f64,
    /// K_d [V m s/A].
    pub kd: f64,
    /// χ [N/m] (Eq. 14).
    pub lqr_pos: f64,
    /// √(2 M0 χ) [N s/m] (Eq. 14).
    pub lqr_vel: f64,
}

impl PaperLaw {
    /// Eq. 4 closed by Eq. 5, trapezoidal in γ and ∫e and solved for γ1 at the trial gap:
    /// (Γ0 + K_d) γ̇ = V0 + K_p e + K_i E − R0 γ h, e = γ0 − γ, Ė = e. `bias_v` is V0_k.
    #[inline]
    pub fn coil_step(&self, coil: &CoilConsts, h: f64, c: &CoilStart, bias_v: f64) -> CoilEnd {
        let (g0, hg0, hg1) = (c.gamma_apm, c.gap0_m, c.gap1_m);
        let gp = coil.ind + self.kd;
        let e0 = coil.gamma0 - g0;
        let big_e0 = c.integral;
        let phi0 = (bias_v + self.kp * e0 + self.ki * big_e0 - coil.r0 * g0 * hg0) / gp;
        let rhs = g0
            + 0.5 * h * phi0
            + 0.5
                * h
                * (bias_v
                    + self.kp * coil.gamma0
                    + self.ki * (big_e0 + 0.5 * h * (e0 + coil.gamma0)))
                / gp;
        let lhs = 1.0 + 0.5 * h * (self.kp + 0.5 * h * self.ki + coil.r0 * hg1) / gp;
        let g1 = rhs / lhs;
        let e1 = coil.gamma0 - g1;
        let big_e1 = big_e0 + 0.5 * h * (e0 + e1);
        let phi1 = (bias_v + self.kp * e1 + self.ki * big_e1 - coil.r0 * g1 * hg1) / gp;
        CoilEnd {
            gamma_apm: g1,
            integral: big_e1,
            // V = Γ0 γ̇ + R0 γ h
            voltage_v: coil.ind * phi1 + coil.r0 * g1 * hg1,
        }
    }

    /// M0 ü + √(2M0χ) u̇ + χ u = f (Eq. 15) solved for ü1 with u1, u̇1 from Newmark; returns ü1
    /// and the LQR force g1 at the end of the step.
    #[inline]
    pub fn vertical_acceleration(&self, c0: &CarState, f_ext: f64, m0: f64, h: f64) -> (f64, f64) {
        let u_pred = c0.u_m + h * c0.du_mps + 0.25 * h * h * c0.ddu_mps2;
        let v_pred = c0.du_mps + 0.5 * h * c0.ddu_mps2;
        let a1 = (f_ext - self.lqr_pos * u_pred - self.lqr_vel * v_pred)
            / (m0 + 0.25 * h * h * self.lqr_pos + 0.5 * h * self.lqr_vel);
        let u1 = u_pred + 0.25 * h * h * a1;
        let v1 = v_pred + 0.5 * h * a1;
        (a1, -(self.lqr_pos * u1 + self.lqr_vel * v1))
    }
}
