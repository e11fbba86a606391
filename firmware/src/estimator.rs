//! The vertical state estimate (u_v, u̇_v of the car body's midpoint relative to equilibrium)
//! that feeds the LQR actuator (Eq. 14), built from what a car really measures.
//!
//! # Measurements
//! * The accelerometer: a_m = ü_v + b + noise, with an unknown, slowly varying bias b.
//! * The gaps: by Eq. 2, h_k − h0 = u_v + d_k θ_v − u_j(x_k) + r(x_k). The least-squares
//!   intercept of (d_k, h_k − h0), y = Σ w_k (h_k − h0) with w_k = 1/K − d̄ (d_k − d̄)/Σ(d_j − d̄)²
//!   (w_k = 1/K for K = 1 or coincident magnets), removes the pitch term exactly and leaves
//!   y = u_v − (guideway deflection + irregularity under the car): a drift-free but
//!   guideway-contaminated position measurement.
//!
//! # Filter: a third-order complementary filter (a steady-state Kalman-type observer)
//! State x = (u, v, b); model over one period T with the accelerometer as input, taken as
//! varying linearly between the previous reading a⁻ and this one a (net ā⁻ = a⁻ − b,
//! ā = a − b): u⁺ = u + T v + T²/6 (2ā⁻ + ā), v⁺ = v + T/2 (ā⁻ + ā), b⁺ = b (for the error
//! dynamics F = [[1, T, −T²/2], [0, 1, −T], [0, 0, 1]]; the trapezoid removes the half-sample
//! lead a rectangle rule would give). Each tick: predict with a_m, then correct with the innovation
//! r = y − u⁻: x += L r. The gain L is chosen in [`VerticalEstimator::new`] by pole placement so
//! that the error dynamics F(I − L C) have a triple pole at p = exp(−2π f_e T), f_e =
//! `estimator_bandwidth_hz`: with q = 1 − p, the predictor gain L' = (3q, (3q² − q³/2)/T,
//! −q³/T²) and L = F⁻¹ L'. Below f_e the estimate follows the gaps, above it the integrated
//! accelerometer (so guideway deflection at the span-passing frequency is attenuated); the bias
//! state gives zero steady-state error for a constant accelerometer bias.
//!
//! The first update initialises u := y, v := 0, b := 0. A tick without a valid accelerometer
//! reading predicts with zero net acceleration (a_m := b) and does not adapt the bias.

use maglev_shared::MAX_MAGNETS;

use crate::pid::finite_or;

/// Largest |accelerometer reading| the estimator accepts [m/s²]; beyond it the reading is
/// treated as missing for that tick (≈ 10 g, far beyond any ride-comfort concern).
pub const ACCEL_PLAUSIBLE_MPS2: f32 = 100.0;

/// The estimate of the car body's vertical state relative to equilibrium.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VerticalEstimate {
    /// u_v [m], positive up.
    pub disp_m: f32,
    /// du_v/dt [m/s].
    pub vel_mps: f32,
    /// Estimated accelerometer bias [m/s²].
    pub accel_bias_mps2: f32,
}

/// Third-order complementary filter on accelerometer and gaps (module docs), gains fixed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VerticalEstimator {
    period_s: f32,
    half_t: f32,
    sixth_t2: f32,
    gain: [f32; 3],
    gap_weights: [f32; MAX_MAGNETS],
    magnet_count: usize,
    nominal_gap_m: f32,
    state: VerticalEstimate,
    prev_accel_mps2: Option<f32>,
    initialised: bool,
}

impl VerticalEstimator {
    /// Keep `old`'s estimate and history under these gains (a live parameter change).
    pub fn carry_state_from(&mut self, old: &VerticalEstimator) {
        self.state = old.state;
        self.prev_accel_mps2 = old.prev_accel_mps2;
        self.initialised = old.initialised;
    }

    /// Precompute the gains for period `period_s` [s], bandwidth `bandwidth_hz` [Hz] (a
    /// non-finite or non-positive value gives 0.5 Hz), the first `magnet_count` magnet
    /// positions `positions_m` [m] and nominal gap `nominal_gap_m` [m].
    pub fn new(
        period_s: f32,
        bandwidth_hz: f32,
        positions_m: &[f32; MAX_MAGNETS],
        magnet_count: usize,
        nominal_gap_m: f32,
    ) -> Self {
        let t = if period_s.is_finite() && period_s > 0.0 {
            period_s
        } else {
            1.0e-3
        };
        let f = if bandwidth_hz.is_finite() && bandwidth_hz > 0.0 {
            bandwidth_hz
        } else {
            0.5
        };
        let q = -libm::expm1f(-2.0 * core::f32::consts::PI * f * t);
        let (l1p, l2p, l3p) = (
            3.0 * q,
            (3.0 * q * q - 0.5 * q * q * q) / t,
            -q * q * q / (t * t),
        );
        // L = F⁻¹ L', F⁻¹ = [[1, −T, −T²/2], [0, 1, T], [0, 0, 1]].
        let gain = [l1p - t * l2p - 0.5 * t * t * l3p, l2p + t * l3p, l3p];
        Self {
            period_s: t,
            half_t: 0.5 * t,
            sixth_t2: t * t / 6.0,
            gain,
            gap_weights: gap_weights(positions_m, magnet_count),
            magnet_count: magnet_count.min(MAX_MAGNETS),
            nominal_gap_m: finite_or(nominal_gap_m, 0.0),
            state: VerticalEstimate::default(),
            prev_accel_mps2: None,
            initialised: false,
        }
    }

