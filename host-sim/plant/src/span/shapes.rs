//! Loads and read-outs of a span through its mode shapes: a point load's modal load (Eq. 22),
//! the shapes at a position, deflections (Eq. 20), modal and mid-span accelerations (Eq. 21).

use super::{SpanModel, SpanState, sines};

impl SpanModel {
    /// Add the modal load per unit mass of a downward force `force_n` at local position
    /// `x_local_m` (0..L) to `load`: f_n −= (2/(m L)) P sin(nπξ/L) (Eq. 22). `scratch` needs
    /// `modes()` entries.
    #[inline]
    pub fn add_point_load(
        &self,
        x_local_m: f64,
        force_n: f64,
        load: &mut [f64],
        scratch: &mut [f64],
    ) {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return;
        }
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut scratch[..load.len()],
        );
        let k = -2.0 * force_n / (self.mass_per_m_kgpm * self.length_m);
        for (l, s) in load.iter_mut().zip(scratch.iter()) {
            *l += k * s;
        }
    }

    /// The mode shapes sin(nπξ/L), n = 1..=modes, at local position `x_local_m` into `shape`
    /// (Chebyshev recurrence, one `sin_cos` in all); false (and `shape` untouched) off the span.
    /// With it, [`SpanModel::add_shaped_load`] and [`SpanModel::deflection_from_shape`] give
    /// exactly [`SpanModel::add_point_load`] and [`SpanModel::deflection_m`].
    #[inline]
    pub fn shape_at(&self, x_local_m: f64, shape: &mut [f64]) -> bool {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return false;
        }
        let n = self.modes();
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut shape[..n],
        );
        true
    }

    /// The angle πξ/L of the shapes at local position `x_local_m` ([`SpanModel::shape_at`]
    /// takes sin(nπξ/L) from it), None off the span.
    #[inline]
    pub fn shape_angle(&self, x_local_m: f64) -> Option<f64> {
        (0.0..=self.length_m)
            .contains(&x_local_m)
            .then(|| core::f64::consts::PI * x_local_m / self.length_m)
    }

    /// [`SpanModel::add_point_load`] with the shapes from [`SpanModel::shape_at`].
    #[inline]
    pub fn add_shaped_load(&self, shape: &[f64], force_n: f64, load: &mut [f64]) {
        let k = -2.0 * force_n / (self.mass_per_m_kgpm * self.length_m);
        for (l, s) in load.iter_mut().zip(shape.iter()) {
            *l += k * s;
        }
    }

    /// [`SpanModel::deflection_m`] with the shapes from [`SpanModel::shape_at`].
    #[inline]
    pub fn deflection_from_shape(&self, state: &SpanState, shape: &[f64]) -> f64 {
        state.q_m.iter().zip(shape.iter()).map(|(q, s)| q * s).sum()
    }

    /// Deflection u(x) = Σ q_n sin(nπx/L) at local position `x_local_m` (0 outside the span)
    /// [m] (Eq. 20). `scratch` needs `modes()` entries.
    #[inline]
    pub fn deflection_m(&self, state: &SpanState, x_local_m: f64, scratch: &mut [f64]) -> f64 {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return 0.0;
        }
        let n = self.modes();
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut scratch[..n],
        );
        state
            .q_m
            .iter()
            .zip(scratch.iter())
            .map(|(q, s)| q * s)
            .sum()
    }

    /// Modal acceleration q̈_n = f_n − (c/m) q̇_n − ω_n² q_n from the modal equation (Eq. 21).
    #[inline]
    pub fn modal_acceleration(&self, state: &SpanState, n: usize) -> f64 {
        state.load_mps2[n]
            - self.damping_per_mass_ps * state.qd_mps[n]
            - self.omega_sq[n] * state.q_m[n]
    }

    /// Mid-span deflection [m], and mid-span acceleration [m/s²] summed over all modes and over
    /// the modes with f_n ≤ `f_limit_hz` only (NOTES #20).
    #[inline]
    pub fn midspan(&self, state: &SpanState, f_limit_hz: f64) -> (f64, f64, f64) {
        let w_lim = 2.0 * core::f64::consts::PI * f_limit_hz;
        let m = self.modes();
        let (q, v, f) = (&state.q_m[..m], &state.qd_mps[..m], &state.load_mps2[..m]);
        let (shape, w, w2) = (
            &self.mid_shape[..m],
            &self.omega_radps[..m],
            &self.omega_sq[..m],
        );
        let mut d = 0.0;
        let mut a = 0.0;
        let mut a_low = 0.0;
        // odd modes only: sin(nπ/2) = 0 for even n; the acceleration as in `modal_acceleration`;
        // ω_n grows with n, so the modes up to the limit are the first `low`.
        let low = w.partition_point(|w| *w <= w_lim);
        for n in (0..m).step_by(2) {
            let s = shape[n];
            d += s * q[n];
            let acc = s * (f[n] - self.damping_per_mass_ps * v[n] - w2[n] * q[n]);
            a += acc;
            if n < low {
                a_low += acc;
            }
        }
        (d, a, a_low)
    }
}
