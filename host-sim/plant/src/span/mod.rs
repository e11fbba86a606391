//! One simply supported guideway span in Galerkin sine modes (Eqs. 18–22).
//!
//! u_j(x, t) = Σ_n q_n(t) sin(nπx/L) (Eq. 20) and, per mode (Eq. 21 divided by m),
//! q̈_n + (c/m) q̇_n + ω_n² q_n = f_n(t),  f_n = p_n/m = −(2/(m L)) Σ_k P_k sin(nπ ξ_k/L) (Eq. 22),
//! with ω_n = (nπ/L)² √(EI/m) and P_k the downward load of magnet k at local position ξ_k.
//!
//! Each modal equation is advanced over a step of length h by a fixed linear map
//! x₁ = A x₀ + b₀ f(t₀) + b₁ f(t₀+h) of the modal state x = (q, q̇). Two schemes are offered:
//! [`ModalScheme::Exact`] integrates the modal equation exactly for a load that varies linearly
//! over the step (NOTES #20: no period error, no artificial damping even for the 2.6 kHz modes);
//! [`ModalScheme::Newmark`] is the constant-average-acceleration Newmark rule of Section 4.

/// How each modal equation is advanced over one plant step (NOTES #20).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ModalScheme {
    /// Exact solution of the modal equation for a load linear over the step (default).
    #[default]
    Exact,
    /// Newmark constant average acceleration (γ = 1/2, β = 1/4), as in Section 4.
    Newmark,
}

/// The modal model of one span: frequencies, damping and the per-mode step maps (Eqs. 20–22).
#[derive(Clone, Debug)]
pub struct SpanModel {
    /// Span length L [m].
    pub length_m: f64,
    /// Mass per unit length m [kg/m].
    pub mass_per_m_kgpm: f64,
    /// ω_n = (nπ/L)² √(EI/m) [rad/s], n = 1.. (Eq. 21).
    pub omega_radps: Vec<f64>,
    /// ω_n² [rad²/s²] (the stiffness term of Eq. 21, squared once here).
    omega_sq: Vec<f64>,
    /// c/m [1/s] (Eq. 21; the same for every mode).
    pub damping_per_mass_ps: f64,
    /// Plant step h [s].
    pub step_s: f64,
    /// The scheme the maps were built for.
    pub scheme: ModalScheme,
    maps: Vec<ModeMap>,
    /// The same maps' entries one array per entry (the corrector's loops vectorise over modes).
    soa: MapColumns,
    /// sin(nπ/2): the mode shapes at mid-span.
    mid_shape: Vec<f64>,
}

/// The state of one span: modal displacements and velocities, and the modal load per unit
/// mass f_n at the state's time (Eqs. 21–22).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpanState {
    /// q_n [m].
    pub q_m: Vec<f64>,
    /// dq_n/dt [m/s].
    pub qd_mps: Vec<f64>,
    /// f_n = p_n/m [m/s²] acting now.
    pub load_mps2: Vec<f64>,
}

impl SpanState {
    /// A span at rest, unloaded, with `modes` modes.
    pub fn at_rest(modes: usize) -> Self {
        Self {
            q_m: vec![0.0; modes],
            qd_mps: vec![0.0; modes],
            load_mps2: vec![0.0; modes],
        }
    }
}

/// Fill `out[n-1] = sin(nθ)` for n = 1..=out.len() by the Chebyshev recurrence.
#[inline]
pub fn sines(theta: f64, out: &mut [f64]) {
    let (s1, c1) = theta.sin_cos();
    let two_c = 2.0 * c1;
    let mut prev = 0.0;
    let mut cur = s1;
    for o in out.iter_mut() {
        *o = cur;
        let next = two_c * cur - prev;
        prev = cur;
        cur = next;
    }
}

mod free_bank;
pub mod lanes;
mod mode_map;
mod shapes;
mod stepping;
#[cfg(test)]
mod tests;

