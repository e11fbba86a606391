//! The magnets and their coils: G_k = κ0 γ_k² (Eqs. 2–3) and Γ0 dγ_k/dt + R0 γ_k h_k = V_k
//! (Eq. 4), stepped by the trapezoidal rule and solved in closed form for the trial gap.

/// The magnets' constants (Table 2, Eqs. 2–4).
#[derive(Clone, Copy, Debug)]
pub(crate) struct CoilConsts {
    /// γ0 = i0/h0 [A/m].
    pub gamma0: f64,
    /// κ0 [N m²/A²] (Eq. 2).
    pub kappa0: f64,
    /// Γ0 [H m] (Eq. 4).
    pub ind: f64,
    /// R0 [Ω].
    pub r0: f64,
    /// h0 [m].
    pub h0: f64,
    /// Amplifier range [V].
    pub v_min: f64,
    /// Amplifier range [V].
    pub v_max: f64,
}

/// One coil at the start of a step and the gaps at both ends.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CoilStart {
    /// γ_k at the start [A/m].
    pub gamma_apm: f64,
    /// Paper loop: ∫e_k dt at the start.
    pub integral: f64,
    /// h_k at the start [m].
    pub gap0_m: f64,
    /// Trial h_k at the end [m].
    pub gap1_m: f64,
}

/// One coil at the end of a step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CoilEnd {
    /// γ_k [A/m].
    pub gamma_apm: f64,
    /// ∫e_k dt (unchanged in the sampled loop).
    pub integral: f64,
    /// V_k in effect [V].
    pub voltage_v: f64,
}

impl CoilConsts {
    /// G = κ0 γ² [N] (Eq. 2).
    #[inline]
    pub fn force_n(&self, gamma_apm: f64) -> f64 {
        self.kappa0 * gamma_apm * gamma_apm
    }

    /// Eq. 4 with the voltage `held_v` held over the step (zero-order hold), trapezoidal:
    /// Γ0 (γ1 − γ0) = h V − (h/2) R0 (γ0 h_0 + γ1 h_1).
    #[inline]
    pub fn held_voltage_step(&self, h: f64, c: &CoilStart, held_v: f64) -> CoilEnd {
        let (g0, hg0, hg1) = (c.gamma_apm, c.gap0_m, c.gap1_m);
        let g1 = (self.ind * g0 + h * held_v - 0.5 * h * self.r0 * g0 * hg0)
            / (self.ind + 0.5 * h * self.r0 * hg1);
        CoilEnd {
            gamma_apm: g1,
            integral: c.integral,
            voltage_v: held_v,
        }
    }
}
