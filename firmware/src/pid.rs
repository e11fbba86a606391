//! The per-magnet PID of Eq. 5 on the flux-ratio error e_k = γ0 − i_k/h_k, with the equilibrium
//! feed-forward V0 = R0 i0 (NOTES #7), conditional-integration anti-windup, a first-order
//! filtered derivative and the amplifier's voltage limits.
//!
//! # Discretisation (sampled at T = `period_s`, output held for one period)
//!
//! The continuous law the plant's "paper mode" uses is
//! V(t) = V0 + K_p e + K_i ∫e dt + K_d ė (Eq. 5 plus NOTES #7's V0). The firmware computes, at
//! tick n,
//!
//! * P_n = K_p e_n
//! * I_n = I_{n−1} + (K_i T / 2)(e_n + e_{n−1}) — trapezoid (Tustin) integrator;
//! * D_n = α D_{n−1} + β (e_n − e_{n−1}), α = τ/(τ + T), β = K_d/(τ + T) — the backward-Euler
//!   discretisation of K_d s/(τ s + 1); with τ = 0 it is the plain backward difference
//!   K_d (e_n − e_{n−1})/T. (Backward Euler keeps α ∈ [0, 1): no ringing for any τ ≥ 0.)
//! * V_n = clamp(V0 + P_n + I_n + D_n, V_min, V_max).
//!
//! Anti-windup: when the unclamped V_n is beyond a limit and this tick's integrator increment
//! points further beyond it, the increment is dropped (I_n = I_{n−1}); the integrator is also
//! bounded to [V_min − V0, V_max − V0]. On the first sample (or after a fault, see
//! [`PidGains::reseed`]) e_{n−1} := e_n and D := 0, so there is neither a derivative kick nor a
//! spurious trapezoid term.

/// Discrete PID coefficients shared by all magnets, precomputed once (see module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PidGains {
    /// K_p [V·m/A].
    pub kp: f32,
    /// K_i T / 2 [V·m/A] (trapezoid integrator step).
    pub ki_half_t: f32,
    /// α = τ/(τ + T) of the derivative filter [-].
    pub d_alpha: f32,
    /// β = K_d/(τ + T) of the derivative filter [V·m/A].
    pub d_beta: f32,
    /// Feed-forward V0 = R0 i0 [V] (NOTES #7).
    pub bias_v: f32,
    /// Lowest amplifier voltage [V].
    pub voltage_min_v: f32,
    /// Highest amplifier voltage [V].
    pub voltage_max_v: f32,
}

/// The memory of one magnet's PID.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PidState {
    /// Integrator I_n [V].
    pub integral_v: f32,
    /// Filtered derivative D_n [V].
    pub derivative_v: f32,
    /// The previous error e_{n−1} [A/m].
    pub prev_error_apm: f32,
}

/// `x` if finite, else `default` (parameter sanitising in constructors only).
#[inline]
pub(crate) fn finite_or(x: f32, default: f32) -> f32 {
    if x.is_finite() { x } else { default }
}

impl PidGains {
    /// Precompute the discrete coefficients of Eq. 5 for period `period_s` [s], derivative
    /// filter time constant `tau_s` [s] (0 = plain backward difference), feed-forward `bias_v`
    /// and limits `[voltage_min_v, voltage_max_v]`. Non-finite or negative inputs are replaced
    /// by 0 (limits: swapped if reversed), so the result never produces NaN.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        kp: f32,
        ki: f32,
        kd: f32,
        tau_s: f32,
        period_s: f32,
        bias_v: f32,
        voltage_min_v: f32,
        voltage_max_v: f32,
    ) -> Self {
        let t = if period_s.is_finite() && period_s > 0.0 {
            period_s
        } else {
            1.0e-3
        };
        let tau = finite_or(tau_s, 0.0).max(0.0);
        let lo = finite_or(voltage_min_v, 0.0);
        let hi = finite_or(voltage_max_v, 0.0);
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        Self {
            kp: finite_or(kp, 0.0),
            ki_half_t: finite_or(ki, 0.0) * t * 0.5,
            d_alpha: tau / (tau + t),
            d_beta: finite_or(kd, 0.0) / (tau + t),
            bias_v: clampf(finite_or(bias_v, 0.0), lo, hi),
            voltage_min_v: lo,
            voltage_max_v: hi,
        }
    }

    /// One PID update for error `e` [A/m]: returns the clamped voltage [V] and whether a limit
    /// was hit. `e` must be finite (the controller checks its inputs first).
    #[inline]
    pub fn update(&self, s: &mut PidState, e: f32) -> (f32, bool) {
        let di = self.ki_half_t * (e + s.prev_error_apm);
        let d = self.d_alpha * s.derivative_v + self.d_beta * (e - s.prev_error_apm);
        let base = self.bias_v + self.kp * e + d;
        let mut i = s.integral_v + di;
        let unclamped = base + i;
        if (unclamped > self.voltage_max_v && di > 0.0)
            || (unclamped < self.voltage_min_v && di < 0.0)
        {
            i = s.integral_v;
        }
        i = clampf(
            i,
            self.voltage_min_v - self.bias_v,
            self.voltage_max_v - self.bias_v,
        );
        s.integral_v = i;
        s.derivative_v = d;
        s.prev_error_apm = e;
        let v = base + i;
        if v > self.voltage_max_v {
            (self.voltage_max_v, true)
        } else if v < self.voltage_min_v {
            (self.voltage_min_v, true)
        } else {
            (v, false)
        }
    }

    /// Restart the derivative and trapezoid memory at error `e` (first sample, or the first good
    /// sample after a hold): e_{n−1} := e, D := 0; the integrator is kept.
    #[inline]
    pub fn reseed(&self, s: &mut PidState, e: f32) {
        s.prev_error_apm = e;
        s.derivative_v = 0.0;
    }

    /// Bumpless transfer: set the memory so that the law's output at error `e` is `voltage_v`
    /// (I := V − V0 − K_p e, D := 0, e_{n−1} := e; I bounded as in [`PidGains::update`]).
    #[inline]
    pub fn bumpless(&self, s: &mut PidState, e: f32, voltage_v: f32) {
        s.integral_v = clampf(
            voltage_v - self.bias_v - self.kp * e,
            self.voltage_min_v - self.bias_v,
            self.voltage_max_v - self.bias_v,
        );
        s.derivative_v = 0.0;
        s.prev_error_apm = e;
    }
}

/// `x` limited to `[lo, hi]` without panicking (unlike `f32::clamp`); `lo <= hi` assumed.
#[inline]
pub fn clampf(x: f32, lo: f32, hi: f32) -> f32 {
    if x > hi {
        hi
    } else if x < lo {
        lo
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_difference_when_tau_is_zero() {
        let g = PidGains::new(0.0, 0.0, 0.04, 0.0, 1.0e-3, 0.0, -500.0, 500.0);
        assert_eq!(g.d_alpha, 0.0);
        assert!((g.d_beta - 40.0).abs() < 1e-4);
    }

    #[test]
    fn reversed_limits_are_swapped_and_nan_gains_zeroed() {
        let g = PidGains::new(f32::NAN, 1.0, 0.0, -1.0, 1.0e-3, 25.0, 10.0, -10.0);
        assert_eq!((g.voltage_min_v, g.voltage_max_v), (-10.0, 10.0));
        assert_eq!(g.kp, 0.0);
        assert_eq!(g.bias_v, 10.0);
        assert_eq!(g.d_alpha, 0.0);
    }
}