pub use free_bank::FreeBank;
use mode_map::{MapColumns, ModeMap};

impl SpanModel {
    /// Build the modal model of a span with `modes` sine modes, advanced by steps of `step_s`.
    /// Fails when a parameter is not positive and finite.
    pub fn new(
        length_m: f64,
        flexural_rigidity_nm2: f64,
        mass_per_m_kgpm: f64,
        damping_nspm2: f64,
        modes: usize,
        step_s: f64,
        scheme: ModalScheme,
    ) -> Result<Self, crate::PlantError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(length_m)
            && pos(flexural_rigidity_nm2)
            && pos(mass_per_m_kgpm)
            && pos(step_s)
            && damping_nspm2.is_finite()
            && damping_nspm2 >= 0.0
            && modes >= 1)
        {
            return Err(crate::Unusable::SpanModel {
                length_m,
                flexural_rigidity_nm2,
                mass_per_m_kgpm,
                damping_nspm2,
                modes,
                step_s,
            }
            .into());
        }
        let root = (flexural_rigidity_nm2 / mass_per_m_kgpm).sqrt();
        let cm = damping_nspm2 / mass_per_m_kgpm;
        let omega: Vec<f64> = (1..=modes)
            .map(|n| {
                let k = n as f64 * core::f64::consts::PI / length_m;
                k * k * root
            })
            .collect();
        let maps: Vec<ModeMap> = omega
            .iter()
            .map(|&w| match scheme {
                ModalScheme::Exact => ModeMap::exact(w, cm, step_s),
                ModalScheme::Newmark => ModeMap::newmark(w, cm, step_s),
            })
            .collect();
        let mid_shape = (1..=modes)
            .map(|n| match n % 4 {
                1 => 1.0,
                3 => -1.0,
                _ => 0.0,
            })
            .collect();
        let omega_sq = omega.iter().map(|w| w * w).collect();
        Ok(Self {
            length_m,
            mass_per_m_kgpm,
            omega_radps: omega,
            omega_sq,
            damping_per_mass_ps: cm,
            step_s,
            scheme,
            soa: MapColumns::of(&maps),
            maps,
            mid_shape,
        })
    }

    /// Number of modes.
    pub fn modes(&self) -> usize {
        self.omega_radps.len()
    }

    /// Undamped natural frequencies f_n = ω_n/2π [Hz] (Eq. 21).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega_radps
            .iter()
            .map(|w| w / (2.0 * core::f64::consts::PI))
            .collect()
    }

    /// Damped frequency of each mode as the step map itself propagates it [Hz]: the argument of
    /// the eigenvalues of A divided by 2π h (aliased above the Nyquist rate 1/(2h)).
    pub fn propagated_frequencies_hz(&self) -> Vec<f64> {
        self.maps
            .iter()
            .map(|m| {
                let tr = m.a[0][0] + m.a[1][1];
                let det = m.a[0][0] * m.a[1][1] - m.a[0][1] * m.a[1][0];
                // eigenvalues r e^{±iφ}: r² = det, 2 r cos φ = tr
                let r = det.max(0.0).sqrt();
                let c = if r > 0.0 {
                    (tr / (2.0 * r)).clamp(-1.0, 1.0)
                } else {
                    1.0
                };
                c.acos() / (2.0 * core::f64::consts::PI * self.step_s)
            })
            .collect()
    }

    /// Mechanical energy of the span (per the modal masses m L/2): Σ (mL/4)(q̇_n² + ω_n² q_n²) [J].
    pub fn energy_j(&self, state: &SpanState) -> f64 {
        let half_mass = self.mass_per_m_kgpm * self.length_m / 2.0;
        state
            .q_m
            .iter()
            .zip(state.qd_mps.iter())
            .zip(self.omega_radps.iter())
            .map(|((q, v), w)| 0.5 * half_mass * (v * v + w * w * q * q))
            .sum()
    }
}