    /// The correction gains L = (L_u, L_v, L_b) (module docs).
    pub fn gains(&self) -> [f32; 3] {
        self.gain
    }

    /// The gap weights w_k of the least-squares intercept (module docs).
    pub fn gap_weights(&self) -> &[f32; MAX_MAGNETS] {
        &self.gap_weights
    }

    /// Set the accelerometer bias estimate [m/s²] (a non-finite value is ignored): a stuck
    /// accelerometer's replacement input (`crate::accel_guard`) moved it; its value from before
    /// goes back when the reading does.
    pub fn set_accel_bias_mps2(&mut self, bias_mps2: f32) {
        if bias_mps2.is_finite() {
            self.state.accel_bias_mps2 = bias_mps2;
        }
    }

    /// Forget the state; the next update re-initialises from the gaps.
    pub fn reset(&mut self) {
        self.state = VerticalEstimate::default();
        self.prev_accel_mps2 = None;
        self.initialised = false;
    }

    /// The current estimate.
    pub fn estimate(&self) -> VerticalEstimate {
        self.state
    }

    /// One tick: gaps `gap_m` [m] (the first K finite, checked by the caller; entries past K
    /// are not read)
    /// and the accelerometer reading `accel_mps2` [m/s²] if valid.
    #[inline]
    pub fn update(&mut self, gap_m: &[f32; MAX_MAGNETS], accel_mps2: Option<f32>) {
        let mut y = 0.0f32;
        for (w, h) in self
            .gap_weights
            .iter()
            .zip(gap_m.iter())
            .take(self.magnet_count)
        {
            y += *w * (*h - self.nominal_gap_m);
        }
        self.update_measured(y, accel_mps2);
    }

    /// One tick with the position measurement `y` already formed (the same filter for any
    /// coordinate: [`crate::gap_law`] runs one on pitch, with y = the least-squares gap slope
    /// and the "accelerometer" = Σ d_k G_k / I_vT from the measured forces).
    #[inline]
    pub fn update_measured(&mut self, y: f32, accel_mps2: Option<f32>) {
        let accel = match accel_mps2 {
            Some(a) if a.abs() <= ACCEL_PLAUSIBLE_MPS2 => Some(a),
            _ => None,
        };
        let prev = self.prev_accel_mps2;
        self.prev_accel_mps2 = accel;
        if !self.initialised {
            self.state = VerticalEstimate {
                disp_m: y,
                vel_mps: 0.0,
                accel_bias_mps2: 0.0,
            };
            self.initialised = true;
            return;
        }
        let s = &mut self.state;
        let (net, net_prev, adapt) = match (accel, prev) {
            (Some(a), Some(p)) => (a - s.accel_bias_mps2, p - s.accel_bias_mps2, 1.0),
            (Some(a), None) => (a - s.accel_bias_mps2, a - s.accel_bias_mps2, 1.0),
            _ => (0.0, 0.0, 0.0),
        };
        let u = s.disp_m + self.period_s * s.vel_mps + self.sixth_t2 * (2.0 * net_prev + net);
        let v = s.vel_mps + self.half_t * (net_prev + net);
        let r = y - u;
        s.disp_m = u + self.gain[0] * r;
        s.vel_mps = v + self.gain[1] * r;
        s.accel_bias_mps2 += adapt * self.gain[2] * r;
    }
}

/// Weights of the least-squares intercept of (d_k, h_k) over the first `k` magnets.
fn gap_weights(positions_m: &[f32; MAX_MAGNETS], k: usize) -> [f32; MAX_MAGNETS] {
    let mut w = [0.0f32; MAX_MAGNETS];
    let k = k.min(MAX_MAGNETS);
    if k == 0 {
        return w;
    }
    let inv_k = 1.0 / k as f32;
    let mean = positions_m
        .iter()
        .take(k)
        .map(|d| finite_or(*d, 0.0))
        .sum::<f32>()
        * inv_k;
    let var: f32 = positions_m
        .iter()
        .take(k)
        .map(|d| {
            let x = finite_or(*d, 0.0) - mean;
            x * x
        })
        .sum();
    for (wk, d) in w.iter_mut().zip(positions_m.iter()).take(k) {
        *wk = if var > 1.0e-9 {
            inv_k - mean * (finite_or(*d, 0.0) - mean) / var
        } else {
            inv_k
        };
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_remove_pitch_for_asymmetric_layout() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..3].copy_from_slice(&[5.0, 1.0, -2.0]);
        let w = gap_weights(&d, 3);
        let sum: f32 = w.iter().sum();
        let moment: f32 = w.iter().zip(d.iter()).map(|(a, b)| a * b).sum();
        assert!((sum - 1.0).abs() < 1e-6);
        assert!(moment.abs() < 1e-5, "{moment}");
        assert_eq!(w[3], 0.0);
    }
}
